// Instances: every answer checked against naive on the flattened scene (every instance's
// triangles transformed and built as one mesh). With translations by dyadic offsets of
// dyadic vertices and origins, the mapped rays meet the same float differences as the
// flattened ones, so the answers must be bitwise naive's; general affine maps are checked to
// a tolerance, every disagreement proven to be a graze of an edge.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/error.hpp"
#include "hitscan/instances.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

/// A soup of n triangles with every coordinate a multiple of 2^-8 in [-1, 1].
Scene dyadic_soup(std::size_t n, std::uint64_t seed) {
  Scene s = random_soup(n, seed, 0.4f);
  for (float& x : s.vertices) x = std::round((2 * x - 1) * 256) / 256;
  return s;
}

Transform translation(float x, float y, float z) {
  Transform t;
  t.m[0][3] = x, t.m[1][3] = y, t.m[2][3] = z;
  return t;
}

/// A random rotation (from a random unit quaternion), non-uniform scale in [0.5, 2], a shear
/// and a translation in [-3, 3].
Transform random_affine(Rng& rng) {
  Vec3f axis = rng.unit_vector();
  const double angle = rng.uniform(0, 6.2831853f), c = std::cos(angle / 2), s = std::sin(angle / 2);
  const double w = c, x = s * axis.x, y = s * axis.y, z = s * axis.z;
  const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                          {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                          {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
  const double scale[3] = {rng.uniform(0.5f, 2), rng.uniform(0.5f, 2), rng.uniform(0.5f, 2)};
  const double shear = rng.uniform(-0.3f, 0.3f);
  Transform t;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) t.m[i][j] = float(r[i][j] * scale[j] + (j == 1 ? shear * r[i][0] : 0));
    t.m[i][3] = rng.uniform(-3, 3);
  }
  return t;
}

struct Placed {
  std::vector<Scene> meshes;
  std::vector<Transform> transforms;
  std::vector<std::uint32_t> mesh_index;
};

/// Every instance's triangles mapped in double, rounded to float, as one soup; offsets[i] is
/// the flattened id of instance i's triangle 0.
Scene flatten(const Placed& p, std::vector<std::int32_t>& offsets) {
  Scene out;
  out.name = "flattened";
  offsets.clear();
  for (std::size_t i = 0; i < p.transforms.size(); ++i) {
    const Scene& m = p.meshes[p.mesh_index[i]];
    const Transform& t = p.transforms[i];
    offsets.push_back(std::int32_t(out.face_count()));
    const std::int32_t base = std::int32_t(out.vertex_count());
    for (std::size_t v = 0; v < m.vertex_count(); ++v) {
      const Vec3f x = m.vertex(v);
      Vec3f y;
      for (int r = 0; r < 3; ++r)
        y[r] = float(double(t.m[r][0]) * x.x + double(t.m[r][1]) * x.y +
                     double(t.m[r][2]) * x.z + double(t.m[r][3]));
      out.add_vertex(y);
    }
    for (std::size_t f = 0; f < m.face_count(); ++f)
      out.add_face(base + m.faces[3 * f], base + m.faces[3 * f + 1], base + m.faces[3 * f + 2]);
  }
  return out;
}

Instances build(const Placed& p, const std::vector<std::string>& structures) {
  std::vector<std::shared_ptr<const Accel>> accels;
  for (std::size_t k = 0; k < p.meshes.size(); ++k)
    accels.push_back(std::make_shared<const Accel>(
        Accel::build(p.meshes[k].mesh(), {structures[k % structures.size()]})));
  return Instances::build(accels, p.transforms, p.mesh_index);
}

/// Instanced hits in the flattened scene's ids.
struct InstanceHits {
  Hits hits;
  std::vector<std::int32_t> instance;
  explicit InstanceHits(std::size_t n) : hits(n), instance(n, -2) {}
  InstanceHitBatchView view() {
    return {hits.t.data(), hits.prim.data(), instance.data(), hits.u.data(), hits.v.data()};
  }
  Hits flattened(const std::vector<std::int32_t>& offsets) const {
    Hits out = hits;
    for (std::size_t i = 0; i < out.size(); ++i)
      if (out.prim[i] != invalid_prim) out.prim[i] += offsets[std::size_t(instance[i])];
    return out;
  }
};

InstanceHits intersect_instances(const Instances& scene, const RayBatchView& rays,
                       const InstanceExclusion& exclude = {}) {
  InstanceHits out(rays.count);
  scene.intersect(rays, out.view(), {}, exclude);
  return out;
}

std::vector<std::uint8_t> occluded_instances(const Instances& scene, const RayBatchView& rays) {
  std::vector<std::uint8_t> out(rays.count, 7);
  scene.occluded(rays, out.data());
  return out;
}

/// Rays with dyadic origins (multiples of 2^-8) around the scene, random lengths, some with a
/// bounded interval; a quarter in random directions, half aimed near a random triangle's
/// centre, a quarter exactly at a random vertex (among them those that bound the boxes).
Rays dyadic_rays(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  Rays rays;
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Vec3f pad = (hi - lo) * 0.25f;
  for (std::size_t i = 0; i < n; ++i) {
    Vec3f o = rng.in_box(lo - pad, hi + pad);
    for (int a = 0; a < 3; ++a) o[a] = std::round(o[a] * 256) / 256;
    Vec3f d = rng.unit_vector();
    if (i % 2 == 0 && scene.face_count()) {
      const std::size_t f = rng.below(std::uint32_t(scene.face_count()));
      const Vec3f c = (scene.corner(f, 0) + scene.corner(f, 1) + scene.corner(f, 2)) * (1.0f / 3.0f);
      d = c + rng.unit_vector() * 0.05f - o;
    } else if (i % 4 == 1 && scene.vertex_count()) {
      d = scene.vertex(rng.below(std::uint32_t(scene.vertex_count()))) - o;
      if (max_abs(d) == 0) d = {1, 0, 0};
    }
    d = d * rng.uniform(0.25f, 4);
    if (i % 5 == 0)
      rays.add(o, d, rng.uniform(0, 0.5f), rng.uniform(1, 8));
    else
      rays.add(o, d);
  }
  return rays;
}

/// Three dyadic meshes, 60 instances translated by multiples of 1/4 in [-4, 4]: overlapping.
Placed dyadic_placement(std::uint64_t seed) {
  Placed p;
  p.meshes = {dyadic_soup(120, seed), dyadic_soup(40, seed + 1), with_degenerates(50, seed + 2)};
  for (float& x : p.meshes[2].vertices) x = std::round(x * 256) / 256;
  Rng rng(seed + 3);
  for (int i = 0; i < 60; ++i) {
    const auto q = [&] { return float(int(rng.below(33)) - 16) / 4; };
    p.transforms.push_back(translation(q(), q(), q()));
    p.mesh_index.push_back(rng.below(3));
  }
  return p;
}

TEST(Instances, TranslatedInstancesAnswerBitwiseAsNaiveOnTheFlattenedScene) {
  const Placed p = dyadic_placement(11);
  std::vector<std::int32_t> offsets;
  const Scene flat = flatten(p, offsets);
  const Mesh flat_mesh = flat.mesh();
  const Accel naive = Accel::build(flat_mesh, {"naive"});
  const Rays rays = dyadic_rays(flat, 3000, 5);
  const Hits expected = intersect(naive, rays.view());
  std::size_t hit = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) hit += expected.found(i);
  EXPECT_GT(hit, rays.size() / 4) << "the rays must mostly hit for the test to mean anything";
  // Every kind of bottom structure, and several in one scene.
  for (const std::vector<std::string>& structures :
       std::vector<std::vector<std::string>>{{"bvh8"}, {"bvh2.binned", "kdtree.sah", "naive"},
                                             {"bvh4", "octree", "bvh2.sbvh"}}) {
    SCOPED_TRACE(structures[0]);
    const Instances scene = build(p, structures);
    const InstanceHits got = intersect_instances(scene, rays.view());
    for (std::size_t i = 0; i < rays.size(); ++i)
      ASSERT_EQ(got.instance[i] == invalid_prim, got.hits.prim[i] == invalid_prim) << i;
    EXPECT_TRUE(hits_match(flat_mesh, rays.view(), expected, got.flattened(offsets)));
    EXPECT_TRUE(occluded_match(rays.view(), expected, occluded_instances(scene, rays.view())));
    // Broadcast intervals too.
    const float t0 = 0.0f, t1 = inf;
    const Hits expected_b = intersect(naive, rays.view(t0, t1));
    EXPECT_TRUE(hits_match(flat_mesh, rays.view(t0, t1), expected_b,
                           intersect_instances(scene, rays.view(t0, t1)).flattened(offsets)));
  }
}

TEST(Instances, ExclusionSkipsOneTriangleOfOneInstance) {
  const Placed p = dyadic_placement(21);
  std::vector<std::int32_t> offsets;
  const Scene flat = flatten(p, offsets);
  const Mesh flat_mesh = flat.mesh();
  const Accel naive = Accel::build(flat_mesh, {"naive"});
  const Instances scene = build(p, {"bvh8"});
  const Rays probe = dyadic_rays(flat, 2000, 9);
  const InstanceHits first = intersect_instances(scene, probe.view());
  // Secondary rays from each first hit point, leaving the triangle hit, in new directions;
  // with include_tmin a ray that is not excluded must report its own triangle at t = 0.
  Rays rays;
  std::vector<std::int32_t> ex_prim, ex_instance, ex_flat;
  Rng rng(4);
  for (std::size_t i = 0; i < probe.size(); ++i) {
    if (first.hits.prim[i] == invalid_prim) continue;
    // Rounded to multiples of 2^-12 (a little off the surface) to stay exact under the
    // translations.
    Vec3f o = probe.origin(i) + probe.direction(i) * first.hits.t[i];
    for (int a = 0; a < 3; ++a) o[a] = std::round(o[a] * 4096) / 4096;
    rays.add(o, rng.unit_vector());
    const bool skip = rays.size() % 4 != 0;  // every fourth ray excludes nothing
    ex_prim.push_back(skip ? first.hits.prim[i] : invalid_prim);
    ex_instance.push_back(skip ? first.instance[i] : invalid_prim);
    ex_flat.push_back(skip ? first.hits.prim[i] + offsets[std::size_t(first.instance[i])]
                           : invalid_prim);
  }
  RayBatchView view = rays.view();
  RayBatchView flat_view = view;
  flat_view.exclude_prim = ex_flat.data();
  const Hits expected = intersect(naive, flat_view);
  const InstanceHits got = intersect_instances(scene, view, {ex_prim.data(), ex_instance.data()});
  EXPECT_TRUE(hits_match(flat_mesh, flat_view, expected, got.flattened(offsets)));
  // A flat exclude_prim names no instance: refused.
  InstanceHits refused(rays.size());
  EXPECT_THROW(scene.intersect(flat_view, refused.view()), Error);
}

/// The hit's point in double from the flattened triangle's barycentrics, and from the ray.
double hit_gap(const Scene& flat, std::int32_t prim, float u, float v, Vec3f o, Vec3f d, float t) {
  double gap = 0;
  for (int a = 0; a < 3; ++a) {
    const double on_tri = (1.0 - u - v) * flat.corner(std::size_t(prim), 0)[a] +
                          double(u) * flat.corner(std::size_t(prim), 1)[a] +
                          double(v) * flat.corner(std::size_t(prim), 2)[a];
    gap = std::max(gap, std::abs(on_tri - (double(o[a]) + double(t) * d[a])));
  }
  return gap;
}

TEST(Instances, AffineInstancesAgreeWithTheFlattenedSceneToRounding) {
  Placed p;
  p.meshes = {random_soup(300, 3), closed_sphere(5)};
  Rng rng(8);
  for (int i = 0; i < 40; ++i) p.transforms.push_back(random_affine(rng)), p.mesh_index.push_back(i % 2);
  std::vector<std::int32_t> offsets;
  const Scene flat = flatten(p, offsets);
  const Accel naive = Accel::build(flat.mesh(), {"naive"});
  const Rays rays = dyadic_rays(flat, 4000, 12);  // dyadic origins change nothing here
  const Hits expected = intersect(naive, rays.view());
  const Instances scene = build(p, {"bvh8", "bvh2.binned"});
  const InstanceHits got = intersect_instances(scene, rays.view());
  const Hits flat_got = got.flattened(offsets);
  std::size_t hits = 0, grazes = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const Vec3f o = rays.origin(i), d = rays.direction(i);
    const double scale = 1 + max_abs(o) + max_abs(d) * (std::isfinite(expected.t[i]) ? expected.t[i] : 0);
    if (flat_got.found(i)) {
      ++hits;
      // The reported hit lies on its triangle, where the ray is at t.
      ASSERT_LT(hit_gap(flat, flat_got.prim[i], flat_got.u[i], flat_got.v[i], o, d,
                        flat_got.t[i]), 1e-4 * scale) << describe_ray(rays.view(), i);
    }
    if (expected.found(i) == flat_got.found(i) &&
        (!expected.found(i) || expected.prim[i] == flat_got.prim[i])) {
      if (expected.found(i)) {
        ASSERT_NEAR(flat_got.t[i], expected.t[i], 1e-4 * scale / max_abs(d)) << i;
      }
      continue;
    }
    // A different answer: a tie in t, or the nearer hit grazes an edge or a vertex (which the
    // other space's rounding missed).
    if (expected.found(i) && flat_got.found(i) &&
        std::abs(flat_got.t[i] - expected.t[i]) <= 1e-4 * scale / max_abs(d))
      continue;
    if (i % 4 != 1) ++grazes;  // the rays aimed at a vertex often graze it: not counted
    const bool naive_nearer = expected.t[i] < flat_got.t[i];
    const Hits& one = naive_nearer ? expected : flat_got;
    const float w = 1 - one.u[i] - one.v[i];
    ASSERT_LT(std::min({one.u[i], one.v[i], w}), 1e-3f)
        << "a nearer hit that is no graze, " << describe_ray(rays.view(), i);
  }
  EXPECT_GT(hits, rays.size() / 5);
  EXPECT_LT(grazes, rays.size() / 100) << "more disagreements than grazes explain";
}

TEST(Instances, SetTransformsRefitsTheTopLevelAndAnswersAsAFreshBuild) {
  Placed p = dyadic_placement(31);
  Instances scene = build(p, {"bvh8"});
  Rng rng(3);
  for (int frame = 0; frame < 3; ++frame) {
    SCOPED_TRACE(frame);
    for (Transform& t : p.transforms)
      for (int r = 0; r < 3; ++r) t.m[r][3] += float((int(rng.below(9)) - 4) * (frame + 1)) / 2.0f;
    const UpdateReport report = scene.set_transforms(p.transforms, {Rebuild::never});
    EXPECT_TRUE(report.refitted);
    EXPECT_FALSE(report.rebuilt);
    EXPECT_GT(report.sah_growth, 0.0);
    std::vector<std::int32_t> offsets;
    const Scene flat = flatten(p, offsets);
    const Mesh flat_mesh = flat.mesh();
    const Rays rays = dyadic_rays(flat, 1500, 40 + frame);
    const Hits expected = intersect(Accel::build(flat_mesh, {"naive"}), rays.view());
    EXPECT_TRUE(hits_match(flat_mesh, rays.view(), expected,
                           intersect_instances(scene, rays.view()).flattened(offsets)));
    EXPECT_TRUE(occluded_match(rays.view(), expected, occluded_instances(scene, rays.view())));
  }
  EXPECT_EQ(scene.stats().top_refits, 3u);
  // Instances flown far apart: the refitted top level degrades, and automatic rebuilds it.
  for (std::size_t i = 0; i < p.transforms.size(); ++i)
    for (int r = 0; r < 3; ++r) p.transforms[i].m[r][3] = float((i * 7919 + r * 104729) % 997);
  const UpdateReport spread = scene.set_transforms(p.transforms, {Rebuild::automatic, 1.5});
  EXPECT_TRUE(spread.refitted);
  EXPECT_GT(spread.refit_sah_growth, 1.5);
  EXPECT_TRUE(spread.rebuilt);
  EXPECT_NEAR(spread.sah_growth, 1.0, 1e-9);
  EXPECT_EQ(scene.stats().top_refits, 0u);
  const UpdateReport always = scene.set_transforms(p.transforms, {Rebuild::always});
  EXPECT_FALSE(always.refitted);
  EXPECT_TRUE(always.rebuilt);
  }

TEST(Instances, BadInputIsRefusedAndChangesNothing) {
  const Placed p = dyadic_placement(41);
  auto mesh = std::make_shared<const Accel>(Accel::build(p.meshes[0].mesh()));
  const auto code = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return e.code();
    }
    return ErrorCode::io_error;  // "nothing thrown" stands out in the failure
  };
  EXPECT_EQ(code([&] { Instances::build({mesh}, {Transform{}}, {1}); }),
            ErrorCode::index_out_of_range);
  EXPECT_EQ(code([&] { Instances::build({mesh}, {Transform{}, Transform{}}, {0}); }),
            ErrorCode::invalid_shape);
  EXPECT_EQ(code([&] { Instances::build({nullptr}, {}, {}); }), ErrorCode::invalid_option);
  Transform singular;
  singular.m[2][2] = 0;
  EXPECT_EQ(code([&] { Instances::build({mesh}, {singular}, {0}); }), ErrorCode::invalid_option);
  Transform nan;
  nan.m[1][3] = std::nanf("");
  EXPECT_EQ(code([&] { Instances::build({mesh}, {nan}, {0}); }), ErrorCode::non_finite);

  Instances scene = Instances::build({mesh}, {Transform{}, translation(3, 0, 0)}, {0, 0});
  Placed pair;
  pair.meshes = {p.meshes[0]};
  pair.transforms = {Transform{}, translation(3, 0, 0)};
  pair.mesh_index = {0, 0};
  std::vector<std::int32_t> offsets;
  const Rays rays = dyadic_rays(flatten(pair, offsets), 500, 2);
  const InstanceHits before = intersect_instances(scene, rays.view());
  EXPECT_EQ(code([&] { scene.set_transforms({Transform{}}); }), ErrorCode::invalid_shape);
  EXPECT_EQ(code([&] { scene.set_transforms({Transform{}, singular}); }), ErrorCode::invalid_option);
  EXPECT_EQ(code([&] { scene.set_transforms({Transform{}, nan}); }), ErrorCode::non_finite);
  const InstanceHits after = intersect_instances(scene, rays.view());
  EXPECT_EQ(before.hits.prim, after.hits.prim);
  EXPECT_EQ(before.instance, after.instance);
  EXPECT_EQ(before.hits.t, after.hits.t);

  // Bad rays are refused before anything is written, as Accel refuses them.
  Rays bad = rays;
  bad.directions[3 * 7] = std::nanf("");
  InstanceHits untouched(bad.size());
  EXPECT_EQ(code([&] { scene.intersect(bad.view(), untouched.view()); }), ErrorCode::non_finite);
  EXPECT_EQ(untouched.instance, std::vector<std::int32_t>(bad.size(), -2));
  // Exclusions name an instance and a triangle of its mesh.
  std::vector<std::int32_t> ex_prim(rays.size(), invalid_prim), ex_inst(rays.size(), invalid_prim);
  ex_inst[3] = 2, ex_prim[3] = 0;
  EXPECT_EQ(code([&] { intersect_instances(scene, rays.view(), {ex_prim.data(), ex_inst.data()}); }),
            ErrorCode::index_out_of_range);
  ex_inst[3] = 1, ex_prim[3] = std::int32_t(p.meshes[0].face_count());
  EXPECT_EQ(code([&] { intersect_instances(scene, rays.view(), {ex_prim.data(), ex_inst.data()}); }),
            ErrorCode::index_out_of_range);
  EXPECT_EQ(code([&] { intersect_instances(scene, rays.view(), {ex_prim.data(), nullptr}); }),
            ErrorCode::invalid_shape);
}

TEST(Instances, AMeshUpdatedUnderItsInstancesIsRefusedUntilTheTopLevelIsRefitted) {
  const Scene soup = dyadic_soup(100, 6);
  auto accel = std::make_shared<Accel>(Accel::build(soup.mesh()));
  Placed p;
  p.transforms = {Transform{}, translation(2, 0, 0)};
  p.mesh_index = {0, 0};
  Instances scene = Instances::build({accel}, p.transforms, p.mesh_index);
  Scene moved = soup;
  for (float& x : moved.vertices) x *= 2;  // grows: the old world boxes would miss it
  accel->update(moved.mesh());
  p.meshes = {moved};
  std::vector<std::int32_t> offsets;
  const Scene flat = flatten(p, offsets);
  const Rays rays = dyadic_rays(flat, 800, 1);
  InstanceHits out(rays.size());
  EXPECT_THROW(scene.intersect(rays.view(), out.view()), Error);
  scene.set_transforms(p.transforms);
  const Hits expected = intersect(Accel::build(flat.mesh(), {"naive"}), rays.view());
  EXPECT_TRUE(hits_match(flat.mesh(), rays.view(), expected,
                         intersect_instances(scene, rays.view()).flattened(offsets)));
}

TEST(Instances, VisibleAgreesWithTheFlattenedScene) {
  const Placed p = dyadic_placement(51);
  std::vector<std::int32_t> offsets;
  const Scene flat = flatten(p, offsets);
  const Accel flat_accel = Accel::build(flat.mesh());
  const Instances scene = build(p, {"bvh8"});
  Vec3f lo, hi;
  flat.bounds(lo, hi);
  Rng rng(6);
  std::vector<float> a, b;
  for (int i = 0; i < 2000; ++i) {
    const Vec3f x = rng.in_box(lo, hi), y = rng.in_box(lo, hi);
    a.insert(a.end(), {x.x, x.y, x.z}), b.insert(b.end(), {y.x, y.y, y.z});
  }
  std::vector<std::uint8_t> expected(2000), got(2000);
  flat_accel.visible(a.data(), b.data(), 2000, 1e-6f, expected.data());
  scene.visible(a.data(), b.data(), 2000, 1e-6f, got.data());
  EXPECT_EQ(expected, got);
  std::size_t seen = 0;
  for (auto v : got) seen += v;
  EXPECT_GT(seen, 100u);
  EXPECT_LT(seen, 1900u);
}

TEST(Instances, EmptyScenesAndThousandsOfSharedInstances) {
  auto sphere = std::make_shared<const Accel>(Accel::build(closed_sphere(8).mesh()));
  const Rays rays = dyadic_rays(closed_sphere(8), 300, 3);
  // No instances: every ray misses.
  const Instances none = Instances::build({sphere}, {}, {});
  const InstanceHits miss = intersect_instances(none, rays.view());
  for (std::size_t i = 0; i < rays.size(); ++i) {
    EXPECT_EQ(miss.hits.prim[i], invalid_prim);
    EXPECT_EQ(miss.instance[i], invalid_prim);
    EXPECT_EQ(miss.hits.t[i], inf);
  }
  // A 16^3 grid of one sphere: one mesh stored, the top tree small.
  std::vector<Transform> grid;
  for (int x = 0; x < 16; ++x)
    for (int y = 0; y < 16; ++y)
      for (int z = 0; z < 16; ++z)
        grid.push_back(translation(float(3 * x), float(3 * y), float(3 * z)));
  const Instances many = Instances::build({sphere}, grid, std::vector<std::uint32_t>(grid.size(), 0));
  const InstanceStats s = many.stats();
  EXPECT_EQ(s.instances, 4096u);
  EXPECT_EQ(s.triangles, 4096 * sphere->mesh().triangle_count());
  EXPECT_EQ(s.mesh_triangles, sphere->mesh().triangle_count());
  EXPECT_EQ(s.top_nodes, 2 * 4096u - 1);
  EXPECT_LT(s.memory_bytes, 4096 * sphere->stats().memory_bytes / 20);
  // Rays along the grid's rows hit the first sphere of each row they enter.
  Rays rows;
  for (int y = 0; y < 16; ++y) rows.add({-5, float(3 * y), 21}, {1, 0, 0});
  const InstanceHits h = intersect_instances(many, rows.view());
  for (int y = 0; y < 16; ++y) {
    EXPECT_EQ(h.instance[std::size_t(y)], 16 * y + 7) << y;
    EXPECT_NEAR(h.hits.t[std::size_t(y)], 4.0f, 1e-3f);
  }
}

}  // namespace
}  // namespace hitscan::test
