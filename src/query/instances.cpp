// Instances: a top-level BVH2 over the instances' world boxes, each leaf one instance. A ray
// walks the top level front to back; at an instance it is mapped into the mesh's space
// (origin and direction by the inverse transform, in double, the direction not normalised so
// that t means the same in both spaces) and traced through the mesh's own structure, with
// its interval cut to the closest hit found so far.
#include "hitscan/instances.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "builders/binned_sah.hpp"
#include "builders/cost_model.hpp"
#include "builders/prim_ref.hpp"
#include "geometry/aabb.hpp"
#include "hitscan/error.hpp"
#include "optimize/refit.hpp"
#include "query/batch_run.hpp"
#include "query/structure.hpp"
#include "query/validate_input.hpp"
#include "traversal/bvh2.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

namespace {

/// An instance's map from world to mesh space: p_mesh = linear * (p_world - offset).
struct Inverse {
  double linear[3][3];
  double offset[3];
};

/// Refuses a transform that is not finite or not invertible in float precision (its
/// determinant below 1e-18 of the cube of its largest linear entry: the mapped rays would be
/// noise). Returns the inverse.
Inverse invert(const Transform& t, std::size_t i, const char* where) {
  double a[3][3], scale = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      if (!std::isfinite(t.m[r][c]))
        throw Error(ErrorCode::non_finite, std::string(where) + ": transforms[" +
                                               std::to_string(i) + "] has " +
                                               format_number(t.m[r][c]) + " at row " +
                                               std::to_string(r) + ", column " +
                                               std::to_string(c) + "; expected finite values");
      if (c < 3) a[r][c] = t.m[r][c], scale = std::max(scale, std::abs(a[r][c]));
    }
  const double det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                     a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                     a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
  if (!(std::abs(det) > 1e-18 * scale * scale * scale))
    throw Error(ErrorCode::invalid_option,
                std::string(where) + ": transforms[" + std::to_string(i) +
                    "] is singular (determinant " + format_number(det) +
                    " of its 3x3 part); expected an invertible affine map");
  Inverse inv;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      // The cofactor of a[c][r] over the determinant.
      const int r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
      inv.linear[r][c] = (a[r1][c1] * a[r2][c2] - a[r1][c2] * a[r2][c1]) / det;
    }
  for (int r = 0; r < 3; ++r) inv.offset[r] = t.m[r][3];
  return inv;
}

/// The world box of a mesh box under t: its 8 corners mapped in double, rounded outwards.
Aabb world_box(const Transform& t, Vec3f lo, Vec3f hi) {
  Aabb box;
  if (lo.x > hi.x || lo.y > hi.y || lo.z > hi.z) return box;
  double wlo[3], whi[3];
  for (int r = 0; r < 3; ++r) {
    // Per row, each term's smaller and larger end: the extremes over the corners.
    double low = t.m[r][3], high = t.m[r][3];
    for (int c = 0; c < 3; ++c) {
      const double x0 = double(t.m[r][c]) * lo[c], x1 = double(t.m[r][c]) * hi[c];
      low += std::min(x0, x1), high += std::max(x0, x1);
    }
    wlo[r] = low, whi[r] = high;
  }
  const float inf = std::numeric_limits<float>::infinity();
  for (int r = 0; r < 3; ++r) {
    box.lo[r] = std::nextafter(float(wlo[r]), -inf);
    box.hi[r] = std::nextafter(float(whi[r]), inf);
  }
  return box;
}

/// One ray through one instance's mesh: the mapped ray, traced with the interval so far.
struct MappedRay {
  float org[3], dir[3];
  MappedRay(const Inverse& inv, Vec3f o, Vec3f d) {
    const double rel[3] = {double(o.x) - inv.offset[0], double(o.y) - inv.offset[1],
                           double(o.z) - inv.offset[2]};
    for (int r = 0; r < 3; ++r) {
      org[r] = float(inv.linear[r][0] * rel[0] + inv.linear[r][1] * rel[1] +
                     inv.linear[r][2] * rel[2]);
      dir[r] = float(inv.linear[r][0] * d.x + inv.linear[r][1] * d.y + inv.linear[r][2] * d.z);
    }
  }
};

constexpr std::size_t instance_ray_grain = 64;

// exclude names an instance and one of its mesh's triangles, or none.
void check_exclusion(const InstanceExclusion& ex, std::size_t count,
                     const std::vector<std::uint32_t>& mesh_index,
                     const std::vector<std::shared_ptr<const Accel>>& meshes, const char* where) {
  if (!ex.prim && !ex.instance) return;
  if (!ex.prim || !ex.instance)
    throw Error(ErrorCode::invalid_shape, std::string(where) +
                                              ": exclude needs both prim and instance arrays");
  for (std::size_t i = 0; i < count; ++i) {
    const std::int32_t inst = ex.instance[i], prim = ex.prim[i];
    if (inst == invalid_prim || prim == invalid_prim) continue;
    if (inst < 0 || std::size_t(inst) >= mesh_index.size())
      throw Error(ErrorCode::index_out_of_range,
                  std::string(where) + ": exclude_instance[" + std::to_string(i) + "] = " +
                      std::to_string(inst) + "; expected -1 (none) or an instance in [0, " +
                      std::to_string(mesh_index.size()) + ")");
    const std::size_t triangles = meshes[mesh_index[inst]]->mesh().triangle_count();
    if (prim < 0 || std::size_t(prim) >= triangles)
      throw Error(ErrorCode::index_out_of_range,
                  std::string(where) + ": exclude_prim[" + std::to_string(i) + "] = " +
                      std::to_string(prim) + "; expected -1 (none) or a triangle id of instance " +
                      std::to_string(inst) + "'s mesh, in [0, " + std::to_string(triangles) + ")");
  }
}

void check_no_exclude_prim(const RayBatchView& rays, const char* where) {
  if (rays.exclude_prim)
    throw Error(ErrorCode::invalid_option,
                std::string(where) + ": rays.exclude_prim names no instance; pass an "
                                     "InstanceExclusion instead");
}

}  // namespace

struct Instances::Impl {
  std::vector<std::shared_ptr<const Accel>> meshes;
  std::vector<Transform> transforms;
  std::vector<std::uint32_t> mesh_index;
  std::vector<Inverse> inverses;
  std::vector<Aabb> boxes;      // each instance's world box (empty for a mesh of no triangles)
  std::vector<Vec3f> mesh_lo, mesh_hi;  // the meshes' bounds the boxes were made from
  Bvh2 top;                     // leaves: one instance each, prim_ids = instance indices
  Aabb scene;
  double build_sah = 0, build_box_per_area = 1, top_seconds = 0;
  std::size_t refits = 0;

  /// A mesh updated (Accel::update) since its instances' boxes were made would be missed
  /// where it grew: refused until set_transforms() refits the top level to it.
  void check_meshes(const char* where) const {
    for (std::size_t k = 0; k < meshes.size(); ++k) {
      const Vec3f lo = meshes[k]->mesh().bounds_min(), hi = meshes[k]->mesh().bounds_max();
      for (int a = 0; a < 3; ++a)
        if (lo[a] != mesh_lo[k][a] || hi[a] != mesh_hi[k][a])
          throw Error(ErrorCode::invalid_option,
                      std::string(where) + ": mesh " + std::to_string(k) +
                          " moved since the instances' boxes were made (its Accel was updated); "
                          "call set_transforms() to refit the top level to it");
    }
  }

  /// What both queries check before any answer is written.
  void check_query(const RayBatchView& rays, const QueryOptions& options,
                   const InstanceExclusion& exclude, const char* where) const {
    check_no_exclude_prim(rays, where);
    validate_batch(rays, where, options.threads);
    check_exclusion(exclude, rays.count, mesh_index, meshes, where);
    check_meshes(where);
  }

  template <bool any_hit>
  bool trace(const RayBatchView& rays, std::size_t i, const InstanceExclusion& exclude,
             float& t_best, std::int32_t& prim, std::int32_t& instance, float& u, float& v) const;
};

namespace {

double box_per_area(const Aabb& scene, const std::vector<Aabb>& boxes) {
  double area = 0;
  for (const Aabb& b : boxes) area += b.precise_half_area();
  return area > 0 ? scene.precise_half_area() / area : 1.0;
}

Bvh2 build_top(const std::vector<Aabb>& boxes, unsigned threads) {
  std::vector<PrimRef> refs;
  for (std::size_t i = 0; i < boxes.size(); ++i)
    if (!boxes[i].empty())
      refs.push_back({boxes[i], boxes[i].centroid(), static_cast<std::uint32_t>(i)});
  if (refs.empty()) return {};
  BinnedSahConfig config;
  // An instance costs a whole traversal of its mesh: always worth a box of its own.
  config.max_leaf_size = 1;
  config.threads = threads;
  return build_binned_sah(refs, config, ThreadPool::global());
}

Aabb root_box(const Bvh2& top) { return top.nodes.empty() ? Aabb{} : top.nodes[0].box; }

/// The SAH cost of a top level (instances as leaves of cost 1), 0 with no instance.
double top_cost(const Bvh2& top) { return top.nodes.empty() ? 0.0 : sah_cost(top, SahCosts{}); }

/// Where the instances lie: the meshes' bounds now, each transform's inverse and world box.
/// Throws, naming the transform, for a bad one (build and set_transforms check the same).
struct Placements {
  std::vector<Vec3f> mesh_lo, mesh_hi;
  std::vector<Inverse> inverses;
  std::vector<Aabb> boxes;

  Placements(const std::vector<std::shared_ptr<const Accel>>& meshes,
             const std::vector<Transform>& transforms,
             const std::vector<std::uint32_t>& mesh_index, const char* where) {
    for (const auto& m : meshes)
      mesh_lo.push_back(m->mesh().bounds_min()), mesh_hi.push_back(m->mesh().bounds_max());
    inverses.reserve(transforms.size());
    boxes.reserve(transforms.size());
    for (std::size_t i = 0; i < transforms.size(); ++i) {
      inverses.push_back(invert(transforms[i], i, where));
      const std::uint32_t k = mesh_index[i];
      boxes.push_back(world_box(transforms[i], mesh_lo[k], mesh_hi[k]));
    }
  }
};

}  // namespace

template <bool any_hit>
bool Instances::Impl::trace(const RayBatchView& rays, std::size_t i,
                            const InstanceExclusion& exclude, float& t_best, std::int32_t& prim,
                            std::int32_t& instance, float& u, float& v) const {
  prim = instance = invalid_prim;
  t_best = rays.t_max(i);
  if (top.nodes.empty()) return false;
  RayQuery q;  // the world ray; q.tmax falls to the closest hit found so far
  q.org = rays.origin(i), q.dir = rays.direction(i);
  q.tmin = rays.t_min(i), q.tmax = t_best;
  const std::int32_t skip_instance = exclude.instance ? exclude.instance[i] : invalid_prim;
  const std::int32_t skip_prim = exclude.prim ? exclude.prim[i] : invalid_prim;
  bool blocked = false;
  NoCounters counters;
  walk_bvh2(top, BoxRay::make(q.org, q.dir), q, counters, [&](const Bvh2Node& n) {
    for (std::uint32_t k = n.index; k < n.index + n.count; ++k) {
      const std::uint32_t id = top.prim_ids[k];
      const MappedRay mapped(inverses[id], q.org, q.dir);
      const float t_end = q.tmax;
      const std::int32_t skip = skip_instance == std::int32_t(id) ? skip_prim : invalid_prim;
      RayBatchView one{mapped.org, mapped.dir, &q.tmin, 0, &t_end, 0, 1};
      one.exclude_prim = skip != invalid_prim ? &skip : nullptr;
      const Structure& structure = accel_structure(*meshes[mesh_index[id]]);
      if constexpr (any_hit) {
        std::uint8_t hit = 0;
        structure.occluded(one, 0, 1, &hit, nullptr);
        if (hit) return blocked = true;
      } else {
        float t, hu, hv;
        std::int32_t p;
        structure.intersect(one, 0, 1, {&t, &p, &hu, &hv}, nullptr);
        if (p != invalid_prim && t < q.tmax)
          q.tmax = t, prim = p, instance = std::int32_t(id), u = hu, v = hv;
      }
    }
    return false;
  });
  t_best = q.tmax;
  return blocked;
}

Instances::Instances(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Instances::Instances(Instances&&) noexcept = default;
Instances& Instances::operator=(Instances&&) noexcept = default;
Instances::~Instances() = default;

Instances Instances::build(std::vector<std::shared_ptr<const Accel>> meshes,
                           std::vector<Transform> transforms,
                           std::vector<std::uint32_t> mesh_index, unsigned threads) {
  const char* where = "build_instances()";
  const auto start = std::chrono::steady_clock::now();
  if (transforms.size() != mesh_index.size())
    throw Error(ErrorCode::invalid_shape,
                std::string(where) + ": " + std::to_string(transforms.size()) +
                    " transforms and " + std::to_string(mesh_index.size()) +
                    " mesh indices; expected one of each per instance");
  for (std::size_t k = 0; k < meshes.size(); ++k)
    if (!meshes[k])
      throw Error(ErrorCode::invalid_option,
                  std::string(where) + ": meshes[" + std::to_string(k) + "] is null");
  auto impl = std::make_unique<Impl>();
  for (std::size_t i = 0; i < mesh_index.size(); ++i)
    if (mesh_index[i] >= meshes.size())
      throw Error(ErrorCode::index_out_of_range,
                  std::string(where) + ": mesh_index[" + std::to_string(i) + "] = " +
                      std::to_string(mesh_index[i]) + "; expected an index in [0, " +
                      std::to_string(meshes.size()) + ")");
  Placements placed(meshes, transforms, mesh_index, where);
  impl->mesh_lo = std::move(placed.mesh_lo), impl->mesh_hi = std::move(placed.mesh_hi);
  impl->inverses = std::move(placed.inverses);
  impl->boxes = std::move(placed.boxes);
  impl->meshes = std::move(meshes);
  impl->transforms = std::move(transforms);
  impl->mesh_index = std::move(mesh_index);
  impl->top = build_top(impl->boxes, threads);
  impl->scene = root_box(impl->top);
  impl->build_sah = top_cost(impl->top);
  impl->build_box_per_area = box_per_area(impl->scene, impl->boxes);
  impl->top_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return Instances(std::move(impl));
}

UpdateReport Instances::set_transforms(const std::vector<Transform>& transforms,
                                       const UpdateOptions& options) {
  const char* where = "set_transforms()";
  const auto start = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  if (transforms.size() != s.transforms.size())
    throw Error(ErrorCode::invalid_shape,
                std::string(where) + ": " + std::to_string(transforms.size()) +
                    " transforms; expected one per instance (" +
                    std::to_string(s.transforms.size()) + ")");
  if (options.rebuild == Rebuild::automatic && !(options.max_sah_growth >= 1.0))
    throw Error(ErrorCode::invalid_option, std::string(where) + ": max_sah_growth = " +
                                               format_number(options.max_sah_growth) +
                                               "; expected a number >= 1");
  // Everything new is made aside, then swapped in: a refused call changes nothing.
  Placements placed(s.meshes, transforms, s.mesh_index, where);
  const std::vector<Aabb>& boxes = placed.boxes;
  // The top tree keeps the instances it was built over (every mesh has vertices, so every
  // world box stays non-empty); only their boxes move.
  UpdateReport report;
  Bvh2 top = s.top;
  double build_sah = s.build_sah, build_box_per_area = s.build_box_per_area;
  std::size_t refits = s.refits;
  const auto growth_of = [&](const Bvh2& t, double cost) {
    const double now = cost * box_per_area(root_box(t), boxes);
    const double then = build_sah * build_box_per_area;
    return then > 0 ? now / then : 1.0;
  };
  bool rebuild = options.rebuild == Rebuild::always;
  if (!rebuild) {
    refit(top, std::span<const Aabb>(boxes), ThreadPool::global(), options.threads);
    report.refitted = true;
    report.refit_sah_cost = top_cost(top);
    report.refit_sah_growth = growth_of(top, report.refit_sah_cost);
    rebuild = options.rebuild == Rebuild::automatic &&
              report.refit_sah_growth > options.max_sah_growth;
    ++refits;
  }
  if (rebuild) {
    top = build_top(boxes, options.threads);
    build_sah = top_cost(top);
    build_box_per_area = box_per_area(root_box(top), boxes);
    refits = 0;
    report.rebuilt = true;
  }
  report.sah_cost = top_cost(top);
  report.build_sah_cost = build_sah;
  report.sah_growth = growth_of(top, report.sah_cost);
  s.transforms = transforms;
  s.inverses = std::move(placed.inverses);
  s.boxes = std::move(placed.boxes);
  s.mesh_lo = std::move(placed.mesh_lo), s.mesh_hi = std::move(placed.mesh_hi);
  s.top = std::move(top);
  s.scene = root_box(s.top);
  s.build_sah = build_sah, s.build_box_per_area = build_box_per_area, s.refits = refits;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  s.top_seconds = report.seconds;
  return report;
}

void Instances::intersect(const RayBatchView& rays, const InstanceHitBatchView& hits,
                          const QueryOptions& options, const InstanceExclusion& exclude) const {
  const char* where = "intersect()";
  impl_->check_query(rays, options, exclude, where);
  parallel_chunks(rays.count, instance_ray_grain, options, where,
                  [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      float t, u = 0, v = 0;
      std::int32_t prim, instance;
      impl_->trace<false>(rays, i, exclude, t, prim, instance, u, v);
      const bool found = prim != invalid_prim;
      hits.t[i] = found ? t : std::numeric_limits<float>::infinity();
      hits.prim[i] = prim;
      if (hits.instance) hits.instance[i] = instance;
      if (hits.u) hits.u[i] = found ? u : 0.0f;
      if (hits.v) hits.v[i] = found ? v : 0.0f;
    }
  });
}

void Instances::occluded(const RayBatchView& rays, std::uint8_t* out,
                         const QueryOptions& options, const InstanceExclusion& exclude) const {
  const char* where = "occluded()";
  impl_->check_query(rays, options, exclude, where);
  parallel_chunks(rays.count, instance_ray_grain, options, where,
                  [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      float t, u, v;
      std::int32_t prim, instance;
      out[i] = impl_->trace<true>(rays, i, exclude, t, prim, instance, u, v) ? 1 : 0;
    }
  });
}

void Instances::visible(const float* p, const float* q, std::size_t count, float eps,
                        std::uint8_t* out, const QueryOptions& options) const {
  const SegmentRays segments(p, q, count, eps, impl_->scene.lo, impl_->scene.hi, "visible()");
  occluded(segments.rays(p), out, options);
  for (std::size_t i = 0; i < count; ++i) out[i] = out[i] ? 0 : 1;
}

std::size_t Instances::instances() const { return impl_->transforms.size(); }
std::size_t Instances::meshes() const { return impl_->meshes.size(); }
const Accel& Instances::mesh(std::size_t k) const { return *impl_->meshes.at(k); }
const std::shared_ptr<const Accel>& Instances::shared_mesh(std::size_t k) const {
  return impl_->meshes.at(k);
}
const Transform& Instances::transform(std::size_t i) const { return impl_->transforms.at(i); }
std::uint32_t Instances::mesh_index(std::size_t i) const { return impl_->mesh_index.at(i); }

void Instances::world_bounds(float lower[3], float upper[3]) const {
  for (int a = 0; a < 3; ++a) lower[a] = impl_->scene.lo[a], upper[a] = impl_->scene.hi[a];
}

InstanceStats Instances::stats() const {
  const Impl& s = *impl_;
  InstanceStats st;
  st.instances = s.transforms.size();
  st.meshes = s.meshes.size();
  for (std::size_t i = 0; i < st.instances; ++i)
    st.triangles += s.meshes[s.mesh_index[i]]->mesh().triangle_count();
  for (const auto& m : s.meshes) {
    AccelStats ms;  // the cheap figures only: Accel::stats() would compute every mesh's EPO
    accel_structure(*m).fill_stats(ms);
    st.mesh_triangles += m->mesh().triangle_count();
    st.mesh_memory_bytes += ms.memory_bytes;
  }
  st.top_nodes = s.top.nodes.size();
  st.top_depth = s.top.nodes.empty() ? 0 : s.top.depth();
  st.top_memory_bytes = s.top.nodes.size() * sizeof(Bvh2Node) +
                        s.top.prim_ids.size() * sizeof(std::uint32_t) +
                        st.instances * (sizeof(Transform) + sizeof(Inverse) + sizeof(Aabb) +
                                        sizeof(std::uint32_t));
  st.memory_bytes = st.top_memory_bytes + st.mesh_memory_bytes;
  st.top_build_seconds = s.top_seconds;
  st.top_sah_cost = top_cost(s.top);
  st.top_build_sah_cost = s.build_sah;
  st.top_refits = s.refits;
  return st;
}

}  // namespace hitscan
