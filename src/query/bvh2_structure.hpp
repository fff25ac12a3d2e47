// bvh2.*: the binary BVH builders (median, full sweep, binned SAH, SBVH, reinsertion) with
// the shared ordered traversal; also the binary trees the wide BVHs collapse.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "layouts/bvh2.hpp"
#include "parallel/thread_pool.hpp"
#include "query/structure.hpp"

namespace hitscan {

/// The bvh2.* structures: (name, description), in registry order.
std::vector<std::pair<std::string, std::string>> bvh2_structure_names();

/// The named bvh2.* structure.
std::unique_ptr<Structure> make_bvh2_structure(const std::string& name, const Mesh& mesh,
                                               const BuildOptions& options, ThreadPool& pool);

/// A bvh2.* structure from what its save() wrote (any builder's: the tree is the same type).
std::unique_ptr<Structure> load_bvh2_structure(ByteReader& in, const Mesh& mesh,
                                               const BuildOptions& options);

/// The named binary BVH over the mesh (a bvh2.* name, validated), for the wide BVHs.
Bvh2 build_bvh2(const std::string& name, const Mesh& mesh, const BuildOptions& options,
                ThreadPool& pool);

/// The name of the reinsertion optimiser, which cannot start from itself.
inline constexpr const char* optimized_name = "bvh2.optimized";

}  // namespace hitscan
