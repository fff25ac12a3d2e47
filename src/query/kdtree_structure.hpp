// kdtree.sah: the SAH kd-tree (builders/kdtree_sah) with its front-to-back traversal.
#pragma once

#include <memory>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "parallel/thread_pool.hpp"
#include "query/structure.hpp"

namespace hitscan {

std::unique_ptr<Structure> make_kdtree_structure(const Mesh& mesh, const BuildOptions& options,
                                                 ThreadPool& pool);
/// kdtree.sah from what its save() wrote.
std::unique_ptr<Structure> load_kdtree_structure(ByteReader& in, const Mesh& mesh,
                                                 const BuildOptions& options);

}  // namespace hitscan
