"""The queries beyond the closest hit, through the Python API: every hit (intersect_all,
count_hits), hit points and normals, closest points and distances, signed distance, inside
tests, invalid rays reported as misses, and rays that start on a surface."""

from __future__ import annotations

import numpy as np
import pytest

import hitscan
from conftest import closed_cube, random_rays, random_soup

ALL_HITS = [s for s in hitscan.structures() if not s.startswith(("dacrt", "cuda"))]


@pytest.fixture(scope="module")
def soup():
    rng = np.random.default_rng(5)
    v, f = random_soup(rng, 400)
    o, d = random_rays(rng, 3000)
    return v, f, o, d


@pytest.mark.parametrize("structure", ALL_HITS)
def test_intersect_all_agrees_with_the_other_queries(soup, structure):
    v, f, o, d = soup
    scene = hitscan.build(v, f, structure=structure)
    naive = hitscan.build(v, f, structure="naive").intersect_all(o, d)
    hits = scene.intersect_all(o, d)
    assert len(hits) == len(o)
    for name in ("offsets", "t", "prim", "u", "v"):
        np.testing.assert_array_equal(getattr(hits, name), getattr(naive, name))
    counts = hits.counts
    assert (counts >= 0).all() and counts.sum() == len(hits.t) and counts.max() > 3
    np.testing.assert_array_equal(scene.count_hits(o, d), counts)
    # Sorted by t within each ray, the first the closest hit.
    ray = hits.ray
    same = ray[1:] == ray[:-1]
    assert (hits.t[1:][same] >= hits.t[:-1][same]).all()
    first = scene.intersect(o, d)
    has = counts > 0
    np.testing.assert_array_equal(has, first.hit)
    np.testing.assert_array_equal(hits.t[hits.offsets[:-1][has]], first.t[has])
    # The nearest two are the first two of all.
    two = scene.intersect_all(o, d, max_hits=2)
    np.testing.assert_array_equal(two.counts, np.minimum(counts, 2))
    keep = np.concatenate([np.arange(hits.offsets[i], hits.offsets[i] + c)
                           for i, c in enumerate(two.counts)])
    np.testing.assert_array_equal(two.t, hits.t[keep])
    np.testing.assert_array_equal(two.prim, hits.prim[keep])


def test_hit_points_and_normals(soup):
    v, f, o, d = soup
    scene = hitscan.build(v, f)
    hits = scene.intersect_all(o, d)
    ray = hits.ray
    along = o[ray] + hits.t[:, None].astype(np.float64) * d[ray]
    points = hits.points()
    assert points.dtype == np.float64
    np.testing.assert_allclose(points, along, atol=1e-5)
    n = hits.normals()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-12)
    tri = v[f[hits.prim]]
    assert np.abs(np.einsum("ij,ij->i", n, tri[:, 1] - tri[:, 0])).max() < 1e-9
    first = scene.intersect(o, d)
    p = first.points()
    assert np.isnan(p[~first.hit]).all()
    np.testing.assert_allclose(p[first.hit], (o + first.t[:, None] * d)[first.hit], atol=1e-5)
    smooth = first.normals(smooth=True)
    np.testing.assert_allclose(np.linalg.norm(smooth[first.hit], axis=1), 1.0, rtol=1e-9)


def test_shared_edges_count_once_on_a_closed_cube():
    v, f = closed_cube(4)
    scene = hitscan.build(v, f)
    # Through the centre and exactly through vertices and edge midpoints of the surface.
    targets = np.concatenate([v, (v[f[:, 0]] + v[f[:, 1]]) / 2])
    d = -targets
    o = 2 * targets
    shared = scene.count_hits(o, d)
    every = scene.count_hits(o, d, dedup="none")
    np.testing.assert_array_equal(shared, 2)   # in once, out once
    assert (every > shared).mean() > 0.5       # several triangles meet there
    inside = scene.count_hits(np.zeros_like(d), targets)
    np.testing.assert_array_equal(inside, 1)


def test_unsupported_structures_and_bad_arguments(soup):
    v, f, o, d = soup
    with pytest.raises(hitscan.HitscanError, match="dacrt has no all-hits traversal"):
        hitscan.build(v, f, structure="dacrt").intersect_all(o, d)
    scene = hitscan.build(v, f)
    for bad in (0, -1, True, 1.5):
        with pytest.raises(hitscan.HitscanError, match="max_hits"):
            scene.intersect_all(o, d, max_hits=bad)
    with pytest.raises(hitscan.HitscanError, match="dedup"):
        scene.count_hits(o, d, dedup="edges")
    with pytest.raises(hitscan.HitscanError, match="invalid"):
        scene.intersect(o, d, invalid="skip")
    with pytest.raises(hitscan.HitscanError, match="points has shape"):
        scene.closest_points(np.zeros((4, 2)))
    with pytest.raises(hitscan.HitscanError, match="max_distance"):
        scene.closest_points(np.zeros((4, 3)), max_distance=-1)
    with pytest.raises(hitscan.HitscanError, match="finite"):
        scene.distance(np.array([[0, 0, np.nan]]))
    for bad in (0, 6, True):
        with pytest.raises(hitscan.HitscanError, match="votes"):
            scene.contains(np.zeros((2, 3)), votes=bad)


def test_invalid_rays_as_misses(soup):
    v, f, o, d = soup
    scene = hitscan.build(v, f)
    o, d = o[:200].copy(), d[:200].copy()
    tmax = np.full(200, np.inf, np.float32)
    d[3] = 0
    o[7, 1] = np.nan
    d[11, 2] = np.inf
    tmax[13] = -1
    bad = [3, 7, 11, 13]
    with pytest.raises(hitscan.HitscanError, match=r"origins\[7\]"):
        scene.intersect(o, d, tmax=tmax)
    hits = scene.intersect(o, d, tmax=tmax, invalid="miss")
    np.testing.assert_array_equal(hits.invalid, bad)
    assert (hits.prim[bad] == -1).all()
    good = np.setdiff1d(np.arange(200), bad)
    ref = scene.intersect(o[good], d[good], tmax=tmax[good])
    np.testing.assert_array_equal(hits.prim[good], ref.prim)
    np.testing.assert_array_equal(hits.t[good], ref.t)
    blocked = scene.occluded(o, d, tmax=tmax, invalid="miss")
    assert not blocked[bad].any()
    np.testing.assert_array_equal(blocked[good], scene.occluded(o[good], d[good], tmax=tmax[good]))
    all_hits = scene.intersect_all(o, d, tmax=tmax, invalid="miss")
    np.testing.assert_array_equal(all_hits.invalid, bad)
    assert (all_hits.counts[bad] == 0).all()
    np.testing.assert_array_equal(scene.count_hits(o, d, tmax=tmax, invalid="miss")[good],
                                  scene.count_hits(o[good], d[good], tmax=tmax[good]))


@pytest.mark.parametrize("structure", hitscan.structures())
def test_rays_that_start_on_a_surface(structure):
    v = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0], [-1, -1, 2], [1, -1, 2], [0, 1, 2]],
                 np.float32)
    scene = hitscan.build(v, [[0, 1, 2], [3, 4, 5]], structure=structure)
    o = np.array([[0.1, -0.2, 0.0]] * 20, np.float32)
    d = np.array([[0, 0, 1]] * 20, np.float32)
    assert (scene.intersect(o, d).t == 2).all()
    hits = scene.intersect(o, d, include_start=True)
    assert (hits.t == 0).all() and (hits.prim == 0).all()
    if structure in ALL_HITS:
        np.testing.assert_array_equal(scene.count_hits(o, d, include_start=True), 2)


def brute_force_distance(v, f, points):
    trimesh = pytest.importorskip("trimesh")
    tri = v[f].astype(np.float64)
    best = np.full(len(points), np.inf)
    for i, p in enumerate(points):
        q = trimesh.triangles.closest_point(tri, np.repeat(p[None], len(tri), axis=0))
        best[i] = np.linalg.norm(q - p, axis=1).min()
    return best


def test_closest_points_against_brute_force(soup):
    v, f, _, _ = soup
    rng = np.random.default_rng(9)
    points = np.concatenate([rng.random((150, 3)) * 1.6 - 0.3, v[:30],
                             (v[f[:20, 0]] + v[f[:20, 1]]) / 2])
    scene = hitscan.build(v, f)
    c = scene.closest_points(points)
    expected = brute_force_distance(v, f, points.astype(np.float32))
    np.testing.assert_allclose(c.distance, expected, rtol=1e-5, atol=1e-7)
    assert (c.distance[150:180] == 0).all()  # points on vertices
    assert (c.distance[180:] < 1e-6).all()   # on edges, but for float32 rounding
    np.testing.assert_allclose(np.linalg.norm(c.point - points, axis=1), c.distance, rtol=1e-5,
                               atol=1e-7)
    np.testing.assert_allclose(c.points(), c.point, atol=1e-6)
    np.testing.assert_array_equal(scene.distance(points), c.distance)
    near = scene.closest_points(points, max_distance=0.02)
    far = c.distance > 0.02
    assert far.any() and (~far).any()
    assert (near.prim[far] == -1).all() and np.isinf(near.distance[far]).all()
    np.testing.assert_array_equal(near.prim[~far], c.prim[~far])


def test_signed_distance_contains_and_occupancy():
    trimesh = pytest.importorskip("trimesh")
    sphere = trimesh.creation.icosphere(subdivisions=3)
    scene = hitscan.build(sphere)
    assert scene.topology()["closed"]
    assert scene.topology()["volume"] > 4
    rng = np.random.default_rng(3)
    dirs = rng.normal(size=(2000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    radius = rng.uniform(0, 2, 2000)
    points = dirs * radius[:, None]
    sd = scene.signed_distance(points)
    sure = np.abs(radius - 1) > 0.02  # the mesh lies within 1% of the unit sphere
    np.testing.assert_array_equal((sd < 0)[sure], (radius < 1)[sure])
    np.testing.assert_allclose(np.abs(sd), scene.distance(points), rtol=0, atol=0)
    np.testing.assert_array_equal(scene.contains(points)[sure], (radius < 1)[sure])
    np.testing.assert_array_equal(scene.occupancy(points),
                                  scene.contains(points).astype(np.float32))
    # Turned inside out it reads the same.
    flipped = hitscan.build(sphere.vertices, sphere.faces[:, ::-1])
    np.testing.assert_array_equal(flipped.signed_distance(points), sd)
    # A mesh with a hole has no parity, but a winding number: 1 inside, 0 outside, except
    # near the hole.
    open_scene = hitscan.build(sphere.vertices, sphere.faces[1:])
    assert not open_scene.topology()["closed"]
    assert open_scene.topology()["boundary_edges"] == 3
    with pytest.raises(hitscan.HitscanError, match="not closed"):
        open_scene.contains(points, method="rays")
    hole = sphere.triangles_center[0]
    far_from_hole = sure & (np.linalg.norm(points - hole, axis=1) > 0.5)
    np.testing.assert_array_equal(open_scene.contains(points)[far_from_hole],
                                  (radius < 1)[far_from_hole])
    osd = open_scene.signed_distance(points)
    np.testing.assert_array_equal((osd < 0)[far_from_hole], (radius < 1)[far_from_hole])
    np.testing.assert_allclose(np.abs(osd), open_scene.distance(points), rtol=0, atol=0)
    # The closed sphere's winding number is 1 inside, 0 outside; -1 turned inside out.
    w = scene.winding_number(points)
    np.testing.assert_allclose(w[sure], (radius < 1)[sure], atol=1e-2)
    np.testing.assert_allclose(flipped.winding_number(points)[sure], -1.0 * (radius < 1)[sure],
                               atol=1e-2)
    exact = scene.winding_number(points, beta=np.inf)
    assert np.abs(exact[sure] - (radius < 1)[sure]).max() < 1e-5
    assert np.abs(exact - w).max() < 1e-2
    np.testing.assert_array_equal(scene.contains(points, method="winding")[sure],
                                  (radius < 1)[sure])
    for bad in (0, -1.0, np.nan, "2", True):
        with pytest.raises(hitscan.HitscanError, match="beta"):
            scene.winding_number(points, beta=bad)
    with pytest.raises(hitscan.HitscanError, match="method"):
        scene.contains(points, method="parity")


class _OnlyDlpack:
    """An array that offers nothing but DLPack (as a CPU tensor of another library would)."""

    def __init__(self, a):
        self._a = a

    def __dlpack__(self, **kwargs):
        return self._a.__dlpack__(**kwargs)

    def __dlpack_device__(self):
        return self._a.__dlpack_device__()


def test_dlpack_and_buffer_inputs(soup):
    v, f, o, d = soup
    scene = hitscan.build(v, f)
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    ref = scene.intersect(o32, d32)
    hits = scene.intersect(_OnlyDlpack(o32), _OnlyDlpack(d32))
    np.testing.assert_array_equal(hits.t, ref.t)
    hits = scene.intersect(memoryview(o32), memoryview(d32))
    np.testing.assert_array_equal(hits.prim, ref.prim)
    built = hitscan.build(_OnlyDlpack(np.asarray(v, np.float32)), _OnlyDlpack(np.asarray(f)))
    np.testing.assert_array_equal(built.intersect(o32, d32).prim, ref.prim)
    torch = pytest.importorskip("torch")
    np.testing.assert_array_equal(scene.intersect(torch.from_numpy(o32),
                                                  torch.from_numpy(d32)).t, ref.t)


def test_meshes_far_from_the_origin_keep_their_precision():
    trimesh = pytest.importorskip("trimesh")
    sphere = trimesh.creation.icosphere(subdivisions=3)
    offset = np.array([5e5, -3e5, 2e5])
    near = hitscan.build(sphere.vertices, sphere.faces)
    far = hitscan.build(sphere.vertices + offset, sphere.faces)
    assert not near.mesh.shift.any()
    np.testing.assert_array_equal(far.mesh.shift, offset)
    np.testing.assert_allclose(far.mesh.bounds, near.mesh.bounds + offset)
    rng = np.random.default_rng(2)
    o = rng.normal(size=(4000, 3)) * 3
    d = rng.uniform(-1, 1, (4000, 3)) * 0.9 - o / 3
    a, b = near.intersect(o, d), far.intersect(o + offset, d)
    assert (a.prim == b.prim).mean() > 0.999
    np.testing.assert_allclose(b.t[a.prim == b.prim], a.t[a.prim == b.prim], rtol=1e-5)
    np.testing.assert_allclose(b.points()[b.hit], a.points()[b.hit] + offset, atol=1e-5)
    p = rng.normal(size=(2000, 3))
    np.testing.assert_allclose(far.distance(p + offset), near.distance(p), atol=1e-6)
    np.testing.assert_allclose(far.signed_distance(p + offset), near.signed_distance(p),
                               atol=1e-6)
    c = far.closest_points(p + offset)
    assert c.point.dtype == np.float64
    np.testing.assert_allclose(c.point, near.closest_points(p).point + offset, atol=1e-5)
    # What float32 coordinates there would have done (0.03 steps): many answers change.
    def rounded(x):
        return (x + offset).astype(np.float32).astype(np.float64) - offset
    crude = hitscan.build(rounded(sphere.vertices), sphere.faces)
    assert (crude.intersect(rounded(o), d).prim == a.prim).mean() < 0.98  # against > 0.999
