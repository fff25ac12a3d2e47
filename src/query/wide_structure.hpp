// bvh4, bvh8: a binary BVH collapsed to width 4 or 8, traced by the SIMD kernels of one
// instruction set.
#pragma once

#include <memory>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "parallel/thread_pool.hpp"
#include "query/structure.hpp"

namespace hitscan {

template <int N>
std::unique_ptr<Structure> make_wide_structure(const Mesh& mesh, const BuildOptions& options,
                                               ThreadPool& pool);
/// A bvh4/bvh8 from what its save() wrote; the kernels are chosen on this machine.
template <int N>
std::unique_ptr<Structure> load_wide_structure(ByteReader& in, const Mesh& mesh,
                                               const BuildOptions& options);

}  // namespace hitscan
