"""The cost model (hitscan.bench.cost_model) and `hitscan plot cost`: the non-negative fit, the
prediction from the tree's counts, structures without a prediction, the figure and the files."""

import json

import numpy as np
import pytest
from PIL import Image

from hitscan.bench import cost_model
from hitscan.cli import main

SMALL = ["--size", "32x24", "--repeat", "1", "--no-progress"]


def fake_result(costs, predictions, scene="fake.ply", share=0.5, seed=0):
    """A bench result whose 1-thread times follow costs[family] exactly on its counted work.
    predictions: {structure: (nodes, triangles) per ray through the root box, or None}."""
    rng = np.random.default_rng(seed)
    rows, cost = [], {}
    for s, pred in predictions.items():
        c = costs.get(cost_model.family(s), (0.0, 0.0, 0.0))
        row = {"structure": s, "threads": 1, "rays": {}, "seconds": {}}
        measured = {}
        for k in ("primary", "shadow", "diffuse", "random"):
            nodes, tris = rng.uniform(2, 60), rng.uniform(0.5, 20)
            rays = 1000
            row["rays"][k] = rays
            row["seconds"][k] = rays * 1e-9 * (c[0] + c[1] * nodes + c[2] * tris)
            measured[k] = {"rays": rays, "nodes_visited": nodes, "boxes_tested": 2 * nodes,
                           "triangles_tested": tris, "rays_in_root": int(share * rays),
                           "in_root": {}}
        rows.append(row)
        cost[s] = {"subset": False, "measured": measured,
                   "predicted": {"nodes_per_ray": None if pred is None else pred[0],
                                 "triangles_per_ray": None if pred is None else pred[1]}}
    return {"scene": scene, "camera": {"viewpoint": "default"}, "results": rows,
            "cost_per_ray": cost}


def kkt_ok(a, b, x, tol=1e-8):
    """x is the non-negative least squares optimum: zero gradient on the positive entries,
    a gradient pointing into the constraint on the zero ones."""
    g = a.T @ (a @ x - b)
    scale = np.abs(a.T @ b).max()
    return bool(np.all(x >= 0) and np.all(np.abs(g[x > 0]) <= tol * scale)
                and np.all(g[x == 0] >= -tol * scale))


def test_nnls_recovers_known_coefficients(rng):
    a = np.column_stack([np.ones(40), rng.uniform(1, 50, 40), rng.uniform(0, 10, 40)])
    truth = np.array([7.0, 20.0, 3.5])
    assert np.allclose(cost_model.nnls(a, a @ truth), truth, rtol=1e-10)
    noisy = a @ truth * (1 + 0.01 * rng.standard_normal(40))
    plain = np.linalg.lstsq(a, noisy, rcond=None)[0]
    assert plain.min() > 0  # then the constraint is idle: the same solution
    assert np.allclose(cost_model.nnls(a, noisy), plain, rtol=1e-10)


def test_nnls_stays_non_negative(rng):
    a = np.column_stack([np.ones(30), rng.uniform(1, 50, 30), rng.uniform(0, 10, 30)])
    b = a @ np.array([40.0, 2.0, -3.0]) + rng.standard_normal(30)
    assert np.linalg.lstsq(a, b, rcond=None)[0].min() < 0  # the plain fit goes negative
    x = cost_model.nnls(a, b)
    assert x.min() >= 0 and x[2] == 0
    assert kkt_ok(a, b, x)
    # Proportional columns: one of them takes the whole weight (fewest columns).
    a2 = np.column_stack([np.ones(10), np.zeros(10), np.full(10, 5.0)])
    x2 = cost_model.nnls(a2, np.full(10, 50.0))
    assert np.count_nonzero(x2) == 1 and np.allclose(a2 @ x2, 50.0)


def test_fit_costs_from_bench_points():
    truth = {"bvh2": (5.0, 12.0, 4.0), "bvh8": (30.0, 25.0, 2.0)}
    pts = cost_model.points([
        fake_result(truth, {"bvh2.binned": (30, 5), "bvh2.sbvh": (25, 4), "bvh8": (10, 8)}),
        fake_result(truth, {"bvh2.median": (40, 9), "bvh8+bvh2.sbvh": (9, 7)}, "b.ply", seed=1)])
    costs = cost_model.fit_costs(pts)
    assert set(costs) == {"bvh2", "bvh8"}
    assert costs["bvh2"]["points"] == 12 and costs["bvh8"]["points"] == 8
    for fam, c in truth.items():
        assert np.allclose([costs[fam][k] for k in cost_model.COST_KEYS], c, rtol=1e-8), fam
        assert costs[fam]["rms_relative_error"] < 1e-9


def test_prediction_is_costs_times_predicted_counts():
    result = fake_result({"bvh4": (3.0, 10.0, 2.0)}, {"bvh4": (20.0, 6.0)}, share=0.25)
    costs = {"bvh4": {"ray_ns": 1.0, "node_ns": 2.0, "triangle_ns": 3.0}}
    pts = cost_model.predict(cost_model.points([result]), costs)
    assert len(pts) == 4
    for p in pts:
        # The prediction per ray of the set: the share entering the root x the tree's figure.
        assert p["predicted_nodes"] == pytest.approx(0.25 * 20.0)
        assert p["predicted_triangles"] == pytest.approx(0.25 * 6.0)
        assert p["predicted_ns"] == pytest.approx(1.0 + 2.0 * 5.0 + 3.0 * 1.5)
        assert p["measured_ns"] == pytest.approx(3.0 + 10.0 * p["measured_nodes"]
                                                 + 2.0 * p["measured_triangles"])
    a = cost_model.analyse([result], costs)
    assert a["costs_source"] == "given" and a["costs"] is costs


@pytest.mark.parametrize("missing", [None, float("nan")])
def test_structures_without_prediction_are_left_out(missing):
    truth = {"bvh2": (5.0, 12.0, 4.0), "dacrt": (1.0, 1.0, 1.0)}
    result = fake_result(truth, {"bvh2.binned": (30, 5), "bvh2.sweep": (28, 5), "dacrt": None})
    result["cost_per_ray"]["dacrt"]["predicted"]["nodes_per_ray"] = missing
    a = cost_model.analyse([result])
    dacrt = [p for p in a["points"] if p["structure"] == "dacrt"]
    assert len(dacrt) == 4 and not any(p["modelled"] for p in dacrt)
    assert all(p["predicted_ns"] is None and p["measured_ns"] > 0 for p in dacrt)
    assert set(a["costs"]) == {"bvh2"}  # not fitted
    assert a["correlations"]["all"]["time"]["points"] == 8  # not correlated
    assert any(n.startswith("dacrt: no tree to predict from") for n in a["notes"])
    text = cost_model.format_report(a)
    assert "(measured only)" in text
    assert text.count("(measured only)") == 4


def test_correlations_of_a_perfect_model():
    truth = {"bvh2": (5.0, 12.0, 4.0), "octree": (8.0, 9.0, 6.0)}
    pts = cost_model.points([fake_result(truth, {"bvh2.binned": (1, 1), "octree": (1, 1)})])
    for p in pts:  # counts predicted exactly: with exact costs, so is the time
        p["predicted_nodes"] = p["measured_nodes"]
        p["predicted_triangles"] = p["measured_triangles"]
    pts = cost_model.predict(pts, cost_model.fit_costs(pts))
    c = cost_model.correlations(pts)
    assert set(c) == {"primary", "shadow", "diffuse", "random", "all"}
    for q in ("time", "nodes", "triangles"):
        assert c["all"][q]["r_log"] == pytest.approx(1.0)
        assert c["all"][q]["median_ratio"] == pytest.approx(1.0)
    assert c["primary"]["time"]["points"] == 2 and c["primary"]["time"]["r"] is None  # < 3



def test_out_of_sample_uses_costs_fitted_without_the_group_it_predicts():
    """Two scenes whose machines differ (costs x1 and x3): in sample, one fit spans both and
    errs on each; leaving a scene out, its points get the other scene's costs: 3x off (or 1/3),
    which the out-of-sample error must show."""
    base = (5.0, 12.0, 4.0)
    preds = {"bvh2.binned": (30, 5), "bvh2.sweep": (28, 6), "bvh2.median": (40, 9)}
    a_res = fake_result({"bvh2": base}, preds, "a.ply", seed=1)
    b_res = fake_result({"bvh2": tuple(3 * c for c in base)}, preds, "b.ply", seed=2)
    pts = cost_model.points([a_res, b_res])
    for p in pts:  # exact counts: the only error left is the costs'
        p["predicted_nodes"], p["predicted_triangles"] = p["measured_nodes"], p["measured_triangles"]
    held = cost_model.out_of_sample(pts, "scene")
    assert held["groups"] == ["a.ply", "b.ply"] and held["points"] == 24
    # Out of sample: a's points predicted 3x too high (error 2), b's 3x too low (error 2/3).
    assert held["out_of_sample"]["rms_relative_error"] == pytest.approx(
        np.sqrt((2.0 ** 2 + (2 / 3) ** 2) / 2), rel=1e-6)
    assert held["in_sample"]["rms_relative_error"] < held["out_of_sample"]["rms_relative_error"]
    # Held out by ray kind, the costs are the same for every kind of one scene: a fit on the
    # other kinds of both scenes is the in-sample fit, so both errors agree.
    by_kind = cost_model.out_of_sample(pts, "kind")
    assert by_kind["out_of_sample"]["rms_relative_error"] == pytest.approx(
        by_kind["in_sample"]["rms_relative_error"], rel=0.2)
    assert cost_model.out_of_sample([p for p in pts if p["scene"] == "a.ply"], "scene") is None
    text = cost_model.format_report(cost_model.analyse([a_res, b_res]))
    assert "one scene left out (2)" in text and "one kind left out (4)" in text


def test_family():
    assert cost_model.family("bvh2.sbvh") == "bvh2"
    assert cost_model.family("bvh2.optimized+bvh2.sbvh") == "bvh2"
    assert cost_model.family("bvh8+bvh2.sbvh") == "bvh8"
    assert cost_model.family("kdtree.sah") == "kdtree.sah"


def read_png(path):
    with Image.open(path) as im:
        assert im.format == "PNG"
        return im.size


def test_plot_cost_cli_and_costs_round_trip(tmp_path, capsys):
    png, js, costs = tmp_path / "cost.png", tmp_path / "cost.json", tmp_path / "costs.json"
    assert main(["plot", "cost", "bunny", *SMALL, "--structures", "bvh2.binned,bvh8",
                 "-o", str(png), "--json", str(js), "--save-costs", str(costs)]) == 0
    out = capsys.readouterr().out
    assert "r(log)" in out and "costs per operation" in out and f"wrote {png}" in out
    w, h = read_png(png)
    assert w > 400 and h > 300
    saved = json.loads(costs.read_text())
    assert saved["format"] == cost_model.COSTS_FORMAT and set(saved["families"]) == {"bvh2",
                                                                                    "bvh8"}
    assert saved["machine"]["cpu_count"] >= 1 and saved["fitted_on"] == ["bunny"]
    first = json.loads(js.read_text())
    assert len(first["points"]) == 8 and len(first["bench"]) == 1
    assert first["correlations"]["all"]["time"]["points"] == 8

    # The same bench read back, with the saved costs instead of a fit: the same predictions.
    again = tmp_path / "again.json"
    assert main(["plot", "cost", "--bench", str(js), "--costs", str(costs), "-o",
                 str(tmp_path / "again.png"), "--json", str(again)]) == 0
    assert f"loaded from {costs}" in capsys.readouterr().out
    second = json.loads(again.read_text())
    assert second["costs_source"] == "given"
    assert [p["predicted_ns"] for p in second["points"]] == pytest.approx(
        [p["predicted_ns"] for p in first["points"]])
    assert second["costs"] == first["costs"]


def test_plot_cost_filters_bench_files(tmp_path, capsys):
    js = tmp_path / "b.json"
    js.write_text(json.dumps(fake_result({"bvh2": (5.0, 12.0, 4.0), "bvh4": (9.0, 20.0, 3.0)},
                                         {"bvh2.binned": (30, 5), "bvh2.sweep": (28, 6),
                                          "bvh4": (12, 7)})))
    out = tmp_path / "f.json"
    assert main(["plot", "cost", "--bench", str(js), "--structures", "bvh2.binned,bvh2.sweep",
                 "--kinds", "primary,random", "-o", str(tmp_path / "f.png"), "--json",
                 str(out)]) == 0
    r = json.loads(out.read_text())
    assert {(p["structure"], p["kind"]) for p in r["points"]} == {
        (s, k) for s in ("bvh2.binned", "bvh2.sweep") for k in ("primary", "random")}
    capsys.readouterr()


BAD = [
    (lambda d: ["--bench", str(d / "missing.json")], "cannot read it"),
    (lambda d: ["--bench", str(d / "garbage.json")], "not JSON"),
    (lambda d: ["--bench", str(d / "other.json")], "no bench results"),
    (lambda d: ["--bench", str(d / "multi.json")], "no 1-thread timings"),
    (lambda d: ["--bench", str(d / "ok.json"), "--costs", str(d / "other.json")],
     "not a costs file"),
    (lambda d: ["--bench", str(d / "ok.json"), "--costs", str(d / "negative.json")],
     "numbers >= 0"),
    (lambda d: [], "at least one SCENE or --bench"),
    (lambda d: ["bunny", "--structures", "nope"], "unknown structure 'nope'"),
    (lambda d: ["bunny", "--kinds", "sideways"], "unknown ray kind 'sideways'"),
    (lambda d: ["bunny", "--camera", "inside"], "no inside viewpoint"),
    (lambda d: ["bunny", "--size", "32"], "WIDTHxHEIGHT"),
]


@pytest.mark.parametrize("args,message", BAD)
def test_plot_cost_errors(args, message, tmp_path, capsys):
    (tmp_path / "garbage.json").write_text("{not json")
    (tmp_path / "other.json").write_text(json.dumps({"hello": 1}))
    multi = fake_result({"bvh2": (1.0, 1.0, 1.0)}, {"bvh2.binned": (3, 1)})
    multi["results"][0]["threads"] = 2
    (tmp_path / "multi.json").write_text(json.dumps(multi))
    (tmp_path / "ok.json").write_text(json.dumps(
        fake_result({"bvh2": (1.0, 1.0, 1.0)}, {"bvh2.binned": (3, 1)})))
    (tmp_path / "negative.json").write_text(json.dumps(
        {"format": cost_model.COSTS_FORMAT, "families": {"bvh2": {
            "ray_ns": 1.0, "node_ns": -2.0, "triangle_ns": 1.0}}}))
    png = tmp_path / "never.png"
    assert main(["plot", "cost", *args(tmp_path), "-o", str(png)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hitscan: error: ") and len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not png.exists()


def test_plot_needs_a_figure(capsys):
    assert main(["plot"]) == 2
    assert "required" in capsys.readouterr().err
    assert main(["plot", "cost", "--help"]) == 0
    assert "usage: hitscan plot cost" in capsys.readouterr().out
