// The single list of named structures. Registering a structure here is the only step needed
// for the tests against naive, `hitscan bench` and `hitscan stats` to pick it up; each
// structure's adapter lives in its own *_structure.cpp.
#include "query/bvh2_structure.hpp"
#include "query/cuda_structure.hpp"
#include "query/dacrt_structure.hpp"
#include "query/kdtree_structure.hpp"
#include "query/naive_structure.hpp"
#include "query/octree_structure.hpp"
#include "query/structure.hpp"
#include "query/wide_structure.hpp"

namespace hitscan {

namespace {

std::vector<StructureEntry> make_registry() {
  std::vector<StructureEntry> r;
  r.push_back({"naive", "every ray against every triangle: the reference",
               make_naive_structure});
  r.back().peak_bytes_per_triangle = 100;
  r.push_back({"dacrt",
               "divide-and-conquer ray tracing, no stored tree: rays and triangles split "
               "together (Mora 2011)",
               [](const Mesh& mesh, const BuildOptions& options, ThreadPool&) {
                 return make_dacrt_structure(mesh, options, false);
               }});
  r.back().peak_bytes_per_triangle = 200;
  r.push_back({"dacrt.sampled",
               "dacrt choosing splits by ray sampling (Nabata et al. 2013)",
               [](const Mesh& mesh, const BuildOptions& options, ThreadPool&) {
                 return make_dacrt_structure(mesh, options, true);
               }});
  r.back().peak_bytes_per_triangle = 200;
  for (const auto& [name, description] : bvh2_structure_names()) {
    r.push_back({name, description,
                 [name](const Mesh& mesh, const BuildOptions& options, ThreadPool& pool) {
                   return make_bvh2_structure(name, mesh, options, pool);
                 }});
    r.back().peak_bytes_per_triangle = name == "bvh2.median"      ? 160
                                       : name == "bvh2.sbvh"      ? 420
                                       : name == optimized_name   ? 270
                                                                  : 210;
    r.back().load = load_bvh2_structure;
  }
  r.push_back({"kdtree.sah",
               "kd-tree, SAH with perfect splits in O(N log N) (Wald and Havran 2006)",
               make_kdtree_structure});
  r.back().peak_bytes_per_triangle = 450;  // 3-9 references per triangle
  r.back().load = load_kdtree_structure;
  r.push_back({"octree",
               "octree: 8 equal children per cell, parametric front-to-back traversal "
               "(Revelles et al. 2000)",
               make_octree_structure});
  r.back().peak_bytes_per_triangle = 460;
  r.back().load = load_octree_structure;
  r.push_back({"bvh4", "4-wide BVH collapsed from a binary one, SIMD traversal (Dammertz 2008)",
               make_wide_structure<4>});
  r.back().peak_bytes_per_triangle = 270;
  r.back().load = load_wide_structure<4>;
  r.push_back({"bvh8", "8-wide BVH collapsed from a binary one, SIMD traversal",
               make_wide_structure<8>});
  r.back().peak_bytes_per_triangle = 270;
  r.back().load = load_wide_structure<8>;
  r.push_back({"cuda.bvh2",
               "binary BVH (binned SAH, built on the CPU) traced on a CUDA GPU: while-while "
               "and speculative traversal (Aila and Laine 2009)",
               make_cuda_bvh2_structure, cuda_unavailable_reason});
  return r;
}

}  // namespace

const std::vector<StructureEntry>& registry() {
  static const std::vector<StructureEntry> entries = make_registry();
  return entries;
}

std::vector<std::string> structures() {
  std::vector<std::string> names;
  for (const auto& e : registry())
    if (!e.unavailable || e.unavailable().empty()) names.push_back(e.name);
  return names;
}

std::vector<std::pair<std::string, std::string>> structure_availability() {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& e : registry()) out.emplace_back(e.name, e.unavailable ? e.unavailable() : "");
  return out;
}

}  // namespace hitscan
