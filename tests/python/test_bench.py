"""Ray sets, camera and the bench harness, on small ray sets of the bundled bunny."""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

import hitscan
from hitscan import bench
from hitscan.camera import default_camera, scene_frame
from hitscan.cli import main
from hitscan.rays import KINDS, SHADOW_TMAX, face_normals, make_rays

SMALL = ["--size", "32x24", "--repeat", "1", "--threads", "1"]


def has_embreex():
    return bench.embree_status()[0]


@pytest.fixture(scope="module")
def bunny():
    return hitscan.load("bunny")


def test_camera_default_view(bunny):
    cam = default_camera(bunny.bounds, 33, 25)  # odd size: the middle pixel looks at the target
    o, d = cam.rays()
    assert o.shape == d.shape == (33 * 25, 3) and d.dtype == np.float32
    assert np.allclose(np.linalg.norm(d, axis=1), 1, atol=1e-6)
    centre, side = scene_frame(bunny.bounds)
    to_target = (centre - o[0]) / np.linalg.norm(centre - o[0])
    assert np.allclose(d[12 * 33 + 16], to_target, atol=1e-6)
    assert np.isclose(np.linalg.norm(o[0] - centre), 1.5 * side)
    assert d[0, 1] > d[-1, 1]  # row-major from the top row: Y is up


def test_ray_sets_are_deterministic(bunny):
    scene = hitscan.build(bunny)
    a = make_rays(bunny, scene, 32, 24)
    b = make_rays(bunny, scene, 32, 24)
    assert list(a) == list(KINDS)
    for k in KINDS:
        assert np.array_equal(a[k].origins, b[k].origins)
        assert np.array_equal(a[k].directions, b[k].directions)
    assert len(a["random"]) == len(a["primary"]) == 32 * 24
    hits = a["primary"].trace(scene)
    assert len(a["shadow"]) == len(a["diffuse"]) == int(hits.hit.sum()) > 0
    assert a["shadow"].query == "occluded" and np.all(a["shadow"].tmax == np.float32(SHADOW_TMAX))
    assert all(a[k].query == "intersect" for k in ("primary", "diffuse", "random"))
    # Random origins lie in the box; diffuse rays leave the surface on the camera's side.
    lo, hi = bunny.bounds
    assert np.all((a["random"].origins >= lo - 1e-6) & (a["random"].origins <= hi + 1e-6))
    assert np.allclose(np.linalg.norm(a["diffuse"].directions, axis=1), 1, atol=1e-5)


def test_face_normals_degenerate_without_warnings():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], float)
    mesh = hitscan.Mesh(v, np.array([[0, 1, 2], [0, 1, 3]]))  # the second has zero area
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        n = face_normals(mesh)
    assert np.allclose(n, [[0, 0, 1], [0, 0, 0]])


def test_agreement_counts_ties():
    ref = hitscan.Hits(np.array([1.0, np.inf, 2.0, 3.0], np.float32), np.array([0, -1, 1, 2]),
                       np.zeros(4, np.float32), np.zeros(4, np.float32))
    got = hitscan.Hits(np.array([1.0, np.inf, 2.0, 3.1], np.float32), np.array([0, -1, 7, 2]),
                       np.zeros(4, np.float32), np.zeros(4, np.float32))
    a = bench.agreement(ref, got, "intersect")
    assert a == {"rays": 4, "hit": 1.0, "t": 0.75, "prim": 1.0}


def test_run_bench_in_process(bunny):
    r = bench.run_bench(bunny, repeat=1, threads=[1], size=(32, 24))
    assert r["rays"]["primary"] == 32 * 24 and r["threads"] == [1]
    names = [row["structure"] for row in r["results"]]
    assert names == hitscan.structures()
    for row in r["results"]:
        assert row["build_seconds"] >= 0
        assert all(row["mrays"][k] > 0 for k in KINDS)
    for name in names:
        for k in KINDS:
            a = r["agreement"][name][k]
            assert a["hit"] == 1.0 and a["t"] in (1.0, None) and a["prim"] in (1.0, None)
    table = bench.format_tables(r)
    assert "MRays/s" in table and "agreement with naive" in table


def test_bench_cli_json(tmp_path):
    out = tmp_path / "b.json"
    p = subprocess.run([sys.executable, "-m", "hitscan", "bench", "bunny", *SMALL,
                        "--json", str(out)], cwd=tmp_path, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    assert "MRays/s" in p.stdout and "bvh2.median" in p.stdout
    r = json.loads(out.read_text())
    assert r["triangles"] == 69451 and r["size"] == [32, 24] and r["repeat"] == 1
    assert r["machine"]["cpu_count"] >= 1 and r["machine"]["platform"]
    assert set(r["rays"]) == set(KINDS)
    for name, per_kind in r["agreement"].items():
        for k, a in per_kind.items():
            assert a["hit"] == 1.0, (name, k, a)
            if a["t"] is not None:
                assert a["t"] == 1.0 and a["prim"] == 1.0, (name, k, a)


def test_bench_kinds_and_structures_subset(capsys):
    assert main(["bench", *SMALL, "--structures", "bvh2.median", "--kinds", "shadow,primary",
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.startswith("structure  "))
    assert "primary" in header and "shadow" in header and "random" not in header
    assert "naive*" not in out


@pytest.mark.skipif(not has_embreex(), reason="embreex is not installed")
def test_bench_compare_embree(tmp_path, capsys):
    out = tmp_path / "e.json"
    assert main(["bench", *SMALL, "--structures", "bvh2.median", "--compare", "embree",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "embree (embreex)" in text and "ratio to Embree" in text
    r = json.loads(out.read_text())
    assert r["embree"]["available"]
    rows = {row["structure"]: row for row in r["results"]}
    assert rows["embree"]["threads"] == 1
    assert all(v > 0 for v in rows["bvh2.median"]["ratio_to_embree"].values())
    for k, a in r["agreement"]["embree"].items():  # a different triangle test: allow a few
        assert a["hit"] >= 0.99 and (a["t"] is None or a["t"] >= 0.99), (k, a)


def test_bench_without_embreex(monkeypatch, capsys):
    monkeypatch.setattr(bench, "embree_status", lambda: (False, "embreex is not importable"))
    assert main(["bench", *SMALL, "--structures", "bvh2.median", "--kinds", "primary",
                 "--compare", "embree"]) == 0
    captured = capsys.readouterr()
    assert "continuing without Embree" in captured.err
    assert "Embree: not measured" in captured.out
