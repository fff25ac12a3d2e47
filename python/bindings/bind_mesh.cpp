// Mesh from (V, 3) float32/float64 vertices and (F, 3) int32/int64/uint32 faces (C order).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>

#include "bindings.hpp"
#include "python_call.hpp"
#include "hitscan/mesh.hpp"

namespace nb = nanobind;
using hitscan::Mesh;

namespace hitscan_py {

namespace {

template <typename Real>
using Vertices = nb::ndarray<const Real, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
template <typename Index>
using Faces = nb::ndarray<const Index, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;

template <typename Real, typename Index>
void add_constructor(nb::class_<Mesh>& cls) {
  cls.def("__init__", [](Mesh* self, Vertices<Real> v, Faces<Index> f) {
    Mesh mesh;
    PythonCall("build()").run([&] {
      mesh = Mesh::from_arrays(v.data(), v.shape(0), f.data(), f.shape(0), "build()");
    });
    new (self) Mesh(std::move(mesh));
  }, nb::arg("vertices"), nb::arg("faces"));
}

}  // namespace

void bind_mesh(nb::module_& m) {
  nb::class_<Mesh> cls(m, "Mesh", "Validated triangle mesh (float32 vertices, uint32 faces).");
  add_constructor<float, std::int32_t>(cls);
  add_constructor<float, std::int64_t>(cls);
  add_constructor<float, std::uint32_t>(cls);
  add_constructor<double, std::int32_t>(cls);
  add_constructor<double, std::int64_t>(cls);
  add_constructor<double, std::uint32_t>(cls);
  cls.def_prop_ro("triangle_count", &Mesh::triangle_count)
      .def_prop_ro("vertex_count", [](const Mesh& mesh) { return mesh.vertices().size(); })
      .def_prop_ro("degenerate_count", &Mesh::degenerate_count)
      .def_prop_ro("bounds", [](const Mesh& mesh) {
        const auto lo = mesh.bounds_min(), hi = mesh.bounds_max();
        return std::make_tuple(std::make_tuple(lo.x, lo.y, lo.z), std::make_tuple(hi.x, hi.y, hi.z));
      });
}

}  // namespace hitscan_py
