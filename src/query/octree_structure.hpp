// The registered `octree` structure: builders/octree + traversal/octree.
#pragma once

#include <memory>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "parallel/thread_pool.hpp"
#include "query/structure.hpp"

namespace hitscan {

/// An octree over the mesh (leaf size options.max_leaf_size), built single-threaded.
std::unique_ptr<Structure> make_octree_structure(const Mesh& mesh, const BuildOptions& options,
                                                 ThreadPool& pool);
/// octree from what its save() wrote.
std::unique_ptr<Structure> load_octree_structure(ByteReader& in, const Mesh& mesh,
                                                 const BuildOptions& options);

}  // namespace hitscan
