#include "scenes.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "geometry/vec.hpp"

namespace hitscan::test {

// ---- Rng ----------------------------------------------------------------------------------

std::uint64_t Rng::next() {
  std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

float Rng::uniform() { return static_cast<float>(next() >> 40) * 0x1p-24f; }

Vec3f Rng::in_box(Vec3f lo, Vec3f hi) {
  const float x = uniform(lo.x, hi.x), y = uniform(lo.y, hi.y), z = uniform(lo.z, hi.z);
  return {x, y, z};
}

Vec3f Rng::unit_vector() {
  // Rejection from the cube, then normalised: only +, *, / and sqrt, which IEEE rounds
  // exactly, so the stream is the same on every platform.
  for (;;) {
    const float x = uniform(-1, 1), y = uniform(-1, 1), z = uniform(-1, 1);
    const float n2 = x * x + y * y + z * z;
    if (n2 > 1e-4f && n2 <= 1.0f) {
      const float inv = 1.0f / std::sqrt(n2);
      return {x * inv, y * inv, z * inv};
    }
  }
}

// ---- Scene --------------------------------------------------------------------------------

std::int32_t Scene::add_vertex(Vec3f p) {
  vertices.insert(vertices.end(), {p.x, p.y, p.z});
  return static_cast<std::int32_t>(vertex_count() - 1);
}

void Scene::add_triangle(Vec3f a, Vec3f b, Vec3f c) {
  const std::int32_t i = add_vertex(a), j = add_vertex(b), k = add_vertex(c);
  add_face(i, j, k);
}

void Scene::add_face(std::int32_t a, std::int32_t b, std::int32_t c) {
  faces.insert(faces.end(), {a, b, c});
}

void Scene::bounds(Vec3f& lo, Vec3f& hi) const {
  lo = hi = vertex(0);
  for (std::size_t i = 1; i < vertex_count(); ++i) {
    lo = min(lo, vertex(i));
    hi = max(hi, vertex(i));
  }
}

Mesh Scene::mesh() const {
  return Mesh::from_arrays(vertices.data(), vertex_count(), faces.data(), face_count(),
                           name.c_str());
}

// ---- Rays ---------------------------------------------------------------------------------

void Rays::add(Vec3f org, Vec3f dir, float t0, float t1) {
  origins.insert(origins.end(), {org.x, org.y, org.z});
  directions.insert(directions.end(), {dir.x, dir.y, dir.z});
  tmin.push_back(t0);
  tmax.push_back(t1);
}

void Rays::append(const Rays& other) {
  origins.insert(origins.end(), other.origins.begin(), other.origins.end());
  directions.insert(directions.end(), other.directions.begin(), other.directions.end());
  tmin.insert(tmin.end(), other.tmin.begin(), other.tmin.end());
  tmax.insert(tmax.end(), other.tmax.begin(), other.tmax.end());
}

RayBatchView Rays::view() const {
  return {origins.data(), directions.data(), tmin.data(), 1, tmax.data(), 1, size()};
}

RayBatchView Rays::view(const float& t0, const float& t1) const {
  return {origins.data(), directions.data(), &t0, 0, &t1, 0, size()};
}

// ---- Scene generators ---------------------------------------------------------------------

namespace {

Vec3f normalize(Vec3f v) { return v * (1.0f / std::sqrt(dot(v, v))); }

float quantize(float x, float step) { return std::round(x / step) * step; }

bool is_zero_area(Vec3f a, Vec3f b, Vec3f c) {
  const double ux = double(b.x) - a.x, uy = double(b.y) - a.y, uz = double(b.z) - a.z;
  const double vx = double(c.x) - a.x, vy = double(c.y) - a.y, vz = double(c.z) - a.z;
  return uy * vz - uz * vy == 0.0 && uz * vx - ux * vz == 0.0 && ux * vy - uy * vx == 0.0;
}

// Welded cube surface [-1, 1]^3 with k x k quads per face; `shape` maps a cube point to the
// final vertex position.
template <typename Shape>
Scene cube_surface(std::string name, std::size_t k, Shape shape) {
  Scene s;
  s.name = std::move(name);
  std::map<std::tuple<int, int, int>, std::int32_t> index;  // key: 2x grid coordinates
  const int n = static_cast<int>(k);
  auto vertex = [&](int gx, int gy, int gz) {
    const auto key = std::make_tuple(gx, gy, gz);
    if (auto it = index.find(key); it != index.end()) return it->second;
    const Vec3f p{float(gx) / float(n), float(gy) / float(n), float(gz) / float(n)};
    const std::int32_t id = s.add_vertex(shape(p));
    index.emplace(key, id);
    return id;
  };
  // grid coordinates run over -n..n in steps of 2 (so that the cube is [-1, 1])
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = -1; side <= 1; side += 2) {
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
          auto at = [&](int a, int b) {
            int g[3];
            g[axis] = side * n;
            g[(axis + 1) % 3] = -n + 2 * a;
            g[(axis + 2) % 3] = -n + 2 * b;
            return vertex(g[0], g[1], g[2]);
          };
          const std::int32_t v00 = at(i, j), v10 = at(i + 1, j), v11 = at(i + 1, j + 1),
                             v01 = at(i, j + 1);
          // Outward winding on every face; alternate diagonals for 4/5/6-valent vertices.
          const bool flip = side < 0;
          if ((i + j) % 2 == 0) {
            flip ? s.add_face(v00, v11, v10) : s.add_face(v00, v10, v11);
            flip ? s.add_face(v00, v01, v11) : s.add_face(v00, v11, v01);
          } else {
            flip ? s.add_face(v00, v01, v10) : s.add_face(v00, v10, v01);
            flip ? s.add_face(v10, v01, v11) : s.add_face(v10, v11, v01);
          }
        }
      }
    }
  }
  s.interior_point = Vec3f{0, 0, 0};
  return s;
}

}  // namespace

Scene random_soup(std::size_t n, std::uint64_t seed, float size) {
  Rng rng(seed);
  Scene s;
  s.name = "random_soup";
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3f c = rng.in_box({0, 0, 0}, {1, 1, 1});
    auto corner = [&] {
      return c + Vec3f{rng.uniform(-0.5f, 0.5f), rng.uniform(-0.5f, 0.5f),
                       rng.uniform(-0.5f, 0.5f)} * size;
    };
    const Vec3f a = corner(), b = corner(), d = corner();
    s.add_triangle(a, b, d);
  }
  return s;
}

Scene tiny_grid(std::size_t k, std::uint64_t seed) {
  Rng rng(seed);
  Scene s;
  s.name = "tiny_grid";
  const float cell = 1.0f / float(k);
  for (std::size_t i = 0; i < k; ++i) {
    for (std::size_t j = 0; j < k; ++j) {
      const float x = float(i) * cell, y = float(j) * cell;
      // Half the triangles flat at z = 0 (flat boxes), half with jittered heights.
      const bool flat = (i + j) % 2 == 0;
      auto z = [&] { return flat ? 0.0f : rng.uniform(-1e-3f, 1e-3f); };
      const float z0 = z(), z1 = z(), z2 = z();
      s.add_triangle({x + 0.1f * cell, y + 0.1f * cell, z0}, {x + 0.6f * cell, y + 0.1f * cell, z1},
                     {x + 0.1f * cell, y + 0.6f * cell, z2});
    }
  }
  return s;
}

Scene slivers(std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  Scene s;
  s.name = "slivers";
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3f p0 = rng.in_box({0, 0, 0}, {1, 1, 1});
    const Vec3f d = rng.unit_vector() * rng.uniform(0.5f, 1.5f);
    const Vec3f side = normalize(cross(d, rng.unit_vector()));
    const Vec3f p1 = p0 + d;
    const Vec3f p2 = p0 + d * rng.uniform(0.2f, 0.8f) + side * rng.uniform(1e-5f, 1e-3f);
    if (is_zero_area(p0, p1, p2)) continue;  // keep this generator free of degenerates
    s.add_triangle(p0, p1, p2);
  }
  return s;
}

Scene coplanar(std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  Scene s;
  s.name = "coplanar";
  // A tilted plane (coplanar up to float rounding of the vertices).
  const Vec3f origin{0.1f, 0.2f, 0.3f};
  const Vec3f e1{0.8f, 0.1f, 0.3f}, e2{-0.2f, 0.7f, 0.4f};
  for (std::size_t i = 0; i < n; ++i) {
    auto point = [&] { return origin + e1 * rng.uniform() + e2 * rng.uniform(); };
    const Vec3f a = point(), b = point(), c = point();
    if (is_zero_area(a, b, c)) continue;
    s.add_triangle(a, b, c);
  }
  // The axis plane y = 0.5: exactly coplanar, many exact ties in t.
  for (std::size_t i = 0; i < n; ++i) {
    auto point = [&] { return Vec3f{rng.uniform(), 0.5f, rng.uniform()}; };
    const Vec3f a = point(), b = point(), c = point();
    if (is_zero_area(a, b, c)) continue;
    s.add_triangle(a, b, c);
  }
  return s;
}

Scene closed_sphere(std::size_t k) {
  return cube_surface("closed_sphere", k, [](Vec3f p) {
    const Vec3f q = normalize(p);
    constexpr float step = 0x1p-12f;
    return Vec3f{quantize(q.x, step), quantize(q.y, step), quantize(q.z, step)};
  });
}

Scene closed_cube(std::size_t k) {
  return cube_surface("closed_cube", k, [](Vec3f p) { return p; });
}

Scene with_degenerates(std::size_t n, std::uint64_t seed) {
  Scene s = random_soup(n, seed);
  s.name = "with_degenerates";
  Rng rng(seed ^ 0xdeadbeefull);
  constexpr float step = 0x1p-10f;  // exact arithmetic: collinear stays collinear in float
  auto grid_point = [&] {
    const Vec3f p = rng.in_box({0, 0, 0}, {1, 1, 1});
    return Vec3f{quantize(p.x, step), quantize(p.y, step), quantize(p.z, step)};
  };
  for (std::size_t i = 0; i < n / 8 + 1; ++i) {
    const Vec3f a = grid_point(), b = grid_point();
    const Vec3f d = b - a;
    s.add_triangle(a, b, a + d * 2.0f);        // collinear, distinct vertices
    s.add_triangle(a, a + d * 0.5f, b);        // collinear, middle vertex between
    s.add_triangle(a, a, b);                   // repeated vertex
    s.add_triangle(b, b, b);                   // a point
    const auto first = static_cast<std::int32_t>(3 * i);
    s.add_face(first, first, first + 1);       // repeated index
  }
  return s;
}

// ---- Ray generators -----------------------------------------------------------------------

namespace {

void grown_bounds(const Scene& scene, Vec3f& lo, Vec3f& hi) {
  scene.bounds(lo, hi);
  const Vec3f half = (hi - lo) * 0.5f + Vec3f{1e-3f, 1e-3f, 1e-3f};
  lo = lo - half;
  hi = hi + half;
}

// A random point on a random non-degenerate triangle.
bool random_surface_point(const Scene& scene, Rng& rng, Vec3f& p, std::size_t& face) {
  for (int attempt = 0; attempt < 100; ++attempt) {
    face = rng.below(static_cast<std::uint32_t>(scene.face_count()));
    const Vec3f a = scene.corner(face, 0), b = scene.corner(face, 1), c = scene.corner(face, 2);
    if (is_zero_area(a, b, c)) continue;
    float u = rng.uniform(), v = rng.uniform();
    if (u + v > 1.0f) u = 1.0f - u, v = 1.0f - v;
    p = a + (b - a) * u + (c - a) * v;
    return true;
  }
  return false;
}

}  // namespace

Rays random_rays(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  Vec3f lo, hi;
  grown_bounds(scene, lo, hi);
  const float size = std::sqrt(dot(hi - lo, hi - lo));
  Rays rays;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3f o = rng.in_box(lo, hi);
    const Vec3f d = rng.unit_vector() * rng.uniform(0.25f, 4.0f);
    float t0 = 0.0f, t1 = inf;
    switch (rng.below(10)) {
      case 0: t1 = rng.uniform(0.0f, size); break;                       // bounded
      case 1: t0 = rng.uniform(0.0f, size * 0.5f); break;                // starts late
      case 2: t0 = rng.uniform(0.0f, size); t1 = rng.uniform(0.0f, size); break;  // maybe empty
      case 3: t1 = 0.0f; break;                                          // empty interval
      default: break;
    }
    rays.add(o, d, t0, t1);
  }
  return rays;
}

Rays primary_rays(const Scene& scene, std::size_t width, std::size_t height) {
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Vec3f centre = (lo + hi) * 0.5f;
  const Vec3f extent = hi - lo;
  const float radius = 0.5f * std::sqrt(dot(extent, extent));
  const Vec3f eye = centre + normalize(Vec3f{0.3f, 0.4f, 1.0f}) * (2.2f * radius);
  const Vec3f forward = normalize(centre - eye);
  const Vec3f right = normalize(cross(forward, Vec3f{0, 1, 0}));
  const Vec3f up = cross(right, forward);
  Rays rays;
  for (std::size_t y = 0; y < height; ++y) {
    for (std::size_t x = 0; x < width; ++x) {
      const float sx = (float(x) + 0.5f) / float(width) - 0.5f;
      const float sy = (float(y) + 0.5f) / float(height) - 0.5f;
      rays.add(eye, forward + right * (0.9f * sx) + up * (0.9f * sy));
    }
  }
  return rays;
}

Rays rays_from_triangles(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  Rays rays;
  for (std::size_t i = 0; i < n; ++i) {
    Vec3f p;
    std::size_t face;
    if (!random_surface_point(scene, rng, p, face)) break;
    // Half with tmin = 0 (the start triangle may report a tiny t from rounding, identically
    // in every structure), half with a small offset, as a renderer would use.
    rays.add(p, rng.unit_vector(), i % 2 == 0 ? 0.0f : 1e-4f);
  }
  return rays;
}

Rays axis_aligned_rays(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  Vec3f lo, hi;
  grown_bounds(scene, lo, hi);
  Rays rays;
  for (std::size_t i = 0; i < n; ++i) {
    const int axis = static_cast<int>(rng.below(3));
    const float sign = rng.below(2) ? 1.0f : -1.0f;
    float o[3] = {0, 0, 0};
    const Vec3f r = rng.in_box(lo, hi);
    o[0] = r.x, o[1] = r.y, o[2] = r.z;
    // Every other ray passes exactly through a vertex: the two fixed coordinates equal the
    // vertex's, so the ray runs along box faces of the triangles using that vertex.
    if (i % 2 == 1) {
      const Vec3f v = scene.vertex(rng.below(static_cast<std::uint32_t>(scene.vertex_count())));
      for (int k = 0; k < 3; ++k)
        if (k != axis) o[k] = v[k];
    }
    float d[3] = {0, 0, 0};
    d[axis] = sign * (i % 3 == 0 ? 1.0f : rng.uniform(0.5f, 2.0f));
    // Start outside the box on the far side of the travel direction.
    o[axis] = sign > 0 ? lo[axis] : hi[axis];
    rays.add({o[0], o[1], o[2]}, {d[0], d[1], d[2]});
  }
  return rays;
}

Rays edge_on_rays(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  Rays rays;
  for (std::size_t i = 0; i < n; ++i) {
    Vec3f p;
    std::size_t face;
    if (!random_surface_point(scene, rng, p, face)) break;
    const Vec3f a = scene.corner(face, 0), b = scene.corner(face, 1), c = scene.corner(face, 2);
    const Vec3f normal = cross(b - a, c - a);
    // A direction in the plane: along an edge (exactly parallel in float) or a mix.
    const Vec3f d = (i % 3 == 0)   ? b - a
                    : (i % 3 == 1) ? c - b
                                   : cross(normal, rng.unit_vector());
    if (d.x == 0.0f && d.y == 0.0f && d.z == 0.0f) continue;
    Vec3f o = p - d * 2.0f;  // start before the triangle, travelling across it
    if (i % 2 == 1) o = o + normalize(normal) * rng.uniform(-1e-3f, 1e-3f);
    rays.add(o, d);
  }
  return rays;
}

namespace {

std::vector<Vec3f> feature_points(const Scene& scene, std::size_t limit, bool edges) {
  std::vector<Vec3f> points;
  if (edges) {
    std::set<std::pair<std::int32_t, std::int32_t>> seen;
    for (std::size_t f = 0; f < scene.face_count(); ++f) {
      for (int k = 0; k < 3; ++k) {
        std::int32_t a = scene.faces[3 * f + k], b = scene.faces[3 * f + (k + 1) % 3];
        if (a > b) std::swap(a, b);
        if (!seen.insert({a, b}).second) continue;
        // Exact: coordinates are multiples of 2^-12 below 1, so the halved sum is exact.
        points.push_back((scene.vertex(a) + scene.vertex(b)) * 0.5f);
      }
    }
  } else {
    for (std::size_t i = 0; i < scene.vertex_count(); ++i) points.push_back(scene.vertex(i));
  }
  if (limit != 0 && points.size() > limit) {
    std::vector<Vec3f> kept;  // an even spread, deterministic
    for (std::size_t i = 0; i < limit; ++i) kept.push_back(points[i * points.size() / limit]);
    points = std::move(kept);
  }
  return points;
}

}  // namespace

Rays closed_mesh_feature_rays(const Scene& scene, std::size_t limit,
                              std::vector<float>* expected_t) {
  Rays rays;
  auto add = [&](Vec3f o, Vec3f d, float t) {
    rays.add(o, d);
    if (expected_t) expected_t->push_back(t);
  };
  const Vec3f c = scene.interior_point.value_or(Vec3f{0, 0, 0});
  const Vec3f off_centre{0.125f, -0.25f, 0.0625f};
  for (bool edges : {true, false}) {
    for (const Vec3f& m : feature_points(scene, limit, edges)) {
      // From outside, through m towards the centre: o + 1 * d == m exactly.
      add(m * 2.0f - c, c - m, 1.0f);
      add(m * 2.0f - off_centre, off_centre - m, 1.0f);
      // From inside, out through m: again t = 1 at m.
      add(c, m - c, 1.0f);
      add(off_centre, m - off_centre, 1.0f);
      // Along the dominant axis of m, when it is strict (else the ray grazes a face).
      const int axis = largest_axis({std::abs(m.x), std::abs(m.y), std::abs(m.z)});
      const float ma = m[axis];
      if (std::abs(ma) > std::abs(m[(axis + 1) % 3]) && std::abs(ma) > std::abs(m[(axis + 2) % 3])) {
        float o[3] = {m.x, m.y, m.z}, d[3] = {0, 0, 0};
        const float sign = ma > 0 ? 1.0f : -1.0f;
        o[axis] = ma + 2.0f * sign;  // outside, travelling back: t = 2
        d[axis] = -sign;
        add({o[0], o[1], o[2]}, {d[0], d[1], d[2]}, 2.0f);
        o[axis] = 0.0f;  // inside (on the plane through the centre), travelling out: t = |ma|
        d[axis] = sign;
        add({o[0], o[1], o[2]}, {d[0], d[1], d[2]}, std::abs(ma));
      }
    }
  }
  return rays;
}

Rays rays_inside(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  const Vec3f c = scene.interior_point.value_or(Vec3f{0, 0, 0});
  Rays rays;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3f o = c + rng.unit_vector() * rng.uniform(0.0f, 0.5f);
    rays.add(o, rng.unit_vector() * rng.uniform(0.5f, 2.0f));
  }
  return rays;
}

std::vector<Case> generator_cases() {
  std::vector<Case> cases;
  auto add = [&](Scene scene, std::uint64_t seed, std::size_t n) {
    Case c{std::move(scene), {}};
    c.rays.append(random_rays(c.scene, n, seed));
    c.rays.append(primary_rays(c.scene, 16, 16));
    c.rays.append(rays_from_triangles(c.scene, n / 4, seed + 1));
    c.rays.append(axis_aligned_rays(c.scene, n / 4, seed + 2));
    c.rays.append(edge_on_rays(c.scene, n / 4, seed + 3));
    if (c.scene.interior_point) {
      c.rays.append(closed_mesh_feature_rays(c.scene, 400));
      c.rays.append(rays_inside(c.scene, n / 4, seed + 4));
    }
    cases.push_back(std::move(c));
  };
  add(random_soup(1500, 11), 101, 1500);
  add(random_soup(40, 12, 0.5f), 102, 800);      // few triangles: shallow trees
  add(tiny_grid(32, 13), 103, 1200);
  add(slivers(600, 14), 104, 1200);
  add(coplanar(400, 15), 105, 1200);
  add(closed_sphere(8), 106, 800);
  add(closed_cube(8), 107, 800);
  add(with_degenerates(300, 16), 108, 800);
  // A single triangle: the root is a leaf.
  Scene one;
  one.name = "single_triangle";
  one.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  add(std::move(one), 109, 400);
  return cases;
}

// ---- Shared scenes ------------------------------------------------------------------------

Scene load_ply(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  auto fail = [&](const std::string& why) { throw std::runtime_error(path + ": " + why); };
  std::string line;
  std::getline(in, line);
  if (line != "ply") fail("not a PLY file");
  std::size_t n_vertices = 0, n_faces = 0;
  std::vector<std::string> vertex_props;
  std::string element, face_prop;
  bool binary_le = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string w;
    words >> w;
    if (w == "end_header") break;
    if (w == "comment" || w == "obj_info" || w.empty()) continue;
    if (w == "format") {
      std::string fmt;
      words >> fmt;
      binary_le = fmt == "binary_little_endian";
    } else if (w == "element") {
      std::size_t count = 0;
      words >> element >> count;
      if (element == "vertex") n_vertices = count;
      else if (element == "face") n_faces = count;
      else fail("unexpected element '" + element + "'");
    } else if (w == "property") {
      std::string rest;
      std::getline(words, rest);
      if (element == "vertex") vertex_props.push_back(rest);
      else face_prop = rest;
    } else {
      fail("unexpected header line '" + line + "'");
    }
  }
  if (!binary_le) fail("expected format binary_little_endian");
  if (vertex_props != std::vector<std::string>{" float x", " float y", " float z"})
    fail("expected vertex properties float x, y, z");
  if (face_prop != " list uchar int vertex_indices")
    fail("expected face property 'list uchar int vertex_indices'");

  auto read_le32 = [](const unsigned char* b) {
    return std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8 | std::uint32_t(b[2]) << 16 |
           std::uint32_t(b[3]) << 24;
  };
  Scene s;
  s.name = path.substr(path.find_last_of('/') + 1);
  std::vector<unsigned char> buf(12 * n_vertices);
  if (!in.read(reinterpret_cast<char*>(buf.data()), std::streamsize(buf.size())))
    fail("truncated vertex data");
  s.vertices.resize(3 * n_vertices);
  for (std::size_t i = 0; i < 3 * n_vertices; ++i) {
    const std::uint32_t bits = read_le32(&buf[4 * i]);
    std::memcpy(&s.vertices[i], &bits, 4);
  }
  buf.resize(13 * n_faces);
  if (!in.read(reinterpret_cast<char*>(buf.data()), std::streamsize(buf.size())))
    fail("truncated face data");
  s.faces.resize(3 * n_faces);
  for (std::size_t f = 0; f < n_faces; ++f) {
    const unsigned char* rec = &buf[13 * f];
    if (rec[0] != 3) fail("face " + std::to_string(f) + " has " + std::to_string(rec[0]) +
                          " vertices; expected 3");
    for (int k = 0; k < 3; ++k)
      s.faces[3 * f + k] = static_cast<std::int32_t>(read_le32(rec + 1 + 4 * k));
  }
  return s;
}

std::optional<std::string> shared_scene_path(const std::string& file) {
  const std::string path = std::string(HITSCAN_SHARED_SCENES_DIR) + "/" + file;
  std::ifstream probe(path, std::ios::binary);
  if (probe) return path;
  // CI always has the scenes: there a missing one fails the test instead of skipping it.
  const char* ci = std::getenv("CI");
  if (ci != nullptr && std::string(ci) == "true")
    throw std::runtime_error("CI=true but shared scene " + path + " is missing");
  return std::nullopt;
}

Rays scene_rays(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rays rays;
  const auto side = static_cast<std::size_t>(std::sqrt(double(n) / 2));
  rays.append(primary_rays(scene, side, side));
  rays.append(random_rays(scene, n / 4, seed));
  rays.append(rays_from_triangles(scene, n / 4, seed + 1));
  return rays;
}

}  // namespace hitscan::test
