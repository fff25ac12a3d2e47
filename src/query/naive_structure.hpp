// naive: every ray against every triangle, the reference every other structure is tested
// against.
#pragma once

#include <memory>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "parallel/thread_pool.hpp"
#include "query/structure.hpp"

namespace hitscan {

std::unique_ptr<Structure> make_naive_structure(const Mesh& mesh, const BuildOptions& options,
                                                ThreadPool& pool);

}  // namespace hitscan
