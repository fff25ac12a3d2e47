// Tie-aware comparison of a candidate structure against the naive reference on the same rays.
//
// Every structure runs the same watertight triangle test on the same float triangles
// (geometry/triangle.hpp), so one (ray, triangle) pair yields bit-identical t, u, v wherever it
// is evaluated. The rules, per ray:
//   - hit/miss must agree; a miss reports t = +inf, prim = -1, u = v = 0; a hit lies in the
//     open interval (tmin, tmax);
//   - same primitive as naive: t, u and v bitwise equal;
//   - a different primitive is accepted only as an exact tie, proven by re-intersecting the
//     candidate's triangle with the same ray: it must hit at exactly the candidate's t, u, v,
//     and that t must be bitwise naive's (naive keeps the lowest id among equal t).
// No near ties: every kernel tests its boxes against the interval widened by a slack that
// covers a triangle's rounding in t (box_slack, traversal/hit_policy.hpp), so no tree culls
// a triangle whose float t lies below the closest hit, and the minimum over all triangles is
// found wherever it lies.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "geometry/triangle.hpp"
#include "hitscan/accel.hpp"
#include "scenes.hpp"

namespace hitscan::test {

inline float max_abs(Vec3f v) { return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)}); }

/// Owning storage for closest-hit results.
struct Hits {
  std::vector<float> t, u, v;
  std::vector<std::int32_t> prim;

  explicit Hits(std::size_t n = 0)
      : t(n, -1.0f), u(n, -1.0f), v(n, -1.0f), prim(n, -2) {}  // poison: must be overwritten
  std::size_t size() const { return t.size(); }
  HitBatchView view() { return {t.data(), prim.data(), u.data(), v.data()}; }
  bool found(std::size_t i) const { return prim[i] != invalid_prim; }
};

inline Hits intersect(const Accel& accel, const RayBatchView& rays, QueryOptions options = {}) {
  Hits hits(rays.count);
  accel.intersect(rays, hits.view(), options);
  return hits;
}

inline std::vector<std::uint8_t> occluded(const Accel& accel, const RayBatchView& rays,
                                          QueryOptions options = {}) {
  std::vector<std::uint8_t> out(rays.count, 7);  // poison
  accel.occluded(rays, out.data(), options);
  return out;
}

/// Bitwise equality (so +0 and -0 differ, and NaN never slips through as "equal").
inline bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

inline std::string describe_ray(const RayBatchView& rays, std::size_t i) {
  std::ostringstream s;
  s.precision(9);
  const Vec3f o = rays.origin(i), d = rays.direction(i);
  s << "ray " << i << ": org (" << o.x << ", " << o.y << ", " << o.z << ") dir (" << d.x << ", "
    << d.y << ", " << d.z << ") t in (" << rays.t_min(i) << ", " << rays.t_max(i) << ")";
  return s.str();
}

/// Compares candidate against reference (naive) results for the same rays over `mesh`.
/// Reports the first `max_reports` mismatching rays with details.
inline ::testing::AssertionResult hits_match(const Mesh& mesh, const RayBatchView& rays,
                                             const Hits& reference, const Hits& candidate,
                                             std::size_t max_reports = 5) {
  if (reference.size() != rays.count || candidate.size() != rays.count)
    return ::testing::AssertionFailure() << "result sizes differ from the ray count";
  const std::vector<Triangle> tris = make_triangles(mesh);
  std::ostringstream out;
  out.precision(9);
  std::size_t bad = 0, ties = 0;
  for (std::size_t i = 0; i < rays.count; ++i) {
    std::string why;
    const bool rf = reference.found(i), cf = candidate.found(i);
    const std::int32_t cp = candidate.prim[i];
    if (cp < invalid_prim || cp >= static_cast<std::int32_t>(tris.size())) {
      why = "candidate prim id out of range";
    } else if (rf != cf) {
      why = rf ? "candidate missed" : "candidate hit where naive missed";
    } else if (!cf) {
      if (candidate.t[i] != std::numeric_limits<float>::infinity() || candidate.u[i] != 0.0f ||
          candidate.v[i] != 0.0f)
        why = "miss without t = inf, u = v = 0";
    } else if (!(candidate.t[i] > rays.t_min(i) && candidate.t[i] < rays.t_max(i))) {
      why = "hit outside the open interval (tmin, tmax)";
    } else if (cp == reference.prim[i]) {
      if (!same_bits(candidate.t[i], reference.t[i]) ||
          !same_bits(candidate.u[i], reference.u[i]) || !same_bits(candidate.v[i], reference.v[i]))
        why = "same prim but t, u, v not bitwise equal";
    } else {
      // Claimed tie: the candidate's triangle must really be hit at the candidate's t.
      const WatertightRay wr = WatertightRay::make(rays.origin(i), rays.direction(i));
      TriangleHit h{};
      const float tc = candidate.t[i], tn = reference.t[i];
      if (!intersect_triangle(wr, tris[std::size_t(cp)], rays.t_min(i), rays.t_max(i), h)) {
        why = "different prim, and the candidate's triangle is not hit by this ray";
      } else if (!same_bits(h.t, tc) || !same_bits(h.u, candidate.u[i]) ||
                 !same_bits(h.v, candidate.v[i])) {
        std::ostringstream w;
        w.precision(9);
        w << "different prim, and its re-intersection gives t " << h.t << " u " << h.u << " v "
          << h.v << ", not the reported values";
        why = w.str();
      } else if (same_bits(tc, tn)) {
        ++ties;
      } else {
        why = tc < tn ? "candidate hit closer than naive's closest hit"
                      : "different prim farther than naive's closest hit";
      }
    }
    if (why.empty()) continue;
    if (++bad <= max_reports) {
      out << "\n  " << describe_ray(rays, i) << "\n    " << why << ": naive prim "
          << reference.prim[i] << " t " << reference.t[i] << " u " << reference.u[i] << " v "
          << reference.v[i] << " | candidate prim " << candidate.prim[i] << " t "
          << candidate.t[i] << " u " << candidate.u[i] << " v " << candidate.v[i];
    }
  }
  if (bad == 0) return ::testing::AssertionSuccess() << ties << " exact ties";
  return ::testing::AssertionFailure() << bad << " of " << rays.count << " rays differ from naive ("
                                       << ties << " exact ties accepted); first ones:"
                                       << out.str();
}

/// occluded must be exactly "naive found a closest hit in the interval".
inline ::testing::AssertionResult occluded_match(const RayBatchView& rays, const Hits& reference,
                                                 const std::vector<std::uint8_t>& candidate,
                                                 std::size_t max_reports = 5) {
  std::ostringstream out;
  std::size_t bad = 0;
  for (std::size_t i = 0; i < rays.count; ++i) {
    const std::uint8_t expected = reference.found(i) ? 1 : 0;
    if (candidate[i] == expected) continue;
    if (++bad <= max_reports)
      out << "\n  " << describe_ray(rays, i) << "\n    occluded = " << int(candidate[i])
          << " but naive " << (expected ? "hits prim " + std::to_string(reference.prim[i])
                                        : std::string("misses"));
  }
  if (bad == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << bad << " of " << rays.count
                                       << " occluded answers differ from naive; first ones:"
                                       << out.str();
}

/// Bitwise equality of two result sets (e.g. threads=1 vs threads=0).
inline ::testing::AssertionResult identical(const Hits& a, const Hits& b) {
  if (a.size() != b.size()) return ::testing::AssertionFailure() << "sizes differ";
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a.prim[i] != b.prim[i] || !same_bits(a.t[i], b.t[i]) || !same_bits(a.u[i], b.u[i]) ||
        !same_bits(a.v[i], b.v[i]))
      return ::testing::AssertionFailure()
             << "ray " << i << ": prim " << a.prim[i] << " t " << a.t[i] << " vs prim "
             << b.prim[i] << " t " << b.t[i];
  return ::testing::AssertionSuccess();
}

/// Test-name suffix for a structure parameter ("bvh2.median" -> "bvh2_median").
inline std::string structure_test_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string n = info.param;
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return n;
}

/// Every registered structure and, for structures with kernels per instruction set, each other
/// kernel this CPU runs, as "bvh8@avx2" (the plain name runs the auto-chosen, widest, kernel).
/// Sanitizer builds run each kernel and each collapse source once across bvh4 and bvh8 (the
/// widths share their template code): a third of the sanitizer phase went to the repeats.
inline std::vector<std::string> structure_variants() {
  const float v[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const std::int32_t f[] = {0, 1, 2};
  const Mesh tiny = Mesh::from_arrays(v, 3, f, 1);
  std::vector<std::string> out;
  for (const std::string& name : structures()) {
    out.push_back(name);
    BuildOptions o;
    o.structure = name;
    const AccelStats s = Accel::build(tiny, o).stats();
    if (name == "bvh2.optimized") out.push_back(name + "+bvh2.sbvh");
    if (s.kernel.empty()) continue;
    // The other kernels; in slow builds bvh4 takes the narrow ones and bvh8 the wide ones.
    const std::vector<std::string> isas = kernels();
    for (std::size_t i = 0; i < isas.size(); ++i) {
      const bool narrow = i < isas.size() / 2;
      if (isas[i] != s.kernel && (!slow_build || narrow == (name == "bvh4")))
        out.push_back(name + "@" + isas[i]);
    }
    // Wide trees collapsed from the binary trees that differ most from each other.
    for (const char* from : {"bvh2.binned", "bvh2.sbvh", "bvh2.optimized"})
      if (from != BuildOptions{}.collapse_from &&
          (!slow_build || (name == "bvh4") == (std::string(from) == "bvh2.sbvh")))
        out.push_back(name + "+" + from);
  }
  return out;
}

/// Structures that trace the rays of a batch together (dacrt): how much work a ray does, and
/// which of two tied triangles it reports, depend on the other rays of its batch.
inline bool traces_batches(const std::string& variant) { return variant.rfind("dacrt", 0) == 0; }
/// Whether a structure's any-hit queries visit the children of a node in another order than
/// its closest-hit queries: the wide BVHs push them unsorted (no nearest-first sort).
inline bool any_hit_unsorted(const std::string& variant) {
  return variant.rfind("bvh4", 0) == 0 || variant.rfind("bvh8", 0) == 0;
}

/// The build options of a structure_variants() name: "structure", "structure@kernel", or
/// "structure+bvh2.source" (the binary tree a wide one collapses or bvh2.optimized improves).
inline BuildOptions variant_options(const std::string& variant, unsigned threads = 0,
                                    std::uint32_t max_leaf_size = 4) {
  BuildOptions o;
  const std::size_t at = variant.find('@'), plus = variant.find('+');
  o.structure = variant.substr(0, std::min(at, plus));
  if (at != std::string::npos) o.kernel = variant.substr(at + 1);
  if (plus != std::string::npos)
    (o.structure == "bvh2.optimized" ? o.optimize_from : o.collapse_from) = variant.substr(plus + 1);
  o.threads = threads;
  o.max_leaf_size = max_leaf_size;
  return o;
}

}  // namespace hitscan::test
