// The sink of all-hits queries (Accel::intersect_all, count_hits): it keeps the hits of each
// ray of a chunk of rays, and at the ray's end sorts them, counts each triangle once, merges
// crossings of shared edges and vertices, and keeps the nearest max_hits.
#pragma once

#include <cstdint>
#include <vector>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

struct HitRecord {
  float t, u, v;
  std::uint32_t prim;
};

class RayHitCollector final : public HitSink {
 public:
  /// counts[i] receives ray i's number of hits. keep = false counts without keeping them.
  RayHitCollector(const Mesh& mesh, const AllHitsOptions& options, std::uint32_t* counts,
                  bool keep);

  void begin_ray() override;
  void add(RayQuery& q, const TriangleHit& hit, std::uint32_t prim) override;
  void end_ray(std::size_t ray, const RayQuery& q) override;

  /// The kept hits of every ray so far, ray after ray in the order they were traced.
  std::vector<HitRecord>& records() { return records_; }

 private:
  /// Puts the current ray's hits in their final order and form; returns how many remain.
  std::size_t settle(const RayQuery& q);

  const Mesh& mesh_;
  AllHitsOptions options_;
  std::uint32_t* counts_;
  bool keep_;
  std::vector<HitRecord> records_;
  std::size_t ray_start_ = 0;
  std::size_t settle_at_ = 0;  // the current ray's hit count that prompts a settle (max_hits)
};

}  // namespace hitscan
