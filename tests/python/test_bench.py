"""Ray sets, camera and the bench harness, on small ray sets of the bundled bunny."""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import hitscan
from hitscan import bench
from hitscan.render.camera import (INSIDE_VIEWPOINTS, default_camera, framing_camera, resolve_viewpoint,
                            scene_frame)
from hitscan.cli import main
from hitscan.render.rays import KINDS, SHADOW_TMAX, RaySet, face_normals, make_rays

from conftest import random_rays, random_soup, shared_scene

SMALL = ["--size", "32x24", "--repeat", "1", "--threads", "1"]


REPO = Path(__file__).resolve().parents[2]
#: The Embree 3 driver this checkout builds (tools/test.sh builds the release preset first).
EMBREE3_DRIVER = Path(os.environ.get("HITSCAN_EMBREE3_PEER")
                      or REPO / "build" / "release" / "bench" / "hitscan_embree3_peer")


#: The tinybvh driver; in CI (CI=true) tinybvh's header is at ../shared/peers/tinybvh, so the
#: driver must have been built there and its tests must run.
TINYBVH_DRIVER = Path(os.environ.get("HITSCAN_TINYBVH_PEER")
                      or REPO / "build" / "release" / "bench" / "hitscan_tinybvh_peer")
IN_CI = os.environ.get("CI", "").lower() == "true"


def not_measured_row(text: str, label: str, why: str) -> bool:
    """Whether the tables have the row "LABEL   not measured: WHY..." (padding as wide as the
    labels)."""
    return any(line.startswith(label + " ") and line[len(label):].lstrip().startswith(
        "not measured: " + why) for line in text.splitlines())


def has_embreex():
    return bench.embree_status()[0]


@pytest.fixture
def embree3(monkeypatch):
    """The built Embree 3 driver, pointed at through HITSCAN_EMBREE3_PEER; skips without it."""
    if not (EMBREE3_DRIVER.is_file() and os.access(EMBREE3_DRIVER, os.X_OK)):
        pytest.skip(f"Embree 3 driver not built ({EMBREE3_DRIVER}; needs libembree-dev)")
    monkeypatch.setenv("HITSCAN_EMBREE3_PEER", str(EMBREE3_DRIVER))
    ok, info, about = bench.embree3_status()
    assert ok, info
    return about


@pytest.fixture
def no_embree3(monkeypatch, tmp_path):
    """HITSCAN_EMBREE3_PEER pointing at a file that does not exist."""
    monkeypatch.setenv("HITSCAN_EMBREE3_PEER", str(tmp_path / "no_such_driver"))


@pytest.fixture
def tinybvh(monkeypatch):
    """The built tinybvh driver, pointed at through HITSCAN_TINYBVH_PEER; skips without it,
    except in CI, where it must be there."""
    if not (TINYBVH_DRIVER.is_file() and os.access(TINYBVH_DRIVER, os.X_OK)):
        if IN_CI:
            pytest.fail(f"CI=true but the tinybvh driver {TINYBVH_DRIVER} was not built "
                        "(tinybvh's header should be at ../shared/peers/tinybvh)")
        pytest.skip(f"tinybvh driver not built ({TINYBVH_DRIVER}; needs tinybvh's header)")
    monkeypatch.setenv("HITSCAN_TINYBVH_PEER", str(TINYBVH_DRIVER))
    ok, info, about = bench.tinybvh_status()
    assert ok, info
    return about


@pytest.fixture
def no_tinybvh(monkeypatch, tmp_path):
    """HITSCAN_TINYBVH_PEER pointing at a file that does not exist."""
    monkeypatch.setenv("HITSCAN_TINYBVH_PEER", str(tmp_path / "no_such_tinybvh"))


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
    b = make_rays(bunny, None, 32, 24)  # None: the default structure, the same rays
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
    # outside: few primary hits, so few secondary rays for naive to trace (this test is slow)
    r = bench.run_bench(bunny, repeat=1, threads=[1], size=(32, 24), camera="outside")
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
    assert "cost per ray: measured vs predicted" in table
    assert r["rays_traced_with"] == hitscan.build(bunny).structure
    for row in r["results"]:
        # dacrt stores no tree: no SAH cost and no predictions
        assert row["sah_cost"] > 0 if not row["structure"].startswith("dacrt") else \
            row["sah_cost"] is None
        # EPO is defined for binary trees (and naive); the wide ones report None
        binary = row["structure"] == "naive" or row["structure"].startswith("bvh2")
        assert row["epo"] >= 0 if binary else row["epo"] is None
        # the build's constants: the options' (1, 1), for every structure
        assert (row["traversal_cost"], row["intersection_cost"]) == (1.0, 1.0)
    cost = r["cost_per_ray"]
    assert list(cost) == names
    for name, c in cost.items():
        if name.startswith("dacrt"):
            assert c["predicted"] == {"nodes_per_ray": None, "triangles_per_ray": None}
        else:
            assert c["predicted"]["nodes_per_ray"] >= 0
            assert c["predicted"]["triangles_per_ray"] > 0
        for k in KINDS:
            m = c["measured"][k]
            assert m["rays"] == r["rays"][k] and 0 < m["rays_in_root"] <= m["rays"]
            assert m["in_root"]["triangles_tested"] >= m["triangles_tested"] > 0, (name, k)
            if name != "naive":
                assert m["in_root"]["nodes_visited"] >= 1 and m["boxes_tested"] >= 1
    naive = cost["naive"]["measured"]
    assert naive["primary"]["triangles_tested"] == bunny.triangle_count
    assert naive["primary"]["nodes_visited"] == 0
    assert naive["shadow"]["triangles_tested"] <= bunny.triangle_count  # any hit stops early
    # The SAH trees do less work per ray than the median split, as predicted.
    for k in ("diffuse", "random"):
        assert (cost["bvh2.binned"]["measured"][k]["triangles_tested"]
                < cost["bvh2.median"]["measured"][k]["triangles_tested"])
    assert (cost["bvh2.binned"]["predicted"]["triangles_per_ray"]
            < cost["bvh2.median"]["predicted"]["triangles_per_ray"])


def test_bench_cli_json(tmp_path):
    out = tmp_path / "b.json"
    p = subprocess.run([sys.executable, "-m", "hitscan", "bench", "bunny", *SMALL,
                        "--camera", "outside", "--json", str(out)], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "MRays/s" in p.stdout and "bvh2.median" in p.stdout
    assert "cost per ray: measured vs predicted" in p.stdout
    r = json.loads(out.read_text())
    assert set(r["cost_per_ray"]) == set(hitscan.structures()) and r["build_options"] == {}
    assert r["triangles"] == 69451 and r["size"] == [32, 24] and r["repeat"] == 1
    assert r["machine"]["cpu_count"] >= 1 and r["machine"]["platform"]
    assert set(r["rays"]) == set(KINDS)
    assert r["camera"]["viewpoint"] == r["camera"]["requested"] == "outside"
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
    assert not_measured_row(captured.out, "embree (embreex)", "embreex is not importable")


def test_bench_build_options(tmp_path, capsys):
    """Build options reach every structure; the third table compares counted with predicted."""
    out = tmp_path / "o.json"
    assert main(["bench", *SMALL, "--structures", "bvh2.median,bvh2.sweep,bvh2.binned",
                 "--kinds", "primary,shadow", "--bin-count", "4", "--max-leaf-size", "8",
                 "--traversal-cost", "3", "--no-progress", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "traversal cost 3, intersection cost 1" in text
    assert "max_leaf_size 8" in text and "bin_count 4" in text
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith("structure ") and "SAH" in line)
    assert header.split()[:6] == ["structure", "threads", "build", "s", "SAH", "EPO"]
    i = next(i for i, line in enumerate(lines) if line.startswith("cost per ray"))
    assert lines[i + 1].split() == ["structure", "predicted", "primary", "shadow"]
    assert lines[i + 2].startswith("% rays in root box")
    assert lines[i + 3].startswith("% rays that hit")
    assert [line.split()[0] for line in lines[i + 4:i + 7]] == ["bvh2.median", "bvh2.sweep",
                                                                 "bvh2.binned"]
    r = json.loads(out.read_text())
    assert r["build_options"] == {"max_leaf_size": 8, "bin_count": 4, "traversal_cost": 3.0}
    for row in r["results"]:
        assert row["traversal_cost"] == 3.0
        assert len(row["leaf_size_histogram"]) <= 9  # no leaf over 8 triangles
    assert set(r["cost_per_ray"]["bvh2.binned"]["measured"]) == {"primary", "shadow"}


def test_counted_runs_apart_from_timed_runs(bunny, monkeypatch):
    """The timed runs never ask for counters; each structure's rays are counted once per kind."""
    calls = []
    for query in ("intersect", "occluded"):
        original = getattr(hitscan.Scene, query)

        def wrapped(self, *args, _original=original, stats=False, **kwargs):
            calls.append((self.structure, stats))
            return _original(self, *args, stats=stats, **kwargs)

        monkeypatch.setattr(hitscan.Scene, query, wrapped)
    r = bench.run_bench(bunny, ["bvh2.binned"], ["primary", "shadow"], repeat=2, threads=[1],
                        size=(16, 12))
    binned = [stats for s, stats in calls if s == "bvh2.binned"]
    assert sum(binned) == 2  # one counted run per kind
    assert binned.count(False) >= 2 * (1 + 2)  # warm-up and timed runs, uncounted
    assert r["cost_per_ray"]["bvh2.binned"]["measured"]["primary"]["rays"] == 16 * 12


def _row(structure, threads, peer=None, **mrays):
    return {"structure": structure, "threads": threads, "peer": peer, "mrays": mrays}


def test_ratio_to_fastest_peer_per_kind_and_thread_count():
    rows = [_row("bvh2.binned", 1, primary=10.0, random=2.0),
            _row("bvh2.binned", 2, primary=20.0, random=4.0),
            _row("embree", 1, "embreex", primary=5.0, random=3.0),
            _row("embree3.single", 1, "embree3", primary=8.0, random=4.0),
            _row("embree3.packet16", 1, "embree3", primary=16.0, random=3.5),
            _row("embree3.packet16", 2, "embree3", primary=25.0, random=None),
            _row("mitsuba", 2, "mitsuba", primary=24.0, random=5.0)]
    fastest = bench.add_peer_ratios(rows, ["primary", "random"])
    assert fastest == {"1": {"primary": {"peer": "embree3.packet16", "mrays": 16.0},
                             "random": {"peer": "embree3.single", "mrays": 4.0}},
                       "2": {"primary": {"peer": "embree3.packet16", "mrays": 25.0},
                             "random": {"peer": "mitsuba", "mrays": 5.0}}}
    one, two = rows[0]["ratio_to_fastest_peer"], rows[1]["ratio_to_fastest_peer"]
    assert one == {"primary": {"ratio": 10 / 16, "peer": "embree3.packet16"},
                   "random": {"ratio": 0.5, "peer": "embree3.single"}}
    assert two == {"primary": {"ratio": 0.8, "peer": "embree3.packet16"},
                   "random": {"ratio": 0.8, "peer": "mitsuba"}}
    assert all("ratio_to_fastest_peer" not in r for r in rows[2:])
    # No peer at a thread count: no ratio there.
    rows = [_row("naive", 4, primary=1.0), _row("embree", 1, "embreex", primary=2.0)]
    bench.add_peer_ratios(rows, ["primary"])
    assert rows[0]["ratio_to_fastest_peer"] == {"primary": None}


def test_embree3_driver_absent(no_embree3, tmp_path, capsys):
    ok, info, _ = bench.embree3_status()
    assert not ok and "HITSCAN_EMBREE3_PEER" in info and "no_such_driver" in info
    out = tmp_path / "n.json"
    assert main(["bench", *SMALL, "--structures", "bvh2.median", "--kinds", "primary",
                 "--compare", "embree", "--no-progress", "--json", str(out)]) == 0
    captured = capsys.readouterr()
    assert "continuing without Embree 3" in captured.err
    assert not_measured_row(captured.out, "embree3 medium", "HITSCAN_EMBREE3_PEER=")
    r = json.loads(out.read_text())
    e3 = r["peers"]["embree3"]
    assert e3["requested"] and not e3["available"] and "no_such_driver" in e3["info"]
    assert not any(row["structure"].startswith("embree3") for row in r["results"])
    assert r["results"][0]["mrays"]["primary"] > 0


def test_embree3_driver_agrees_with_naive(embree3, tmp_path):
    """The driver's answers on a random soup, in both modes: a ray count that leaves a partial
    packet and a partial chunk, per-ray tmin and tmax, both queries."""
    rng = np.random.default_rng(7)
    v, f = random_soup(rng, 200)
    mesh = hitscan.Mesh(v, f)
    o, d = random_rays(rng, 1000 + 13)
    n = len(o)
    tmin = np.where(np.arange(n) % 3 == 0, 0.3, 0.0).astype(np.float32)
    tmax = np.where(np.arange(n) % 5 == 0, 0.8, np.inf).astype(np.float32)
    sets = {q: RaySet(q, o.astype(np.float32), d.astype(np.float32), tmin, tmax, q)
            for q in ("intersect", "occluded")}
    out, answers = bench.run_embree3(embree3["driver"], mesh, sets, [1, 2], 1, "high")
    assert out["build_quality"] == "high" and out["threads"] == [1, 2]
    assert set(out["build_seconds"]) == {"1", "2"}
    naive = hitscan.build(mesh, structure="naive")
    for q, rs in sets.items():
        assert out["rays"][q]["rays"] == n and out["rays"][q]["query"] == q
        ref = rs.trace(naive)
        for mode in bench.EMBREE3_MODES:
            assert all(out["rays"][q]["seconds"][mode][t] > 0 for t in ("1", "2"))
            a = bench.agreement(ref, answers[q][mode], q)
            assert a["hit"] >= 0.995 and (a["t"] is None or a["t"] >= 0.995), (q, mode, a)
            if q == "intersect":  # u, v of the same triangle hit
                got = answers[q][mode]
                same = (got.prim == ref.prim) & (ref.prim >= 0)
                assert np.allclose(got.u[same], ref.u[same], atol=1e-4)
        if q == "intersect":
            assert np.array_equal(answers[q]["single"].prim, answers[q]["packet16"].prim)


def test_bench_compare_embree3_rows(embree3, bunny):
    """Both build qualities side by side in one run, each in both modes at each thread count."""
    r = bench.run_bench(bunny, ["bvh2.binned"], ["primary", "shadow"], repeat=1, threads=[1, 2],
                        size=(32, 24), compare=["embree"], embree3_quality="medium,high")
    e3 = r["peers"]["embree3"]
    assert e3["available"] and e3["build_quality"] == ["medium", "high"] and e3["driver"]
    assert e3["qualities"] == {"medium": {"available": True}, "high": {"available": True}}
    rows = [row for row in r["results"] if row.get("peer") == "embree3"]
    assert [(row["build_quality"], row["mode"], row["threads"]) for row in rows] == [
        (q, m, t) for q in ("medium", "high") for m in ("single", "packet16") for t in (1, 2)]
    for row in rows:
        assert row["structure"] == f"embree3.{row['build_quality']}.{row['mode']}"
        assert row["build_seconds"] > 0 and row["sah_cost"] is None
        assert all(row["mrays"][k] > 0 for k in ("primary", "shadow"))
        assert row["rays"] == {k: r["rays"][k] for k in ("primary", "shadow")}
    for q in ("medium", "high"):
        for mode in ("single", "packet16"):
            for k, a in r["agreement"][f"embree3.{q}.{mode}"].items():
                assert a["hit"] >= 0.99 and (a["t"] is None or a["t"] >= 0.99), (q, mode, k, a)
    for row in r["results"]:
        if row.get("peer") is None:
            ratios = row["ratio_to_fastest_peer"]
            for k in ("primary", "shadow"):
                best = r["fastest_peer"][str(row["threads"])][k]
                assert ratios[k]["peer"] == best["peer"]
                assert ratios[k]["ratio"] == pytest.approx(row["mrays"][k] / best["mrays"])
    table = bench.format_tables(r)
    assert "ratio to the fastest peer" in table
    for label in ("embree3 medium packet16", "embree3 high single", "embree3 high packet16"):
        assert label in table
    assert r["not_measured"] == []


def test_bench_compare_option_lists(monkeypatch, no_embree3, capsys):
    """--compare takes a comma list or repeats; unknown peers are a usage error."""
    seen = {}

    def fake_run_bench(*args, **kwargs):
        seen.update(kwargs)
        raise SystemExit(0)

    monkeypatch.setattr(bench, "run_bench", fake_run_bench)
    monkeypatch.setattr(bench, "mitsuba_status", lambda: (True, "fake"))
    assert main(["bench", *SMALL, "--compare", "mitsuba,embree", "--compare", "embree"]) == 0
    assert seen["compare"] == ["mitsuba", "embree"] and seen["embree3_quality"] == ["medium"]
    assert seen["camera"] == "auto"  # the default: inside or framing, resolved with the mesh
    assert main(["bench", *SMALL, "--compare", "tinybvh", "--embree3-quality", "medium,high",
                 "--camera", "outside"]) == 0
    assert seen["compare"] == ["tinybvh"] and seen["embree3_quality"] == ["medium", "high"]
    assert seen["camera"] == "outside"
    assert main(["bench", *SMALL, "--compare", "embree,optix"]) == 2
    assert "unknown peer 'optix'" in capsys.readouterr().err
    assert main(["bench", *SMALL, "--embree3-quality", "medium,best"]) == 2
    assert "unknown build quality 'best'" in capsys.readouterr().err


def test_bench_without_mitsuba(monkeypatch, capsys):
    monkeypatch.setattr(bench, "mitsuba_status", lambda: (False, "mitsuba is not importable"))
    assert main(["bench", *SMALL, "--structures", "bvh2.median", "--kinds", "primary",
                 "--compare", "mitsuba", "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "continuing without Mitsuba" in captured.err
    assert not_measured_row(captured.out, "mitsuba", "mitsuba is not importable")


def test_bench_compare_mitsuba(bunny):
    ok, why = bench.mitsuba_status()  # imports mitsuba: only here, not at collection
    if not ok:
        pytest.skip(why)
    r = bench.run_bench(bunny, ["bvh2.binned"], ["primary", "shadow"], repeat=1, threads=[1],
                        size=(24, 16), compare=["mitsuba"])
    mi = r["peers"]["mitsuba"]
    assert mi["available"] and mi["variant"] == "llvm_ad_rgb"
    assert set(mi["convert_seconds"]) == {"primary", "shadow"}
    (row,) = [row for row in r["results"] if row.get("peer") == "mitsuba"]
    assert row["threads"] == 1 and row["build_seconds"] > 0
    assert all(row["mrays"][k] > 0 for k in ("primary", "shadow"))
    for k, a in r["agreement"]["mitsuba"].items():
        assert a["hit"] >= 0.99 and (a["t"] is None or a["t"] >= 0.99), (k, a)
    binned = r["results"][0]["ratio_to_fastest_peer"]
    assert binned["primary"]["peer"] == "mitsuba"
    assert "mitsuba" in bench.format_tables(r)


BENCH_TRACE = REPO / "build" / "release" / "bench" / "hitscan_bench_trace"


def test_dump_bench_rays_round_trip(tmp_path):
    """tools/dump_bench_rays.py writes the benchmark's rays; hitscan_bench_trace --ray-file (when
    built) traces exactly those rays and finds the hits that hitscan finds on them."""
    subprocess.run([sys.executable, str(REPO / "tools" / "dump_bench_rays.py"), "bunny",
                    "--size", "64x48", "--subset", "1000", "--out", str(tmp_path), "--camera",
                    "outside"], check=True, capture_output=True)
    mesh = hitscan.load("bunny")
    expected = {k: rs.subset(slice(max(0, len(rs) // 2 - 500) if k == "primary" else 0,
                                   None)).subset(slice(0, 1000))
                for k, rs in make_rays(mesh, width=64, height=48).items()}
    scene = hitscan.build(mesh, structure="bvh8")
    hits = {}
    for kind, rs in expected.items():
        raw = (tmp_path / f"bunny.{kind}.rays").read_bytes()
        assert raw[:8] == b"HSRAYS01"
        n = int(np.frombuffer(raw[8:16], np.uint64)[0])
        assert n == len(rs) and int(np.frombuffer(raw[16:20], np.uint32)[0]) == (rs.query == "occluded")
        data = np.frombuffer(raw[24:], np.float32)
        assert np.array_equal(data[:3 * n].reshape(n, 3), rs.origins)
        assert np.array_equal(data[6 * n:7 * n], rs.tmin) and np.array_equal(data[7 * n:], rs.tmax)
        answers = rs.trace(scene)
        hits[kind] = int(np.sum(answers)) if rs.query == "occluded" else int(np.sum(answers.hit))
    if not BENCH_TRACE.is_file():
        pytest.skip(f"{BENCH_TRACE} not built")
    ply = tmp_path / "bunny.ply"  # the binary PLY layout bench_trace reads
    v = np.ascontiguousarray(mesh.vertices, np.float32)
    f = np.ascontiguousarray(mesh.faces, np.int32)
    faces = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", 3)])
    faces["n"], faces["i"] = 3, f
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\nproperty float x\n"
              f"property float y\nproperty float z\nelement face {len(f)}\n"
              "property list uchar int vertex_indices\nend_header\n")
    ply.write_bytes(header.encode() + v.astype("<f4").tobytes() + faces.tobytes())
    cmd = [str(BENCH_TRACE), str(ply), "--runs", "1", "--threads", "1", "--structures", "bvh8",
           "--json"] + [a for k in expected for a in ("--ray-file", f"{k}={tmp_path / f'bunny.{k}.rays'}")]
    lines = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.splitlines()
    got = {r["ray_type"]: (r["rays"], r["hits"]) for r in map(json.loads, lines)}
    assert got == {k: (len(rs), hits[k]) for k, rs in expected.items()}


# --- tinybvh, the honest camera, ray shares, fastest-peer cells, "not measured" rows ---------

def test_tinybvh_driver_agrees_with_naive(tinybvh):
    """Every layout and build of the tinybvh driver on a random soup: directions of random
    length (its t is a length, the driver's is parametric), per-ray tmin (its rays have none:
    the origin moves) and tmax, both queries, a partial chunk, two thread counts."""
    rng = np.random.default_rng(11)
    v, f = random_soup(rng, 400, 0.3)
    mesh = hitscan.Mesh(v, f)
    o, d = random_rays(rng, 1000 + 13)
    d *= rng.uniform(0.2, 5.0, (len(d), 1))  # not unit length
    n = len(o)
    tmin = np.where(np.arange(n) % 3 == 0, 0.3, 0.0).astype(np.float32)
    tmax = np.where(np.arange(n) % 5 == 0, 0.8, np.inf).astype(np.float32)
    sets = {q: RaySet(q, o.astype(np.float32), d.astype(np.float32), tmin, tmax, q)
            for q in ("intersect", "occluded")}
    out, answers = bench.run_tinybvh(tinybvh["driver"], mesh, sets, [1, 2], 1)
    modes = [f"{layout}.{b}" for layout in ("bvh4_cpu", "bvh8_cpu") for b in ("hq", "plain")]
    assert list(out["modes"]) == modes and out["threads"] == [1, 2]
    assert {m: v["build"] for m, v in out["modes"].items()} == {
        "bvh4_cpu.hq": "BuildHQ", "bvh4_cpu.plain": "Build", "bvh8_cpu.hq": "BuildHQ",
        "bvh8_cpu.plain": "Build"}
    naive = hitscan.build(mesh, structure="naive")
    for q, rs in sets.items():
        ref = rs.trace(naive)
        hits = int(np.sum(ref)) if q == "occluded" else int(np.sum(ref.prim >= 0))
        assert 0.15 * n < hits < 0.9 * n  # both answers are common: a real check
        for mode in modes:
            assert out["modes"][mode]["build_seconds"] > 0
            assert all(out["modes"][mode]["seconds"][q][t] > 0 for t in ("1", "2"))
            a = bench.agreement(ref, answers[q][mode], q)
            assert a["hit"] >= 0.995 and (a["t"] is None or a["t"] >= 0.995), (q, mode, a)
            if q == "intersect":
                got = answers[q][mode]
                same = (got.prim == ref.prim) & (ref.prim >= 0)
                assert same.sum() > 0.99 * (ref.prim >= 0).sum()
                assert np.allclose(got.u[same], ref.u[same], atol=1e-4)
                assert np.allclose(got.v[same], ref.v[same], atol=1e-4)
                assert np.all(got.t[got.prim < 0] == np.inf)


def test_tinybvh_driver_rejects_bad_rays(tinybvh, tmp_path):
    """A zero direction is an error that names the ray, not a crash inside tinybvh."""
    mesh = hitscan.Mesh(np.eye(3), np.array([[0, 1, 2]]))
    d = np.array([[1, 1, 1], [0, 0, 0]], np.float32)
    rs = RaySet("intersect", np.zeros((2, 3), np.float32), d, np.zeros(2, np.float32),
                np.full(2, np.inf, np.float32), "intersect")
    with pytest.raises(RuntimeError, match=r"ray 1 has .*non-zero direction"):
        bench.run_tinybvh(tinybvh["driver"], mesh, {"bad": rs}, [1], 1)


def test_bench_compare_tinybvh_rows(tinybvh, bunny):
    r = bench.run_bench(bunny, ["bvh2.binned"], ["primary", "random"], repeat=1, threads=[1, 2],
                        size=(32, 24), compare=["tinybvh"])
    tb = r["peers"]["tinybvh"]
    assert tb["available"] and tb["driver"] and set(tb["modes"]) == {
        "bvh4_cpu.hq", "bvh4_cpu.plain", "bvh8_cpu.hq", "bvh8_cpu.plain"}
    rows = [row for row in r["results"] if row.get("peer") == "tinybvh"]
    assert len(rows) == 4 * 2
    for row in rows:
        assert row["structure"] == f"tinybvh.{row['mode']}"
        assert row["build"] == ("BuildHQ" if row["mode"].endswith(".hq") else "Build")
        assert all(row["mrays"][k] > 0 for k in ("primary", "random"))
    for mode in tb["modes"]:
        for k, a in r["agreement"][f"tinybvh.{mode}"].items():
            assert a["hit"] >= 0.99 and a["t"] >= 0.99, (mode, k, a)
    table = bench.format_tables(r)
    assert "tinybvh bvh8_cpu hq" in table and "tinybvh: tinybvh 1.6" in table
    assert "(tinybvh " in table  # the only peer: it is named in every ratio cell
    assert r["not_measured"] == []


def test_framing_camera_fills_the_frame(bunny):
    """From the framing camera nearly every primary ray hits the bunny; from the outside
    camera most miss (the reason for the rule)."""
    scene = hitscan.build(bunny)
    cam = framing_camera(bunny, 64, 48, scene)
    o, d = cam.rays()
    framed = float(np.mean(scene.intersect(o, d).prim >= 0))
    o, d = default_camera(bunny.bounds, 64, 48).rays()
    outside = float(np.mean(scene.intersect(o, d).prim >= 0))
    assert framed >= 0.9 and outside < 0.4, (framed, outside)
    # The eye is outside the (closed, consistently wound) bunny: it sees front faces.
    o, d = cam.rays()
    hits = scene.intersect(o, d)
    hit = hits.prim >= 0
    front = np.sum(face_normals(bunny, hits.prim[hit]) * d[hit], axis=1) < 0
    assert np.mean(front) > 0.95
    # It looks along the outside camera's direction.
    out = default_camera(bunny.bounds, 64, 48)
    assert np.allclose(out.basis()[0], cam.basis()[0], atol=1e-9)
    # auto is framing for objects and inside for the interiors.
    assert resolve_viewpoint(bunny, "auto", "bunny", 64, 48, scene)[1] == "framing"
    assert resolve_viewpoint(bunny, "auto", "x/sibenik.ply", 64, 48, scene) == (
        INSIDE_VIEWPOINTS["sibenik"], "inside")
    assert resolve_viewpoint(bunny, "outside", "bunny")[0] is None
    with pytest.raises(hitscan.HitscanError, match="no inside viewpoint"):
        resolve_viewpoint(bunny, "inside", "bunny")


def test_inside_camera_most_rays_hit():
    mesh = hitscan.load(str(shared_scene("sibenik.ply")))
    r = bench.run_bench(mesh, ["bvh8"], ["primary"], repeat=1, threads=[1], size=(32, 24),
                        name="sibenik.ply")
    assert r["camera"]["viewpoint"] == "inside" and r["camera"]["requested"] == "auto"
    assert r["camera"]["eye"] == list(INSIDE_VIEWPOINTS["sibenik"][0])
    assert r["ray_shares"]["primary"]["hit"] >= 0.9
    assert r["ray_shares"]["primary"]["in_root_box"] == 1.0  # the eye is inside the box


def test_root_box_share_against_numpy():
    """Rays built to enter the box or not: towards points inside it, away from it, parallel to
    a face outside its slab, from inside, and segments that stop short or start past it."""
    rng = np.random.default_rng(5)
    lo, hi = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 3.0, 2.5])
    n = 400
    o = lo - 2 + rng.random((n, 3)) * (hi - lo + 4)
    inside_o = np.all((o >= lo) & (o <= hi), axis=1)
    target = lo + rng.random((n, 3)) * (hi - lo)
    d = target - o
    kind = np.arange(n) % 5
    d[kind == 1] *= -1                                            # away from the box ...
    tmax = np.full(n, np.inf)
    tmin = np.zeros(n)
    tmax[kind == 2] = 1e-6                                        # stops before the box ...
    tmin[kind == 3] = 1e3                                         # starts past it ...
    d[kind == 4] = [0.0, 0.0, 1.0]                                # parallel to z
    o[kind == 4, 0] = np.where(np.arange(np.sum(kind == 4)) % 2, 5.0, 0.0)  # in or out of x
    o[kind == 4, 1] = 1.0
    inside_o = np.all((o >= lo) & (o <= hi), axis=1)
    expected = np.where(kind == 0, True, inside_o)                # ... unless it starts inside
    expected[kind == 3] = False                                   # (past it even from inside)
    expected[kind == 4] = (o[kind == 4, 0] == 0.0) & (o[kind == 4, 2] <= hi[2])
    rs = RaySet("test", o.astype(np.float32), d.astype(np.float32), tmin.astype(np.float32),
                tmax.astype(np.float32), "intersect")
    assert bench.root_box_share(rs, (lo, hi)) == pytest.approx(np.mean(expected))
    assert 0.2 < np.mean(expected) < 0.8


def test_ray_shares_in_every_table(bunny):
    r = bench.run_bench(bunny, ["bvh2.binned"], ["primary", "shadow"], repeat=1, threads=[1],
                        size=(32, 24), camera="outside")
    rays = make_rays(bunny, None, 32, 24, ["primary", "shadow"])
    scene = hitscan.build(bunny)
    hit = scene.intersect(rays["primary"].origins, rays["primary"].directions).prim >= 0
    shares = r["ray_shares"]
    assert shares["primary"]["hit"] == pytest.approx(np.mean(hit))
    blocked = rays["shadow"].trace(scene)
    assert shares["shadow"]["hit"] == pytest.approx(np.mean(blocked))
    # From outside, the rays that enter the root box are those the counted runs saw enter it.
    counted = r["cost_per_ray"]["bvh2.binned"]["measured"]
    for k in ("primary", "shadow"):
        assert shares[k]["in_root_box"] * shares[k]["rays"] == pytest.approx(
            counted[k]["rays_in_root"], abs=2)
    assert shares["primary"]["in_root_box"] < 0.6 and shares["shadow"]["in_root_box"] == 1.0
    table = bench.format_tables(r)
    assert table.count("% rays in root box") == table.count("% rays that hit") == 3
    pct = f"{np.floor(1000 * np.mean(hit)) / 10:.1f}%"
    assert any(line.startswith("% rays that hit") and pct in line for line in table.splitlines())


def test_fastest_peer_named_in_each_cell():
    rows = [{**_row("bvh8", 1, primary=10.0, random=2.0), "subset": False},
            {**_row("bvh8", 2, primary=20.0, random=4.0), "subset": False},
            _row("embree3.medium.packet16", 1, "embree3", primary=16.0, random=3.5),
            _row("tinybvh.bvh8_cpu.hq", 1, "tinybvh", primary=12.0, random=4.0),
            _row("mitsuba", 2, "mitsuba", primary=24.0, random=5.0)]
    result = {"kinds": ["primary", "random"], "results": rows,
              "fastest_peer": bench.add_peer_ratios(rows, ["primary", "random"]),
              "ray_shares": {"primary": {"in_root_box": 0.5, "hit": 0.25},
                             "random": {"in_root_box": 1.0, "hit": 0.999}}}
    lines = bench._fastest_peer_table(result)
    cells = {tuple(line.split()[:2]): line for line in lines if line.startswith("bvh8")}
    assert "0.625 (embree3 medium packet16)" in cells[("bvh8", "1")]
    assert "0.500 (tinybvh bvh8_cpu hq)" in cells[("bvh8", "1")]
    assert "0.833 (mitsuba)" in cells[("bvh8", "2")] and "0.800 (mitsuba)" in cells[("bvh8", "2")]
    shares = [line for line in lines if line.startswith("% rays")]
    assert shares[0].split()[-2:] == ["50.0%", "100%"]
    assert shares[1].split()[-2:] == ["25.0%", "99.9%"]


def test_not_measured_rows(monkeypatch, no_embree3, no_tinybvh, tmp_path, capsys):
    """Every peer asked for but absent is a row saying why, in the table and the JSON."""
    monkeypatch.setattr(bench, "embree_status", lambda: (False, "embreex is not importable"))
    monkeypatch.setattr(bench, "mitsuba_status", lambda: (False, "mitsuba is not installed"))
    out = tmp_path / "n.json"
    assert main(["bench", *SMALL, "--structures", "bvh2.median", "--kinds", "primary",
                 "--compare", "embree,mitsuba,tinybvh", "--embree3-quality", "medium,high",
                 "--no-progress", "--json", str(out)]) == 0
    captured = capsys.readouterr()
    assert "continuing without tinybvh" in captured.err
    r = json.loads(out.read_text())
    labels = [n["label"] for n in r["not_measured"]]
    assert labels == ["embree (embreex)", "embree3 medium", "embree3 high", "mitsuba", "tinybvh"]
    why = {n["label"]: n["why"] for n in r["not_measured"]}
    assert "HITSCAN_TINYBVH_PEER=" in why["tinybvh"] and "no_such_tinybvh" in why["tinybvh"]
    for label in labels:
        assert not_measured_row(captured.out, label, why[label]), label
    assert [row["structure"] for row in r["results"]] == ["bvh2.median"]
    assert "fastest peer" not in captured.out  # no peer measured: no ratio table


def test_tinybvh_driver_not_built_says_why(monkeypatch, tmp_path):
    monkeypatch.delenv("HITSCAN_TINYBVH_PEER", raising=False)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(bench, "_source_tree", lambda: tmp_path)  # a tree without the header
    ok, why, _ = bench.tinybvh_status()
    assert not ok and "tinybvh's header is missing" in why
    assert "hitscan_tinybvh_peer not built" in why


def test_headline_table_from_bench_json(tmp_path):
    """tools/headline_table.py (the README's speed table) prints, per thread count, the default
    structure's MRays/s, the fastest peer's and their ratio, and each kind's ray shares."""
    result = bench.run_bench(hitscan.load("bunny"), structures=["bvh8", "bvh2.median"],
                             kinds=("primary", "random"), repeat=1, threads=(1,),
                             size=(32, 24), name="bunny")
    fastest = {"1": {"primary": {"peer": "embree3.high.packet16", "mrays": 2.0},
                     "random": {"peer": "tinybvh.bvh8_cpu.hq", "mrays": 4.0}}}
    result["fastest_peer"] = fastest
    path = tmp_path / "bunny.json"
    path.write_text(json.dumps(result))
    out = subprocess.run([sys.executable, str(REPO / "tools" / "headline_table.py"), str(path)],
                         check=True, capture_output=True, text=True).stdout
    lines = out.strip().splitlines()
    assert lines[0] == "| scene | row | threads | primary | random |"
    ours = next(r for r in result["results"] if r["structure"] == "bvh8")["mrays"]
    row = next(line for line in lines if "fastest peer" in line)
    assert f"= **{ours['primary'] / 2.0:.2f}** (Embree 3 high packet16)" in row
    assert f"= **{ours['random'] / 4.0:.2f}** (tinybvh bvh8 cpu hq)" in row
    shares = result["ray_shares"]["random"]
    assert f"{shares['in_root_box']:.0%} / {shares['hit']:.0%}" in out
