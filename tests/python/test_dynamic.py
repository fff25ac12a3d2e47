"""Scene.update: moved vertices, refitted or rebuilt trees, answers as a fresh build's."""

import numpy as np
import pytest

import hitscan

trimesh = pytest.importorskip("trimesh")


def rays_through(mesh, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds
    o = lo + rng.random((n, 3)) * (hi - lo)
    d = rng.normal(size=(n, 3))
    return o, d / np.linalg.norm(d, axis=1, keepdims=True)


def wave(v, phase, amplitude=0.05):
    out = v.copy()
    out[:, 0] += amplitude * np.sin(7 * v[:, 1] + phase)
    out[:, 1] += amplitude * np.cos(5 * v[:, 2] + 2 * phase)
    out[:, 2] += amplitude * np.sin(6 * v[:, 0] - phase)
    return out


def soup(n=800, seed=2):
    rng = np.random.default_rng(seed)
    centres = rng.random((n, 1, 3))
    v = (centres + (rng.random((n, 3, 3)) - 0.5) * 0.1).reshape(-1, 3)
    return v, np.arange(3 * n).reshape(n, 3)


def explode(v, f, factor):
    centroids = v[f].mean(axis=1)
    out = v.copy()
    out[f.reshape(-1)] += np.repeat((centroids - v.mean(axis=0)) * factor, 3, axis=0)
    return out


@pytest.mark.parametrize("structure", hitscan.structures())
def test_every_structure_answers_as_a_fresh_build(structure):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    sv, sf = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    pv, pf = soup()
    for v0, f, frames in ((sv, sf, [wave(sv, 0.4), wave(sv, 1.3, 0.3)]),
                          (pv, pf, [explode(pv, pf, 0.5), explode(pv, pf, 3.0)])):
        scene = hitscan.build(v0, f, structure=structure)
        for v in frames:
            report = scene.update(v, rebuild="never")
            refits = structure.startswith("bvh")
            assert report["refitted"] == refits and report["rebuilt"] == (not refits)
            np.testing.assert_array_equal(scene.mesh.vertices, v)
            fresh = hitscan.build(v, f, structure="naive")
            o, d = rays_through(scene.mesh, 1000, 5)
            a, b = scene.intersect(o, d), fresh.intersect(o, d)
            np.testing.assert_array_equal(a.t, b.t)
            np.testing.assert_array_equal(a.hit, b.hit)
            np.testing.assert_array_equal(scene.occluded(o, d), b.hit)
        assert scene.stats()["refits"] == (len(frames) if refits else 0)


def test_policies_and_what_stats_say():
    v, f = soup(3000, 4)
    scene = hitscan.build(v, f)
    built = scene.stats()["sah_cost"]
    assert scene.stats()["sah_growth"] == 1 and scene.stats()["refits"] == 0
    r = scene.update(wave(v, 0.1, 0.001))  # barely moved: refitted, kept
    assert r["refitted"] and not r["rebuilt"] and r["sah_growth"] < 1.5
    assert r["build_sah_cost"] == built and r["seconds"] > 0
    r = scene.update(explode(v, f, 4.0))   # flown apart: refitted, degraded, rebuilt
    assert r["refitted"] and r["rebuilt"] and r["refit_sah_growth"] > 1.5
    assert r["sah_growth"] == 1 and r["sah_cost"] == r["build_sah_cost"]
    assert scene.stats()["refits"] == 0
    r = scene.update(explode(v, f, 8.0), rebuild="never")
    assert not r["rebuilt"] and r["sah_growth"] > 1.5
    assert scene.stats()["sah_growth"] == r["sah_growth"]
    r = scene.update(v, rebuild="always")
    assert r["rebuilt"] and not r["refitted"] and r["refit_sah_cost"] is None
    r = scene.update(explode(v, f, 4.0), max_sah_growth=1e9)
    assert r["refitted"] and not r["rebuilt"]


def test_bad_updates_leave_the_scene_as_it_was():
    v, f = soup(300, 7)
    scene = hitscan.build(v, f)
    o, d = rays_through(scene.mesh, 300, 1)
    before = scene.intersect(o, d).t
    bad_nan = v.copy()
    bad_nan[5, 1] = np.nan
    for bad, kwargs, match in ((v[:-1], {}, "rows"), (bad_nan, {}, "NaN|finite"),
                               (v, {"rebuild": "sometimes"}, "rebuild"),
                               (v, {"max_sah_growth": 0.5}, "max_sah_growth"),
                               (v, {"max_sah_growth": True}, "max_sah_growth")):
        with pytest.raises(hitscan.HitscanError, match=match):
            scene.update(bad, **kwargs)
    np.testing.assert_array_equal(scene.intersect(o, d).t, before)
    np.testing.assert_array_equal(scene.mesh.vertices, v)
    assert scene.stats()["refits"] == 0


def test_queries_of_every_kind_follow_the_vertices():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    scene = hitscan.build(v, f)
    assert scene.distance([[0.0, 0.0, 0.0]])[0] == pytest.approx(0.99, abs=0.02)
    assert scene.contains([[0.0, 0.0, 0.0]])[0]
    scene.update(v + [10.0, 0.0, 0.0])
    assert scene.distance([[0.0, 0.0, 0.0]])[0] == pytest.approx(9.0, abs=0.02)
    assert not scene.contains([[0.0, 0.0, 0.0]])[0]
    assert scene.contains([[10.0, 0.0, 0.0]])[0]
    hits = scene.intersect([[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]])
    assert hits.points()[0, 0] == pytest.approx(9.0, abs=0.02)
    boxes = scene.node_boxes()
    assert boxes.lower[0, 0] == pytest.approx(9.0, abs=1e-3)


def test_far_meshes_keep_their_shift():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    v = np.asarray(sphere.vertices) + [5e5, -3e5, 2e5]
    scene = hitscan.build(v, sphere.faces)
    shift = scene.mesh.shift.copy()
    assert shift.any()
    scene.update(v + [0.5, 0.0, 0.0])
    np.testing.assert_array_equal(scene.mesh.shift, shift)
    o = np.array([[5e5 + 0.5, -3e5, 2e5]])
    hits = scene.intersect(o, [[1.0, 0.0, 0.0]])
    assert hits.points()[0, 0] == pytest.approx(5e5 + 0.5 + 0.99, abs=0.02)


def test_dynamic_bench_and_its_plot(tmp_path):
    import json

    from hitscan.bench.dynamic import format_dynamic, run_dynamic_bench, summary
    from hitscan.cli import main
    pytest.importorskip("matplotlib")
    result = run_dynamic_bench(trimesh.creation.icosphere(subdivisions=2), frames=4, rays=500,
                               repeat=1, name="icosphere")
    rows = {(s["animation"], s["policy"]): s for s in summary(result)}
    assert len(rows) == 6
    assert rows[("wave", "always")]["rebuilds"] == 4 and rows[("wave", "never")]["rebuilds"] == 0
    # Flown apart, the refit alone degrades; the policy rebuilds and stays near 1.
    assert rows[("explode", "never")]["final_sah_growth"] > 10
    assert rows[("explode", "auto")]["worst_sah_growth"] <= 1.5
    assert "explode" in format_dynamic(result)
    path = tmp_path / "dynamic.json"
    path.write_text(json.dumps(result))
    png = tmp_path / "dynamic.png"
    assert main(["plot", "dynamic", str(path), "-o", str(png)]) == 0
    assert png.stat().st_size > 10_000
    (tmp_path / "bad.json").write_text("{}")
    assert main(["plot", "dynamic", str(tmp_path / "bad.json")]) == 2
