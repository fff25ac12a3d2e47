#include "query/all_hits.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include "geometry/triangle.hpp"

namespace hitscan {

namespace {

/// The edge or vertex of its triangle a hit lies on, by position (so that meshes whose
/// triangles do not share vertex indices merge too): the vertices of nonzero weight, when one
/// or two weights are exactly zero; none for a hit inside the triangle.
struct Crossing {
  int vertices = 0;
  Vec3f p[2];

  bool operator==(const Crossing& o) const {
    if (vertices != o.vertices) return false;
    for (int k = 0; k < vertices; ++k)
      if (p[k].x != o.p[k].x || p[k].y != o.p[k].y || p[k].z != o.p[k].z) return false;
    return true;
  }
};

bool before(Vec3f a, Vec3f b) { return std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z); }

Crossing crossing_of(const Mesh& mesh, const WatertightRay& wr, std::uint32_t prim) {
  const auto verts = mesh.vertices();
  const Mesh::Face& f = mesh.faces()[prim];
  const Vec3f corner[3] = {verts[f[0]], verts[f[1]], verts[f[2]]};
  // The weights the kernels decided the hit with (the same arithmetic, bitwise).
  const ShearedTriangle s = with_dominant_axis(wr, [&]<int KZ>() {
    return shear_triangle<KZ>(wr, Triangle{corner[0], corner[1], corner[2]});
  });
  const float weight[3] = {s.u, s.v, s.w};
  Crossing c;
  if (weight[0] != 0.0f && weight[1] != 0.0f && weight[2] != 0.0f) return c;
  for (int k = 0; k < 3; ++k)
    if (weight[k] != 0.0f) c.p[c.vertices++] = corner[k];
  if (c.vertices == 2 && before(c.p[1], c.p[0])) std::swap(c.p[0], c.p[1]);
  return c;
}

}  // namespace

RayHitCollector::RayHitCollector(const Mesh& mesh, const AllHitsOptions& options,
                                 std::uint32_t* counts, bool keep)
    : mesh_(mesh), options_(options), counts_(counts), keep_(keep) {}

void RayHitCollector::begin_ray() {
  ray_start_ = records_.size();
  settle_at_ = options_.max_hits + std::max<std::size_t>(options_.max_hits, 8);
}

void RayHitCollector::add(RayQuery& q, const TriangleHit& hit, std::uint32_t prim) {
  records_.push_back({hit.t, hit.u, hit.v, prim});
  if (options_.max_hits == 0 || records_.size() - ray_start_ < settle_at_) return;
  // Enough hits to keep only the nearest: beyond the k-th crossing (ties with it included)
  // nothing can enter the answer, since later hits only add crossings or merge into kept ones.
  const std::size_t kept = settle(q);
  if (kept == options_.max_hits)
    q.tmax = std::nextafter(records_.back().t, std::numeric_limits<float>::infinity());
  settle_at_ = kept + std::max<std::size_t>(options_.max_hits, 8);
}

void RayHitCollector::end_ray(std::size_t ray, const RayQuery& q) {
  counts_[ray] = static_cast<std::uint32_t>(settle(q));
  if (!keep_) records_.resize(ray_start_);
}

std::size_t RayHitCollector::settle(const RayQuery& q) {
  const auto first = records_.begin() + std::ptrdiff_t(ray_start_);
  auto last = records_.end();
  // Each triangle once: a structure may store it in several leaves (its t is the same there).
  std::sort(first, last, [](const HitRecord& a, const HitRecord& b) {
    return std::tie(a.prim, a.t) < std::tie(b.prim, b.t);
  });
  last = std::unique(first, last, [](const HitRecord& a, const HitRecord& b) {
    return a.prim == b.prim;
  });
  std::sort(first, last, [](const HitRecord& a, const HitRecord& b) {
    return std::tie(a.t, a.prim) < std::tie(b.t, b.prim);
  });
  if (options_.dedup == Dedup::shared && last - first > 1) {
    // A crossing of a shared edge or vertex is kept once, by its first hit in (t, prim)
    // order. Hits inside a triangle are distinct crossings and are never compared.
    const WatertightRay wr = WatertightRay::make(q.org, q.dir);
    thread_local std::vector<Crossing> seen;  // few: only hits on an edge or vertex
    seen.clear();
    auto out = first;
    for (auto it = first; it != last; ++it) {
      const Crossing c = crossing_of(mesh_, wr, it->prim);
      if (c.vertices > 0) {
        if (std::find(seen.begin(), seen.end(), c) != seen.end()) continue;
        seen.push_back(c);
      }
      *out++ = *it;
    }
    last = out;
  }
  if (options_.max_hits && std::size_t(last - first) > options_.max_hits)
    last = first + std::ptrdiff_t(options_.max_hits);
  records_.erase(last, records_.end());
  return records_.size() - ray_start_;
}

}  // namespace hitscan
