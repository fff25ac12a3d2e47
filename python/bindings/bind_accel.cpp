// Accel: build, and the batch queries writing into caller-allocated numpy arrays. The GIL is
// released while tracing, so several Python threads can query one scene at once.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/map.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "bindings.hpp"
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

// tmin/tmax arrive as (1,) to broadcast or (N,) per ray; the Python layer has checked lengths.
RayBatchView ray_view(const Rows& origins, const Rows& directions, const Floats& tmin,
                      const Floats& tmax) {
  const std::size_t n = origins.shape(0);
  auto check = [n](std::size_t got, const char* name) {
    if (got != n)
      throw Error(ErrorCode::invalid_shape, std::string(name) + " has " + std::to_string(got) +
                                                " rows; expected " + std::to_string(n));
  };
  check(directions.shape(0), "directions");
  if (tmin.shape(0) != 1) check(tmin.shape(0), "tmin");
  if (tmax.shape(0) != 1) check(tmax.shape(0), "tmax");
  return {origins.data(),       directions.data(), tmin.data(), tmin.shape(0) == 1 ? 0u : 1u,
          tmax.data(),          tmax.shape(0) == 1 ? 0u : 1u, n};
}

template <typename T>
void check_out(const Out<T>& out, std::size_t n, const char* name) {
  if (out.shape(0) != n)
    throw Error(ErrorCode::invalid_shape, std::string(name) + " output has " +
                                              std::to_string(out.shape(0)) + " entries; expected " +
                                              std::to_string(n));
}

}  // namespace

void bind_accel(nb::module_& m) {
  m.def("structures", &structures, "Names of every registered structure.");

  nb::class_<Accel>(m, "Accel", "A built acceleration structure over a copy of a mesh.")
      .def_static(
          "build",
          [](const Mesh& mesh, const std::string& structure, unsigned threads,
             std::uint32_t max_leaf_size) {
            BuildOptions options;
            options.structure = structure;
            options.threads = threads;
            options.max_leaf_size = max_leaf_size;
            Mesh copy = mesh;
            nb::gil_scoped_release release;
            return Accel::build(std::move(copy), options);
          },
          nb::arg("mesh"), nb::arg("structure"), nb::arg("threads") = 0,
          nb::arg("max_leaf_size") = BuildOptions{}.max_leaf_size)
      .def(
          "intersect",
          [](const Accel& self, Rows origins, Rows directions, Floats tmin, Floats tmax,
             Out<float> t, Out<std::int32_t> prim, Out<float> u, Out<float> v, unsigned threads) {
            const RayBatchView rays = ray_view(origins, directions, tmin, tmax);
            check_out(t, rays.count, "t");
            check_out(prim, rays.count, "prim");
            check_out(u, rays.count, "u");
            check_out(v, rays.count, "v");
            nb::gil_scoped_release release;
            self.intersect(rays, {t.data(), prim.data(), u.data(), v.data()}, {threads});
          },
          nb::arg("origins"), nb::arg("directions"), nb::arg("tmin"), nb::arg("tmax"),
          nb::arg("t"), nb::arg("prim"), nb::arg("u"), nb::arg("v"), nb::arg("threads") = 0)
      .def(
          "occluded",
          [](const Accel& self, Rows origins, Rows directions, Floats tmin, Floats tmax,
             Out<bool> out, unsigned threads) {
            const RayBatchView rays = ray_view(origins, directions, tmin, tmax);
            check_out(out, rays.count, "occluded");
            nb::gil_scoped_release release;
            self.occluded(rays, reinterpret_cast<std::uint8_t*>(out.data()), {threads});
          },
          nb::arg("origins"), nb::arg("directions"), nb::arg("tmin"), nb::arg("tmax"),
          nb::arg("out"), nb::arg("threads") = 0)
      .def(
          "visible",
          [](const Accel& self, Rows p, Rows q, float eps, Out<bool> out, unsigned threads) {
            if (q.shape(0) != p.shape(0))
              throw Error(ErrorCode::invalid_shape,
                          "visible(): q has " + std::to_string(q.shape(0)) + " rows; expected " +
                              std::to_string(p.shape(0)) + " (as many as p)");
            check_out(out, p.shape(0), "visible");
            nb::gil_scoped_release release;
            self.visible(p.data(), q.data(), p.shape(0), eps,
                         reinterpret_cast<std::uint8_t*>(out.data()), {threads});
          },
          nb::arg("p"), nb::arg("q"), nb::arg("eps"), nb::arg("out"), nb::arg("threads") = 0)
      .def("stats", [](const Accel& self) {
        const AccelStats s = self.stats();
        nb::dict d;
        d["structure"] = s.structure;
        d["triangles"] = s.triangles;
        d["nodes"] = s.nodes;
        d["leaves"] = s.leaves;
        d["depth"] = s.depth;
        d["memory_bytes"] = s.memory_bytes;
        d["build_seconds"] = s.build_seconds;
        for (const auto& [key, value] : s.extra) d[key.c_str()] = value;
        return d;
      });
}

}  // namespace hitscan_py
