// Instances: two-level scenes over Accels that Python owns (the shared_ptr's deleter holds a
// reference to each Python object, so a mesh outlives every scene that places it).
#include <cstring>
#include <memory>
#include <optional>
#include <vector>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "bindings.hpp"
#include "python_call.hpp"
#include "hitscan/error.hpp"
#include "hitscan/instances.hpp"

namespace nb = nanobind;
using namespace hitscan;

namespace hitscan_py {

namespace {

using Rows = nb::ndarray<const float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using Floats = nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Ints = nb::ndarray<const std::int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Matrices = nb::ndarray<const float, nb::shape<-1, 3, 4>, nb::c_contig, nb::device::cpu>;
using Indices = nb::ndarray<const std::uint32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
template <typename T>
using Out = nb::ndarray<T, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

std::vector<Transform> transforms_of(const Matrices& m) {
  std::vector<Transform> out(m.shape(0));
  if (!out.empty()) std::memcpy(out.data(), m.data(), out.size() * sizeof(Transform));
  return out;
}

void check_rows(std::size_t got, std::size_t n, const char* name) {
  if (got != n)
    throw Error(ErrorCode::invalid_shape, std::string(name) + " has " + std::to_string(got) +
                                              " rows; expected " + std::to_string(n));
}

// tmin/tmax arrive as (1,) to broadcast or (N,) per ray; the Python layer checked them.
RayBatchView ray_view(const Rows& origins, const Rows& directions, const Floats& tmin,
                      const Floats& tmax, bool include_tmin) {
  const std::size_t n = origins.shape(0);
  check_rows(directions.shape(0), n, "directions");
  if (tmin.shape(0) != 1) check_rows(tmin.shape(0), n, "tmin");
  if (tmax.shape(0) != 1) check_rows(tmax.shape(0), n, "tmax");
  return {origins.data(), directions.data(), tmin.data(), tmin.shape(0) == 1 ? 0u : 1u,
          tmax.data(),    tmax.shape(0) == 1 ? 0u : 1u, n, include_tmin};
}

InstanceExclusion exclusion(const std::optional<Ints>& prim, const std::optional<Ints>& instance,
                            std::size_t n) {
  if (!prim || !instance) return {};
  check_rows(prim->shape(0), n, "exclude_prim");
  check_rows(instance->shape(0), n, "exclude_instance");
  return {prim->data(), instance->data()};
}

}  // namespace

void bind_instances(nb::module_& m) {
  nb::class_<Instances>(m, "Instances", "Meshes (built Accels) placed by affine transforms.")
      .def_static(
          "build",
          [](std::vector<std::shared_ptr<Accel>> meshes, Matrices transforms, Indices mesh_index,
             unsigned threads) {
            check_rows(mesh_index.shape(0), transforms.shape(0), "mesh_index");
            std::vector<std::shared_ptr<const Accel>> shared(meshes.begin(), meshes.end());
            std::vector<std::uint32_t> index(mesh_index.data(),
                                             mesh_index.data() + mesh_index.shape(0));
            std::vector<Transform> ts = transforms_of(transforms);
            std::optional<Instances> built;
            PythonCall call("build_instances()");
            call.run([&] {
              built.emplace(Instances::build(std::move(shared), std::move(ts), std::move(index),
                                             threads));
            });
            return std::move(*built);
          },
          nb::arg("meshes"), nb::arg("transforms"), nb::arg("mesh_index"), nb::arg("threads") = 0)
      .def(
          "intersect",
          [](const Instances& self, Rows origins, Rows directions, Floats tmin, Floats tmax,
             Out<float> t, Out<std::int32_t> prim, Out<std::int32_t> instance, Out<float> u,
             Out<float> v, unsigned threads, bool include_tmin, std::optional<Ints> exclude_prim,
             std::optional<Ints> exclude_instance) {
            const RayBatchView rays = ray_view(origins, directions, tmin, tmax, include_tmin);
            check_rows(t.shape(0), rays.count, "t");
            check_rows(prim.shape(0), rays.count, "prim");
            check_rows(instance.shape(0), rays.count, "instance");
            check_rows(u.shape(0), rays.count, "u");
            check_rows(v.shape(0), rays.count, "v");
            const InstanceExclusion ex = exclusion(exclude_prim, exclude_instance, rays.count);
            const InstanceHitBatchView hits{t.data(), prim.data(), instance.data(), u.data(),
                                            v.data()};
            PythonCall call("intersect()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] { self.intersect(rays, hits, options, ex); });
          },
          nb::arg("origins"), nb::arg("directions"), nb::arg("tmin"), nb::arg("tmax"),
          nb::arg("t"), nb::arg("prim"), nb::arg("instance"), nb::arg("u"), nb::arg("v"),
          nb::arg("threads") = 0, nb::arg("include_tmin") = false,
          nb::arg("exclude_prim").none() = nb::none(),
          nb::arg("exclude_instance").none() = nb::none())
      .def(
          "occluded",
          [](const Instances& self, Rows origins, Rows directions, Floats tmin, Floats tmax,
             Out<bool> out, unsigned threads, std::optional<Ints> exclude_prim,
             std::optional<Ints> exclude_instance) {
            const RayBatchView rays = ray_view(origins, directions, tmin, tmax, false);
            check_rows(out.shape(0), rays.count, "occluded");
            const InstanceExclusion ex = exclusion(exclude_prim, exclude_instance, rays.count);
            PythonCall call("occluded()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] {
              self.occluded(rays, reinterpret_cast<std::uint8_t*>(out.data()), options, ex);
            });
          },
          nb::arg("origins"), nb::arg("directions"), nb::arg("tmin"), nb::arg("tmax"),
          nb::arg("out"), nb::arg("threads") = 0, nb::arg("exclude_prim").none() = nb::none(),
          nb::arg("exclude_instance").none() = nb::none())
      .def(
          "visible",
          [](const Instances& self, Rows p, Rows q, float eps, Out<bool> out, unsigned threads) {
            check_rows(q.shape(0), p.shape(0), "q");
            check_rows(out.shape(0), p.shape(0), "visible");
            PythonCall call("visible()");
            const QueryOptions options{threads, call.interrupt()};
            call.run([&] {
              self.visible(p.data(), q.data(), p.shape(0), eps,
                           reinterpret_cast<std::uint8_t*>(out.data()), options);
            });
          },
          nb::arg("p"), nb::arg("q"), nb::arg("eps"), nb::arg("out"), nb::arg("threads") = 0)
      .def(
          "set_transforms",
          [](Instances& self, Matrices transforms, const std::string& rebuild,
             double max_sah_growth, unsigned threads) {
            const std::vector<Transform> ts = transforms_of(transforms);
            UpdateOptions options;
            options.rebuild = rebuild_policy(rebuild, "set_transforms()");
            options.max_sah_growth = max_sah_growth;
            options.threads = threads;
            UpdateReport report;
            PythonCall call("set_transforms()");
            call.run([&] { report = self.set_transforms(ts, options); });
            return update_report(report);
          },
          nb::arg("transforms"), nb::arg("rebuild"), nb::arg("max_sah_growth"),
          nb::arg("threads") = 0)
      .def("world_bounds",
           [](const Instances& self) {
             float lo[3], hi[3];
             self.world_bounds(lo, hi);
             return nb::make_tuple(nb::make_tuple(lo[0], lo[1], lo[2]),
                                   nb::make_tuple(hi[0], hi[1], hi[2]));
           })
      .def("stats", [](const Instances& self) {
        const InstanceStats s = self.stats();
        nb::dict d;
        d["instances"] = s.instances;
        d["meshes"] = s.meshes;
        d["triangles"] = s.triangles;
        d["mesh_triangles"] = s.mesh_triangles;
        d["top_nodes"] = s.top_nodes;
        d["top_depth"] = s.top_depth;
        d["top_memory_bytes"] = s.top_memory_bytes;
        d["mesh_memory_bytes"] = s.mesh_memory_bytes;
        d["memory_bytes"] = s.memory_bytes;
        d["top_build_seconds"] = s.top_build_seconds;
        d["top_sah_cost"] = s.top_sah_cost;
        d["top_build_sah_cost"] = s.top_build_sah_cost;
        d["top_refits"] = s.top_refits;
        return d;
      });
}

}  // namespace hitscan_py
