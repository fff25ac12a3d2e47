// Deterministic test scenes and ray sets. Every generator takes a seed and uses its own
// splitmix64 stream (never std::*_distribution, whose output differs between standard
// libraries), so a failure reproduces on any machine. Also a minimal reader for the shared
// benchmark scenes (binary little-endian PLY), which the tests skip when the files are absent.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "hitscan/accel.hpp"
#include "hitscan/mesh.hpp"
#include "hitscan/types.hpp"

namespace hitscan::test {

inline constexpr float inf = std::numeric_limits<float>::infinity();

/// True in unoptimised or sanitizer builds (set by tests/cpp/CMakeLists.txt): the few tests
/// whose cost is dominated by naive on the large shared scenes use fewer rays there.
#if defined(HITSCAN_TEST_SLOW_BUILD)
inline constexpr bool slow_build = true;
#else
inline constexpr bool slow_build = false;
#endif

/// splitmix64 (Steele, Lea & Flood 2014): tiny, seedable, identical everywhere.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next();
  /// Uniform in [0, 1) with 24 random bits.
  float uniform();
  float uniform(float lo, float hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n).
  std::uint32_t below(std::uint32_t n) { return static_cast<std::uint32_t>(next() % n); }
  Vec3f in_box(Vec3f lo, Vec3f hi);
  /// Uniform direction on the unit sphere.
  Vec3f unit_vector();

 private:
  std::uint64_t state_;
};

/// A triangle soup in the layout Mesh::from_arrays takes.
struct Scene {
  std::string name;
  std::vector<float> vertices;       // 3 floats per vertex
  std::vector<std::int32_t> faces;   // 3 indices per face
  /// For closed meshes: a point strictly inside, from which every ray must hit.
  std::optional<Vec3f> interior_point;

  std::size_t vertex_count() const { return vertices.size() / 3; }
  std::size_t face_count() const { return faces.size() / 3; }
  Vec3f vertex(std::size_t i) const {
    return {vertices[3 * i], vertices[3 * i + 1], vertices[3 * i + 2]};
  }
  Vec3f corner(std::size_t face, int k) const { return vertex(faces[3 * face + k]); }
  std::int32_t add_vertex(Vec3f p);
  void add_triangle(Vec3f a, Vec3f b, Vec3f c);  // three new vertices
  void add_face(std::int32_t a, std::int32_t b, std::int32_t c);
  void bounds(Vec3f& lo, Vec3f& hi) const;
  Mesh mesh() const;
};

/// A batch of rays with per-ray tmin/tmax; views give either those arrays or scalars.
struct Rays {
  std::vector<float> origins, directions, tmin, tmax;

  std::size_t size() const { return tmin.size(); }
  void add(Vec3f org, Vec3f dir, float t0 = 0.0f, float t1 = inf);
  void append(const Rays& other);
  Vec3f origin(std::size_t i) const {
    return {origins[3 * i], origins[3 * i + 1], origins[3 * i + 2]};
  }
  Vec3f direction(std::size_t i) const {
    return {directions[3 * i], directions[3 * i + 1], directions[3 * i + 2]};
  }
  /// The per-ray tmin/tmax arrays (stride 1).
  RayBatchView view() const;
  /// tmin/tmax broadcast from the two scalars (stride 0); they must outlive the view.
  RayBatchView view(const float& t0, const float& t1) const;
};

/// How many times slower the library runs here than in release where timing is asserted:
/// ThreadSanitizer (HITSCAN_TEST_TSAN) slows it some 5-10x, so the interruption tests' bounds
/// on promptness are scaled by this.
#if defined(HITSCAN_TEST_TSAN)
inline constexpr double time_scale = 10.0;
#else
inline constexpr double time_scale = 1.0;
#endif

// ---- Scene generators ---------------------------------------------------------------------

/// n random triangles (edge up to `size`) with centres in the unit cube: heavy overlap.
Scene random_soup(std::size_t n, std::uint64_t seed, float size = 0.2f);
/// A k x k grid of tiny, disjoint triangles in the plane z = 0 (gaps between them), with a
/// random jitter of their heights so that not every box is flat.
Scene tiny_grid(std::size_t k, std::uint64_t seed);
/// n long thin slivers (length ~1, width ~1e-4) in random orientations.
Scene slivers(std::size_t n, std::uint64_t seed);
/// n overlapping triangles lying in one tilted plane, plus n more in the axis plane y = 0.5:
/// every ray crossing them has many exact or near ties.
Scene coplanar(std::size_t n, std::uint64_t seed);
/// Closed, welded mesh: a cube [-1, 1]^3 whose faces are k x k grids of quads, each split in
/// two, with vertices pushed towards the unit sphere and rounded to multiples of 2^-12 (so
/// the surface is star-shaped around the origin, and edge midpoints are exact in float).
/// The diagonals alternate, so vertices have 4, 5 or 6 incident triangles.
Scene closed_sphere(std::size_t k);
/// The plain axis-aligned cube [-1, 1]^3 with k x k quads per face (closed, welded).
Scene closed_cube(std::size_t k);
/// A scene with a few zero-area triangles (collinear, repeated vertex, all equal) among
/// ordinary ones.
Scene with_degenerates(std::size_t n, std::uint64_t seed);

// ---- Ray generators -----------------------------------------------------------------------

/// Origins in the scene's box grown by half its size, uniform random directions, with
/// random lengths (not unit) and a mix of tmin/tmax: most (0, inf), some bounded.
Rays random_rays(const Scene& scene, std::size_t n, std::uint64_t seed);
/// Pinhole-camera rays from outside the box, looking at its centre (coherent, primary-like).
Rays primary_rays(const Scene& scene, std::size_t width, std::size_t height);
/// Origins on random points of the scene's triangles, random directions, tmin = 0: the
/// triangle the ray starts on must not be reported at t = 0 (open interval).
Rays rays_from_triangles(const Scene& scene, std::size_t n, std::uint64_t seed);
/// Rays along the six axis directions (the other two components exactly 0).
Rays axis_aligned_rays(const Scene& scene, std::size_t n, std::uint64_t seed);
/// Rays parallel to a random triangle's plane: half start in that plane (edge-on), half
/// slightly off it.
Rays edge_on_rays(const Scene& scene, std::size_t n, std::uint64_t seed);
/// Closed mesh only: rays aimed exactly at every edge's midpoint and every vertex, from
/// outside (origin 2p, direction -p: the surface is crossed at t = 1) and from inside (from
/// the origin, direction p: t = 1 again), the same from an off-centre interior point, and
/// along p's dominant axis when it is strict. `limit` caps the count of edges and of vertices
/// used (0 = all). When expected_t is given, it receives the exact-arithmetic t of each ray.
Rays closed_mesh_feature_rays(const Scene& scene, std::size_t limit = 0,
                              std::vector<float>* expected_t = nullptr);
/// Closed mesh only: random rays from strictly inside (every one must hit).
Rays rays_inside(const Scene& scene, std::size_t n, std::uint64_t seed);

// ---- The standard set the structure and layout tests iterate over ----------------------

struct Case {
  Scene scene;
  Rays rays;
};
/// Every generator with its own rays, sized so that naive stays fast in a sanitizer build.
std::vector<Case> generator_cases();

// ---- Shared benchmark scenes ---------------------------------------------------------------

/// Reads the shared-scenes format: binary little-endian PLY, `element vertex N` with float
/// x y z, `element face M` with `property list uchar int vertex_indices` (3 per face).
/// Throws std::runtime_error with the reason on anything else.
Scene load_ply(const std::string& path);
/// Path of a shared scene (e.g. "bunny.ply") when the file exists; nullopt when it does not,
/// except in CI (CI=true), where the scenes are always there: it throws (the test fails).
std::optional<std::string> shared_scene_path(const std::string& file);
/// A few thousand rays for a large scene: primary-like, random, and from its triangles.
Rays scene_rays(const Scene& scene, std::size_t n, std::uint64_t seed);

}  // namespace hitscan::test
