// The registered `dacrt` and `dacrt.sampled` structures: divide-and-conquer ray tracing
// (traversal/dacrt.hpp), with no stored tree; "building" one copies the triangles and boxes.
#pragma once

#include <memory>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "parallel/thread_pool.hpp"
#include "query/structure.hpp"

namespace hitscan {

/// DACRT whose splits weigh each half by its surface area (ray_sampling false) or by the
/// share of a sample of the cell's rays that reach it (Nabata et al. 2013).
std::unique_ptr<Structure> make_dacrt_structure(const Mesh& mesh, const BuildOptions& options,
                                                bool ray_sampling);

}  // namespace hitscan
