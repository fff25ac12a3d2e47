// Accel: build, and the batch queries writing into caller-allocated numpy arrays. The GIL is
// released while tracing, so several Python threads can query one scene at once.
#include <cmath>
#include <cstring>
#include <optional>
#include <type_traits>
#include <variant>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/map.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "bindings.hpp"
#include "build_options.hpp"
#include "python_call.hpp"
#include "hitscan/accel.hpp"
#include "hitscan/error.hpp"

namespace nb = nanobind;
using namespace hitscan;

namespace hitscan_py {

namespace {

using Rows = nb::ndarray<const float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using Floats = nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
template <typename T>
using Out = nb::ndarray<T, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Ids = std::optional<nb::ndarray<const std::int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>>;

// tmin/tmax arrive as (1,) to broadcast or (N,) per ray; the Python layer has checked lengths.
RayBatchView ray_view(const Rows& origins, const Rows& directions, const Floats& tmin,
                      const Floats& tmax, bool include_tmin = false, const Ids& exclude = {}) {
  const std::size_t n = origins.shape(0);
  auto check = [n](std::size_t got, const char* name) {
    if (got != n)
      throw Error(ErrorCode::invalid_shape, std::string(name) + " has " + std::to_string(got) +
                                                " rows; expected " + std::to_string(n));
  };
  check(directions.shape(0), "directions");
  if (tmin.shape(0) != 1) check(tmin.shape(0), "tmin");
  if (tmax.shape(0) != 1) check(tmax.shape(0), "tmax");
  if (exclude) check(exclude->shape(0), "exclude_prim");
  return {origins.data(), directions.data(), tmin.data(), tmin.shape(0) == 1 ? 0u : 1u,
          tmax.data(),    tmax.shape(0) == 1 ? 0u : 1u, n,      include_tmin,
          exclude ? exclude->data() : nullptr};
}

template <typename T>
void check_out(const Out<T>& out, std::size_t n, const char* name) {
  if (out.shape(0) != n)
    throw Error(ErrorCode::invalid_shape, std::string(name) + " output has " +
                                              std::to_string(out.shape(0)) + " entries; expected " +
                                              std::to_string(n));
}

// (nodes_visited, boxes_tested, triangles_tested) output arrays, one entry per ray.
using Counters = std::tuple<Out<std::uint32_t>, Out<std::uint32_t>, Out<std::uint32_t>>;

std::optional<CounterBatchView> counter_view(std::optional<Counters>& counters, std::size_t n) {
  if (!counters) return std::nullopt;
  auto& [nodes, boxes, tris] = *counters;
  check_out(nodes, n, "nodes_visited");
  check_out(boxes, n, "boxes_tested");
  check_out(tris, n, "triangles_tested");
  return CounterBatchView{nodes.data(), boxes.data(), tris.data()};
}

// A numpy array that owns `values`: shape (rows, cols), or (rows,) when cols is 0.
template <typename T>
nb::object owned_array(std::vector<T> values, std::size_t rows, std::size_t cols = 0) {
  auto* owner = new std::vector<T>(std::move(values));
  nb::capsule free(owner, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  const std::size_t shape[2] = {rows, cols};
  return nb::cast(nb::ndarray<nb::numpy, T>(owner->data(), cols ? 2 : 1, shape, free));
}

// Sets the field named by key from a value Python has already checked (hitscan.api);
// an unknown name is a programming error of that layer, reported all the same.
void set_build_option(BuildOptions& options, nb::handle key, nb::handle value) {
  const std::string name = nb::cast<std::string>(key);
  for (const BuildOptionField& f : build_option_fields) {
    if (name != f.name) continue;
    std::visit([&](auto member) {
      using T = std::remove_reference_t<decltype(options.*member)>;
      options.*member = nb::cast<T>(value);
    }, f.member);
    return;
  }
  throw Error(ErrorCode::invalid_option, "build(): unknown build option '" + name + "'");
}

nb::object get_build_option(const BuildOptions& options, const BuildOptionField& f) {
  return std::visit([&](auto member) { return nb::cast(options.*member); }, f.member);
}

}  // namespace

Rebuild rebuild_policy(const std::string& name, const char* where) {
  if (name == "auto") return Rebuild::automatic;
  if (name == "never") return Rebuild::never;
  if (name == "always") return Rebuild::always;
  throw Error(ErrorCode::invalid_option, std::string(where) + ": rebuild = '" + name +
                                             "'; expected 'auto', 'never' or 'always'");
}

nb::dict update_report(const UpdateReport& r) {
  nb::dict d;
  d["refitted"] = r.refitted;
  d["rebuilt"] = r.rebuilt;
  d["refit_sah_cost"] = r.refitted ? nb::cast(r.refit_sah_cost) : nb::none();
  d["refit_sah_growth"] = r.refitted ? nb::cast(r.refit_sah_growth) : nb::none();
  d["sah_cost"] = r.sah_cost;
  d["build_sah_cost"] = r.build_sah_cost;
  d["sah_growth"] = r.sah_growth;
  d["seconds"] = r.seconds;
  return d;
}

void bind_accel(nb::module_& m) {
  m.def("structures", &structures, "Names of every structure that can be built here.");
  m.def(
      "structure_availability",
      [] {
        nb::dict d;
        for (const auto& [name, why] : structure_availability())
          d[name.c_str()] = why.empty() ? nb::none() : nb::cast(why);
        return d;
      },
      "Every registered structure: None where it can be built here, else the reason.");
  m.def(
      "build_option_fields",
      [] {
        // (name, check, help, default) of each build option, in the order of the list
        const BuildOptions defaults;
        nb::list fields;
        for (const BuildOptionField& f : build_option_fields)
          fields.append(nb::make_tuple(f.name, f.check, f.help, get_build_option(defaults, f)));
        return fields;
      },
      "The build options Accel.build takes: (name, check, help, default) each.");
  m.def("kernels", &kernels,
        "Instruction sets this CPU runs the SIMD kernels for, narrowest first: the values of "
        "kernel= besides 'auto'.");

  nb::class_<Accel>(m, "Accel", "A built acceleration structure over a copy of a mesh.")
      .def_static(
          "build",
          [](const Mesh& mesh, const std::string& structure, unsigned threads,
             const nb::dict& given, nb::object progress) {
            BuildOptions options;
            options.structure = structure;
            options.threads = threads;
            for (const auto& [key, value] : given) set_build_option(options, key, value);
            PythonCall call("build()");
            options.interrupt = call.interrupt();
            call.report_progress(progress);
            std::optional<Accel> built;
            call.run([&] { built.emplace(Accel::build(Mesh(mesh), options)); });
            return std::move(*built);
          },
          nb::arg("mesh"), nb::arg("structure"), nb::arg("threads"), nb::arg("options"),
          nb::arg("progress").none() = nb::none(),
          "Build over a copy of mesh; options: {name: value} of build_option_fields().")
      .def(
          "intersect",
          [](const Accel& self, Rows origins, Rows directions, Floats tmin, Floats tmax,
             Out<float> t, Out<std::int32_t> prim, Out<float> u, Out<float> v, unsigned threads,
             std::optional<Counters> counters, bool include_tmin, Ids exclude) {
            const RayBatchView rays =
                ray_view(origins, directions, tmin, tmax, include_tmin, exclude);
            check_out(t, rays.count, "t");
            check_out(prim, rays.count, "prim");
            check_out(u, rays.count, "u");
            check_out(v, rays.count, "v");
            const HitBatchView hits{t.data(), prim.data(), u.data(), v.data()};
            const std::optional<CounterBatchView> view = counter_view(counters, rays.count);
            PythonCall call("intersect()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] {
              if (view) self.intersect_counted(rays, hits, *view, options);
              else self.intersect(rays, hits, options);
            });
          },
          nb::arg("origins"), nb::arg("directions"), nb::arg("tmin"), nb::arg("tmax"),
          nb::arg("t"), nb::arg("prim"), nb::arg("u"), nb::arg("v"), nb::arg("threads") = 0,
          nb::arg("counters") = nb::none(), nb::arg("include_tmin") = false,
          nb::arg("exclude_prim").none() = nb::none())
      .def(
          "occluded",
          [](const Accel& self, Rows origins, Rows directions, Floats tmin, Floats tmax,
             Out<bool> out, unsigned threads, std::optional<Counters> counters, Ids exclude) {
            const RayBatchView rays = ray_view(origins, directions, tmin, tmax, false, exclude);
            check_out(out, rays.count, "occluded");
            auto* mask = reinterpret_cast<std::uint8_t*>(out.data());
            const std::optional<CounterBatchView> view = counter_view(counters, rays.count);
            PythonCall call("occluded()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] {
              if (view) self.occluded_counted(rays, mask, *view, options);
              else self.occluded(rays, mask, options);
            });
          },
          nb::arg("origins"), nb::arg("directions"), nb::arg("tmin"), nb::arg("tmax"),
          nb::arg("out"), nb::arg("threads") = 0, nb::arg("counters") = nb::none(),
          nb::arg("exclude_prim").none() = nb::none())
      .def(
          "visible",
          [](const Accel& self, Rows p, Rows q, float eps, Out<bool> out, unsigned threads) {
            if (q.shape(0) != p.shape(0))
              throw Error(ErrorCode::invalid_shape,
                          "visible(): q has " + std::to_string(q.shape(0)) + " rows; expected " +
                              std::to_string(p.shape(0)) + " (as many as p)");
            check_out(out, p.shape(0), "visible");
            PythonCall call("visible()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] {
              self.visible(p.data(), q.data(), p.shape(0), eps,
                           reinterpret_cast<std::uint8_t*>(out.data()), options);
            });
          },
          nb::arg("p"), nb::arg("q"), nb::arg("eps"), nb::arg("out"), nb::arg("threads") = 0)
      .def(
          "intersect_all",
          [](const Accel& self, Rows origins, Rows directions, Floats tmin, Floats tmax,
             std::size_t max_hits, bool dedup, unsigned threads, bool include_tmin, Ids exclude) {
            // {offsets: (N + 1,) uint64, t, u, v: (H,) float32, prim: (H,) int32}
            const RayBatchView rays =
                ray_view(origins, directions, tmin, tmax, include_tmin, exclude);
            HitList list;
            PythonCall call("intersect_all()");
            const QueryOptions options{threads, call.interrupt()};
            const AllHitsOptions all{max_hits, dedup ? Dedup::shared : Dedup::none};
            call.run([&] { list = self.intersect_all(rays, all, options); });
            const std::size_t n = list.t.size();
            nb::dict d;
            d["offsets"] = owned_array(std::move(list.offsets), rays.count + 1);
            d["t"] = owned_array(std::move(list.t), n);
            d["u"] = owned_array(std::move(list.u), n);
            d["v"] = owned_array(std::move(list.v), n);
            d["prim"] = owned_array(std::move(list.prim), n);
            return d;
          },
          nb::arg("origins"), nb::arg("directions"), nb::arg("tmin"), nb::arg("tmax"),
          nb::arg("max_hits"), nb::arg("dedup"), nb::arg("threads") = 0,
          nb::arg("include_tmin") = false, nb::arg("exclude_prim").none() = nb::none())
      .def(
          "count_hits",
          [](const Accel& self, Rows origins, Rows directions, Floats tmin, Floats tmax,
             Out<std::uint32_t> out, bool dedup, unsigned threads, bool include_tmin,
             Ids exclude) {
            const RayBatchView rays =
                ray_view(origins, directions, tmin, tmax, include_tmin, exclude);
            check_out(out, rays.count, "count_hits");
            PythonCall call("count_hits()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] {
              self.count_hits(rays, out.data(), dedup ? Dedup::shared : Dedup::none, options);
            });
          },
          nb::arg("origins"), nb::arg("directions"), nb::arg("tmin"), nb::arg("tmax"),
          nb::arg("out"), nb::arg("dedup"), nb::arg("threads") = 0,
          nb::arg("include_tmin") = false, nb::arg("exclude_prim").none() = nb::none())
      .def(
          "closest_points",
          [](const Accel& self, Rows points, float max_distance, Out<float> point,
             Out<std::int32_t> prim, Out<float> u, Out<float> v, Out<float> distance,
             unsigned threads) {
            const std::size_t n = points.shape(0);
            check_out(point, 3 * n, "point");
            check_out(prim, n, "prim");
            check_out(u, n, "u");
            check_out(v, n, "v");
            check_out(distance, n, "distance");
            PythonCall call("closest_points()");
            const QueryOptions options{threads, call.interrupt()};
            const ClosestPointBatchView out{point.data(), prim.data(), u.data(), v.data(),
                                            distance.data()};
            call.run([&] { self.closest_points(points.data(), n, max_distance, out, options); });
          },
          nb::arg("points"), nb::arg("max_distance"), nb::arg("point"), nb::arg("prim"),
          nb::arg("u"), nb::arg("v"), nb::arg("distance"), nb::arg("threads") = 0)
      .def(
          "signed_distance",
          [](const Accel& self, Rows points, Out<float> out, unsigned threads) {
            const std::size_t n = points.shape(0);
            check_out(out, n, "signed_distance");
            PythonCall call("signed_distance()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] { self.signed_distance(points.data(), n, out.data(), options); });
          },
          nb::arg("points"), nb::arg("out"), nb::arg("threads") = 0)
      .def(
          "winding_number",
          [](const Accel& self, Rows points, Out<float> out, float beta, unsigned threads) {
            const std::size_t n = points.shape(0);
            check_out(out, n, "winding_number");
            PythonCall call("winding_number()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] { self.winding_number(points.data(), n, out.data(), beta, options); });
          },
          nb::arg("points"), nb::arg("out"), nb::arg("beta") = 2.0f, nb::arg("threads") = 0)
      .def("topology", [](const Accel& self) {
        MeshTopology t;
        PythonCall("topology()").run([&] { t = self.topology(); });
        nb::dict d;
        d["closed"] = t.closed();
        d["boundary_edges"] = t.boundary_edges;
        d["non_manifold_edges"] = t.non_manifold_edges;
        d["misoriented_edges"] = t.misoriented_edges;
        d["volume"] = t.volume;
        return d;
      })
      .def_static("presets", [] {
        // name -> the options of that preset, so Python reads them from the one C++ source
        nb::dict presets;
        const std::pair<const char*, BuildOptions> all[] = {
            {"fast", BuildOptions::fast()}, {"balanced", BuildOptions::balanced()},
            {"best", BuildOptions::best()}};
        for (const auto& [name, o] : all) {
          nb::dict d;
          d["structure"] = o.structure;
          for (const BuildOptionField& f : build_option_fields) d[f.name] = get_build_option(o, f);
          presets[name] = d;
        }
        return presets;
      })
      .def("node_boxes", [](const Accel& self) {
        // {lower, upper: (K, 3) float32, depth, primitives: (K,) int32, leaf: (K,) uint8}
        std::vector<NodeBox> boxes;
        PythonCall("node_boxes()").run([&] { boxes = self.node_boxes(); });
        const std::size_t n = boxes.size();
        std::vector<float> lower(3 * n), upper(3 * n);
        std::vector<std::int32_t> depth(n), primitives(n);
        std::vector<std::uint8_t> leaf(n);
        for (std::size_t i = 0; i < n; ++i) {
          for (int a = 0; a < 3; ++a)
            lower[3 * i + a] = boxes[i].lower[a], upper[3 * i + a] = boxes[i].upper[a];
          depth[i] = std::int32_t(boxes[i].depth);
          primitives[i] = std::int32_t(boxes[i].primitives);
          leaf[i] = boxes[i].leaf;
        }
        nb::dict d;
        d["lower"] = owned_array(std::move(lower), n, 3);
        d["upper"] = owned_array(std::move(upper), n, 3);
        d["depth"] = owned_array(std::move(depth), n);
        d["leaf"] = owned_array(std::move(leaf), n);
        d["primitives"] = owned_array(std::move(primitives), n);
        return d;
      })
      .def("stats", [](const Accel& self) {
        // The first call computes the tree's quality metrics (EPO: seconds on millions of
        // triangles), without the GIL so that other Python threads run meanwhile.
        AccelStats s;
        PythonCall call("stats()");
        call.run([&] { s = self.stats(call.interrupt()); });
        nb::dict d;
        d["structure"] = s.structure;
        d["kernel"] = s.kernel.empty() ? nb::none() : nb::cast(s.kernel);
        d["triangles"] = s.triangles;
        d["nodes"] = s.nodes;
        d["leaves"] = s.leaves;
        d["depth"] = s.depth;
        d["memory_bytes"] = s.memory_bytes;
        d["build_seconds"] = s.build_seconds;
        d["bytes_per_triangle"] = s.triangles ? double(s.memory_bytes) / double(s.triangles) : 0.0;
        d["traversal_cost"] = s.traversal_cost;
        d["intersection_cost"] = s.intersection_cost;
        // NaN: not defined for this structure (EPO beyond binary trees; no tree for dacrt).
        const auto defined = [](double x) { return std::isnan(x) ? nb::none() : nb::cast(x); };
        d["sah_cost"] = defined(s.sah_cost);
        d["epo"] = defined(s.epo);
        d["predicted_nodes_per_ray"] = defined(s.predicted_nodes_per_ray);
        d["predicted_triangles_per_ray"] = defined(s.predicted_triangles_per_ray);
        d["average_leaf_depth"] = s.average_leaf_depth;
        d["leaf_size_histogram"] = s.leaf_size_histogram;
        for (const auto& [key, value] : s.extra) d[key.c_str()] = value;
        d["build_sah_cost"] = defined(s.build_sah_cost);
        d["sah_growth"] = defined(s.sah_growth);
        d["refits"] = s.refits;
        return d;
      })
      .def(
          "update",
          [](Accel& self, const Mesh& mesh, const std::string& rebuild, double max_sah_growth,
             unsigned threads) {
            UpdateOptions options;
            options.rebuild = rebuild_policy(rebuild, "update()");
            options.max_sah_growth = max_sah_growth;
            options.threads = threads;
            PythonCall call("update()");
            options.interrupt = call.interrupt();
            UpdateReport r;
            call.run([&] { r = self.update(mesh, options); });
            return update_report(r);
          },
          nb::arg("mesh"), nb::arg("rebuild") = "auto", nb::arg("max_sah_growth") = 1.5,
          nb::arg("threads") = 0)
      .def_prop_ro("mesh", [](const Accel& self) { return self.mesh(); })
      .def_prop_ro("metadata", [](const Accel& self) { return self.metadata(); })
      .def_prop_ro("structure", [](const Accel& self) { return self.build_options().structure; })
      .def("mesh_arrays",
           [](const Accel& self) {
             const auto v = self.mesh().vertices();
             const auto f = self.mesh().faces();
             std::vector<float> vertices(3 * v.size());
             std::memcpy(vertices.data(), v.data(), vertices.size() * sizeof(float));
             std::vector<std::uint32_t> faces(3 * f.size());
             std::memcpy(faces.data(), f.data(), faces.size() * sizeof(std::uint32_t));
             return nb::make_tuple(owned_array(std::move(vertices), v.size(), 3),
                                   owned_array(std::move(faces), f.size(), 3));
           })
      .def("to_bytes",
           [](const Accel& self, const std::string& metadata) {
             std::vector<std::uint8_t> bytes;
             PythonCall("to_bytes()").run([&] { bytes = self.to_bytes(metadata); });
             return nb::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
           },
           nb::arg("metadata") = "")
      .def("save",
           [](const Accel& self, const std::string& path, const std::string& metadata) {
             PythonCall("save()").run([&] { self.save(path, metadata); });
           },
           nb::arg("path"), nb::arg("metadata") = "")
      .def_static(
          "from_bytes",
          [](nb::bytes data, const Mesh* expected_mesh, unsigned threads) {
            std::optional<Accel> accel;
            const LoadOptions options{expected_mesh, threads};
            const auto* p = reinterpret_cast<const std::uint8_t*>(data.c_str());
            const std::size_t n = data.size();
            PythonCall("load()").run([&] { accel.emplace(Accel::from_bytes(p, n, options)); });
            return std::move(*accel);
          },
          nb::arg("data"), nb::arg("expected_mesh").none() = nb::none(), nb::arg("threads") = 0)
      .def_static(
          "load",
          [](const std::string& path, const Mesh* expected_mesh, unsigned threads) {
            std::optional<Accel> accel;
            const LoadOptions options{expected_mesh, threads};
            PythonCall("load()").run([&] { accel.emplace(Accel::load(path, options)); });
            return std::move(*accel);
          },
          nb::arg("path"), nb::arg("expected_mesh").none() = nb::none(), nb::arg("threads") = 0);
}

}  // namespace hitscan_py
