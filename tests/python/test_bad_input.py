"""Every bad input raises HitscanError (a ValueError) naming the argument, index and value,
and leaves the scene usable."""

from __future__ import annotations

import numpy as np
import pytest

import hitscan

TRI_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float64)
TRI_F = np.array([[0, 1, 2]])


def raises(match):
    return pytest.raises(hitscan.HitscanError, match=match)


def test_error_is_value_error():
    assert issubclass(hitscan.HitscanError, ValueError)


@pytest.mark.parametrize("bad, match", [
    (np.nan, r"vertices\[1, 2\] = nan"),
    (np.inf, r"vertices\[1, 2\] = inf"),
    (-np.inf, r"vertices\[1, 2\] = -inf"),
    (1e300, r"vertices\[1, 2\] = 1e\+300; expected a finite float32"),
])
def test_non_finite_vertices(bad, match):
    v = TRI_V.copy()
    v[1, 2] = bad
    with raises(match):
        hitscan.build(v, TRI_F)
    if not np.isfinite(bad):  # the same through the float32 path
        with raises(match):
            hitscan.build(v.astype(np.float32), TRI_F)


@pytest.mark.parametrize("faces, match", [
    ([[0, 1, 3]], r"faces\[0, 2\] = 3 but vertices has 3 rows"),
    ([[0, 1, 2], [0, -1, 2]], r"faces\[1, 1\] = -1"),
    (np.array([[0, 1, 2], [0, 1, 2**40]], np.int64), r"faces\[1, 2\] = 1099511627776"),
    (np.array([[0, 1, 2**64 - 1]], np.uint64), r"faces\[0, 2\] = 18446744073709551615"),
    (np.array([[0, 1, 200]], np.uint8), r"faces\[0, 2\] = 200"),
])
def test_face_index_out_of_range(faces, match):
    with raises(match):
        hitscan.build(TRI_V, faces)


@pytest.mark.parametrize("vertices, faces, match", [
    (np.zeros((0, 3)), np.zeros((0, 3), int), "0 vertices and 0 faces"),
    (TRI_V, np.zeros((0, 3), int), "3 vertices and 0 faces"),
    (TRI_V[:, :2], TRI_F, r"vertices has shape \(3, 2\); expected \(N, 3\)"),
    (TRI_V.ravel(), TRI_F, r"vertices has shape \(9,\)"),
    (TRI_V, TRI_F.ravel(), r"faces has shape \(3,\); expected \(F, 3\)"),
    (TRI_V, TRI_F.astype(float), "faces has dtype float64; expected an integer dtype"),
    (TRI_V.astype(complex), TRI_F, "vertices has dtype complex128"),
    (TRI_V > 0, TRI_F, "vertices has dtype bool"),
    (np.array(["a", "b", "c"]), TRI_F, "vertices has dtype <U1"),
    ([[0, 0], [1, 0, 0]], TRI_F, "vertices cannot be read as an array"),
])
def test_bad_mesh_arrays(vertices, faces, match):
    with raises(match):
        hitscan.build(vertices, faces)


def test_bad_build_options():
    with raises(r"structure = 'bvh9' is not registered; expected one of: naive, dacrt, "):
        hitscan.build(TRI_V, TRI_F, structure="bvh9")
    with raises("structure = 3"):
        hitscan.build(TRI_V, TRI_F, structure=3)
    with raises("max_leaf_size = 0"):
        hitscan.build(TRI_V, TRI_F, max_leaf_size=0)
    with raises("max_leaf_size = 70000"):
        hitscan.build(TRI_V, TRI_F, max_leaf_size=70000)
    with raises("threads = -1"):
        hitscan.build(TRI_V, TRI_F, threads=-1)
    with raises("mesh is a int"):
        hitscan.build(5)


@pytest.fixture(params=["naive", "bvh2.median"])
def scene(request):
    return hitscan.build(TRI_V, TRI_F, structure=request.param)


O = np.array([[0.2, 0.2, 1.0], [0.3, 0.3, 1.0]])
D = np.array([[0, 0, -1.0], [0, 0, -1.0]])


def still_works(scene):
    hits = scene.intersect(O, D)
    assert hits.hit.all() and np.allclose(hits.t, 1.0)


@pytest.mark.parametrize("query", ["intersect", "occluded"])
@pytest.mark.parametrize("kwargs, match", [
    (dict(origins=[[0, 0, 1], [np.nan, 0, 1]]), r"origins\[1\] = \(nan, 0, 1\); expected finite"),
    (dict(origins=[[0, 0, 1], [0, np.inf, 1]]), r"origins\[1\] = \(0, inf, 1\)"),
    (dict(directions=[[0, 0, -1], [0, 0, np.nan]]), r"directions\[1\] = \(0, 0, nan\)"),
    (dict(directions=[[0, 0, -1], [0, 0, 0]]), r"directions\[1\] = \(0, 0, 0\); expected a nonzero"),
    (dict(tmin=-1.0), r"tmin = -1; expected a number >= 0"),
    (dict(tmin=np.nan), r"tmin = nan"),
    (dict(tmax=[1.0, np.nan]), r"tmax\[1\] = nan"),
    (dict(tmax=[1.0, -2.0]), r"tmax\[1\] = -2"),
    (dict(tmax=[1.0, 2.0, 3.0]), r"tmax has shape \(3,\); expected a scalar or \(2,\)"),
    (dict(directions=[[0, 0, -1]]), r"directions has 1 rows; expected 2"),
    (dict(origins=[[0, 0, 1, 0], [0, 0, 1, 0]]), r"origins has shape \(2, 4\)"),
    (dict(origins="abc"), r"origins has dtype <U3"),
])
def test_bad_rays(scene, query, kwargs, match):
    args = dict(origins=O, directions=D, tmin=0.0, tmax=np.inf) | kwargs
    with raises(match):
        getattr(scene, query)(args["origins"], args["directions"], args["tmin"], args["tmax"])
    still_works(scene)


def test_bad_query_threads(scene):
    with raises("threads = 'x'"):
        scene.intersect(O, D, threads="x")
    with raises("threads = -2"):
        scene.occluded(O, D, threads=-2)
    still_works(scene)


def test_bad_visible(scene):
    with raises(r"p\[1\] = \(nan, 0, 0\)"):
        scene.visible([[0, 0, 0], [np.nan, 0, 0]], [[1, 1, 1], [1, 1, 1]])
    with raises(r"q\[0\] = \(inf, 1, 1\)"):
        scene.visible([[0, 0, 0]], [[np.inf, 1, 1]])
    with raises("q has 1 rows; expected 2"):
        scene.visible([[0, 0, 0], [1, 1, 1]], [[1, 1, 1]])
    with raises("eps = 1.5"):
        scene.visible([[0, 0, 0]], [[1, 1, 1]], eps=1.5)
    still_works(scene)


def test_unreadable_files(tmp_path):
    with raises("no such file"):
        hitscan.load(tmp_path / "missing.ply")
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"this is not a ply file\x00\x01")
    with raises("cannot read .* as a mesh"):
        hitscan.load(junk)
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with raises("junk|notes"):
        hitscan.load(text)
    with raises("no such file"):
        hitscan.build(str(tmp_path / "missing.obj"))


def test_point_cloud_file_is_not_a_mesh(tmp_path):
    ply = tmp_path / "points.ply"
    ply.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                   "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n")
    with raises("contains no triangles|cannot read"):
        hitscan.load(ply)
