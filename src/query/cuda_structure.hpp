// cuda.bvh2: a binned-SAH BVH2 built on the CPU, flattened and traced on a CUDA device.
#pragma once

#include <memory>
#include <string>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "parallel/thread_pool.hpp"
#include "query/structure.hpp"

namespace hitscan {

/// "" when cuda.* structures can be built here, else the reason (no CUDA in this build, or
/// no usable device).
std::string cuda_unavailable_reason();

std::unique_ptr<Structure> make_cuda_bvh2_structure(const Mesh& mesh, const BuildOptions& options,
                                                    ThreadPool& pool);

}  // namespace hitscan
