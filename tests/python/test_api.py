"""The public API against the naive reference, on soups, a closed mesh, edge cases and scenes."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import hitscan
from conftest import SCENE_FILES, closed_cube, random_rays, random_soup, shared_scene


def assert_hits_match(ref: hitscan.Hits, got: hitscan.Hits):
    """Hit/miss and t must agree exactly: every structure finds naive's closest t (the kernels'
    box tests reach past the interval by a slack that covers the triangle test's rounding). A
    different prim only on an exact tie, since got.t is the t of got.prim's triangle under the
    same test. Same prim: identical t, u, v."""
    np.testing.assert_array_equal(ref.hit, got.hit, err_msg="hit/miss differs")
    hit = ref.hit
    np.testing.assert_array_equal(got.t[hit], ref.t[hit], err_msg="t differs")
    same = hit & (ref.prim == got.prim)
    np.testing.assert_array_equal(ref.u[same], got.u[same])
    np.testing.assert_array_equal(ref.v[same], got.v[same])
    assert np.all(np.isinf(got.t[~hit])) and np.all(got.prim[~hit] == -1)


def test_structures_listed():
    names = hitscan.structures()
    assert names[0] == "naive" and "bvh2.median" in names
    assert len(set(names)) == len(names)


def test_random_soup_against_naive(rng, structure):
    v, f = random_soup(rng)
    naive = hitscan.build(v, f, structure="naive")
    scene = hitscan.build(v, f, structure=structure)
    o, d = random_rays(rng, 3000)
    assert_hits_match(naive.intersect(o, d), scene.intersect(o, d))
    np.testing.assert_array_equal(naive.occluded(o, d), scene.occluded(o, d))
    hits = naive.intersect(o, d)
    np.testing.assert_array_equal(scene.occluded(o, d), hits.hit)


def test_tmin_tmax_per_ray(rng, structure):
    v, f = random_soup(rng)
    naive = hitscan.build(v, f, structure="naive")
    scene = hitscan.build(v, f, structure=structure)
    o, d = random_rays(rng, 2000)
    tmin = rng.random(2000) * 0.3
    tmax = tmin + rng.random(2000) * 2.0
    ref = naive.intersect(o, d, tmin, tmax)
    got = scene.intersect(o, d, tmin, tmax)
    assert_hits_match(ref, got)
    assert np.all((got.t[got.hit] > tmin[got.hit]) & (got.t[got.hit] < tmax[got.hit]))
    np.testing.assert_array_equal(scene.occluded(o, d, tmin, tmax), ref.hit)


def test_open_interval_boundaries():
    """A hit exactly at tmin or tmax does not count: the interval is open."""
    scene = hitscan.build(np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float), [[0, 1, 2]])
    o, d = np.array([[0, 0, 2.0]]), np.array([[0, 0, -1.0]])
    assert scene.intersect(o, d).t[0] == 2.0
    assert not scene.intersect(o, d, tmax=2.0).hit[0]
    assert not scene.intersect(o, d, tmin=2.0).hit[0]
    assert scene.intersect(o, d, tmin=1.999, tmax=2.001).hit[0]
    assert not scene.occluded(o, d, tmax=2.0)[0]


def test_non_unit_direction_scales_t():
    scene = hitscan.build(np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float), [[0, 1, 2]])
    o = np.array([[0, 0, 2.0], [0, 0, 2.0]])
    d = np.array([[0, 0, -1.0], [0, 0, -4.0]])
    np.testing.assert_allclose(scene.intersect(o, d).t, [2.0, 0.5])


def test_barycentrics():
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    scene = hitscan.build(verts, [[0, 1, 2]])
    o = np.array([[0.2, 0.3, 1.0]])
    hits = scene.intersect(o, [[0, 0, -1.0]])
    p = (1 - hits.u - hits.v)[:, None] * verts[0] + hits.u[:, None] * verts[1] + hits.v[:, None] * verts[2]
    np.testing.assert_allclose(p[0], [0.2, 0.3, 0.0], atol=1e-6)


def edge_and_vertex_targets(v, f):
    """Midpoints of every shared edge and every vertex, with the faces incident to each."""
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edge_faces = np.tile(np.arange(len(f)), 3)
    targets, incident = [], []
    for e in np.unique(edges, axis=0):
        targets.append((v[e[0]] + v[e[1]]) / 2)
        incident.append(edge_faces[(edges == e).all(axis=1)])
    for i in range(len(v)):
        targets.append(v[i])
        incident.append(np.nonzero((f == i).any(axis=1))[0])
    return np.array(targets), incident


def test_closed_mesh_edges_and_vertices_never_slip_through(structure):
    """Rays aimed exactly at shared edges' midpoints and at vertices of a closed cube always hit:
    from inside, and from outside wherever every face at the target faces the eye (elsewhere
    the ray only grazes the silhouette, where either answer is right)."""
    v, f = closed_cube(8)
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    targets, incident = edge_and_vertex_targets(v, f)
    scenes = [hitscan.build(v, f, structure=s) for s in ("naive", structure)]
    for eye in ([0.0, 0.0, 0.0], [0.3, -0.2, 0.1], [3.1, 2.3, 4.7], [-2.9, 0.4, 3.3]):
        eye = np.array(eye)
        inside = np.all(np.abs(eye) < 1)
        crossing = np.array([inside or bool(np.all(normals[fs] @ eye - np.einsum(
            "ij,ij->i", normals[fs], v[f[fs, 0]]) > 0)) for fs in incident])
        origins = np.tile(eye, (len(targets), 1))
        d = targets - origins
        for s in scenes:
            hits = s.intersect(origins, d)
            missed = crossing & ~hits.hit
            assert not missed.any(), f"{s.structure}: {missed.sum()} rays slipped through"
            assert s.occluded(origins, d)[crossing].all()
        assert crossing.sum() > len(targets) // 4
        assert_hits_match(scenes[0].intersect(origins, d), scenes[1].intersect(origins, d))


def test_axis_aligned_rays_on_grid(structure):
    """Axis-aligned rays through the vertices of a flat grid (zero direction components)."""
    n = 9
    xs, ys = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1)
    quads = np.array([[i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1]
                      for i in range(n - 1) for j in range(n - 1)])
    f = np.concatenate([quads[:, [0, 1, 3]], quads[:, [0, 3, 2]]])
    o = v + [0, 0, 1.0]
    d = np.tile([0, 0, -1.0], (len(o), 1))
    naive, scene = (hitscan.build(v, f, structure=s) for s in ("naive", structure))
    ref = naive.intersect(o, d)
    assert ref.hit.all()
    assert_hits_match(ref, scene.intersect(o, d))
    # Rays in the plane of the grid (edge-on) and parallel to it.
    o2 = np.array([[-1, 0.5, 0], [-1, 0.5, 0.1], [0.5, -1, 0]])
    d2 = np.array([[1, 0, 0], [1, 0, 0], [0, 1.0, 0]])
    assert_hits_match(naive.intersect(o2, d2), scene.intersect(o2, d2))
    assert not scene.intersect(o2, d2).hit.any()


def test_rays_starting_on_triangles(rng, structure):
    v, f = random_soup(rng, 200)
    naive, scene = (hitscan.build(v, f, structure=s) for s in ("naive", structure))
    tri = v[f[:50]]
    w = rng.dirichlet([1, 1, 1], 50)
    o = np.einsum("ni,nij->nj", w, tri)
    d = rng.normal(size=(50, 3))
    assert_hits_match(naive.intersect(o, d), scene.intersect(o, d))
    assert_hits_match(naive.intersect(o, d, tmin=1e-4), scene.intersect(o, d, tmin=1e-4))


def test_degenerate_triangles_kept_and_never_hit(structure):
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [0, 0, 0.0]])
    f = np.array([[0, 1, 2], [0, 0, 3], [0, 1, 3], [0, 4, 1]])  # collinear, repeated, real, repeated pos
    scene = hitscan.build(v, f, structure=structure)
    assert scene.mesh.degenerate_count == 3
    assert scene.stats()["triangles"] == 4
    o = np.array([[0.5, 0, 1], [0.2, 0.2, 1], [1.5, 0, 1], [0, 0.5, 1]])
    hits = scene.intersect(o, np.tile([0, 0, -1.0], (4, 1)))
    assert set(hits.prim[hits.hit]) <= {2}
    assert hits.prim[1] == 2


def test_visible(rng, structure):
    v, f = random_soup(rng)
    scene = hitscan.build(v, f, structure=structure)
    naive = hitscan.build(v, f, structure="naive")
    p, _ = random_rays(rng, 2000)
    q, _ = random_rays(rng, 2000)
    seen = scene.visible(p, q, eps=0.0)
    np.testing.assert_array_equal(seen, naive.visible(p, q, eps=0.0))
    np.testing.assert_array_equal(seen, ~naive.occluded(p, q - p, tmin=0.0, tmax=1.0))
    assert scene.visible(p[:5], p[:5]).all()  # coincident points see each other


def test_visible_through_a_wall():
    wall = hitscan.build(np.array([[0, -1, -1], [0, 1, -1], [0, 0, 2.0]]), [[0, 1, 2]])
    p = np.array([[-1, 0, 0], [-1, 0, 0], [-1, 5, 0]])
    q = np.array([[1, 0, 0], [-0.5, 0, 0], [1, 5, 0]])
    np.testing.assert_array_equal(wall.visible(p, q), [False, True, True])


def test_threads_same_results(rng, structure):
    v, f = random_soup(rng)
    scene = hitscan.build(v, f, structure=structure, threads=1)
    o, d = random_rays(rng, 5000)
    a, b = scene.intersect(o, d, threads=1), scene.intersect(o, d, threads=0)
    assert_hits_match(a, b)
    np.testing.assert_array_equal(a.prim, b.prim)


def test_concurrent_python_threads(rng, structure):
    v, f = random_soup(rng)
    scene = hitscan.build(v, f, structure=structure)
    o, d = random_rays(rng, 20000)
    expected = scene.intersect(o, d).prim
    results = [None] * 4

    def work(i):
        results[i] = scene.intersect(o, d).prim

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, expected)


def test_empty_ray_batch():
    scene = hitscan.build(np.eye(3), [[0, 1, 2]])
    hits = scene.intersect(np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(hits) == 0 and hits.t.dtype == np.float32 and hits.prim.dtype == np.int32
    assert scene.occluded(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)


@pytest.mark.parametrize("dtype", [np.int8, np.uint8, np.int16, np.uint16, np.int32, np.uint32,
                                   np.int64, np.uint64])
def test_face_dtypes(dtype):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    scene = hitscan.build(v, np.array([[0, 1, 2]], dtype))
    assert scene.intersect([[0.2, 0.2, 1]], [[0, 0, -1]]).prim[0] == 0


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_vertex_dtypes(dtype):
    scene = hitscan.build(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype), [[0, 1, 2]])
    assert scene.intersect([[0.2, 0.2, 1]], [[0, 0, -1]]).t[0] == 1.0


def test_trimesh_accepted():
    trimesh = pytest.importorskip("trimesh")
    sphere = trimesh.creation.icosphere(2)
    scene = hitscan.build(sphere)
    hits = scene.intersect([[0, 0, 5.0]], [[0, 0, -1.0]])
    assert hits.hit[0] and 3.9 < hits.t[0] < 4.01


def test_stats_keys():
    scene = hitscan.build("bunny")
    s = scene.stats()
    for key in ("structure", "triangles", "nodes", "leaves", "depth", "memory_bytes",
                "build_seconds"):
        assert key in s
    assert s["structure"] == "bvh8" and s["kernel"] == hitscan.kernels()[-1]
    assert s["triangles"] == 69451 and s["nodes"] == s["wide_nodes"] + s["leaves"]
    assert s["memory_bytes"] > 0 and s["build_seconds"] >= 0


@pytest.mark.parametrize("name", SCENE_FILES)
def test_shared_scenes_against_naive(name, structure):
    path = shared_scene(name)
    mesh = hitscan.load(path)
    naive = hitscan.build(mesh, structure="naive")
    scene = hitscan.build(mesh, structure=structure)
    rng = np.random.default_rng(5)
    lo, hi = mesh.bounds
    n = 400
    o = lo + rng.random((n, 3)) * (hi - lo)
    d = rng.normal(size=(n, 3))
    assert_hits_match(naive.intersect(o, d), scene.intersect(o, d))
    np.testing.assert_array_equal(naive.occluded(o, d), scene.occluded(o, d))


def test_build_options_described_once():
    """Every BuildOptions field of the C++ header is in the description build() is made from
    (python/bindings/build_options.hpp), and build()'s signature, docstring, the presets, the
    CLI flags and the stats table all follow it."""
    import inspect
    import re
    from pathlib import Path

    from hitscan.api import BUILD_OPTIONS
    from hitscan.bench.stats import BUILD_OPTIONS as STATS_OPTIONS
    from hitscan.cli import _parser

    header = (Path(__file__).resolve().parents[2] / "include/hitscan/options.hpp").read_text()
    body = header[header.index("struct BuildOptions {"):header.index("static BuildOptions fast()")]
    fields = set(re.findall(r"^\s+[\w:<>]+\*? (\w+) = ", body, re.M))
    assert {"max_leaf_size", "packets", "gpu_persistent", "interrupt"} <= fields
    assert fields - {"structure", "threads", "interrupt"} == set(BUILD_OPTIONS)
    params = inspect.signature(hitscan.build).parameters
    doc = hitscan.build.__doc__
    flags = _parser().parse_args(["stats"])
    for name, o in BUILD_OPTIONS.items():
        assert params[name].kind is inspect.Parameter.KEYWORD_ONLY and name + ":" in doc
        assert hasattr(flags, name), name
        assert set(hitscan.presets()["fast"]) == {"structure", *BUILD_OPTIONS}
        assert o.default == hitscan.presets()["balanced"][name]  # what the docs show
    assert STATS_OPTIONS == ("preset", *BUILD_OPTIONS)
    # each kind of value is checked by its description
    with pytest.raises(hitscan.HitscanError, match="gpu_sort_rays = 1; expected True or False"):
        hitscan.build([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], gpu_sort_rays=1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'max_leaf'"):
        hitscan.build([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], max_leaf=4)
    scene = hitscan.build([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], structure="bvh2.binned",
                          traversal_cost=2, max_leaf_size=None)
    assert scene.stats()["traversal_cost"] == 2.0
