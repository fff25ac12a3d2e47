"""The cost model checked against the clock (issue 5): the time per ray each tree predicts
from its areas and counts, against the time and the work measured by `hitscan bench`.

Counts. The SAH gives, for a ray that crosses the root box B, the expected nodes visited and
triangles tested: a ray through B crosses a box A inside it with probability area(A)/area(B)
(Cazals and Sbert 1997); Scene.stats() holds these as predicted_nodes_per_ray and
predicted_triangles_per_ray. Per ray of a set they are multiplied by the share of the set's
rays that entered the root box, rays_in_root/rays. That share is counted, not predicted and
not fitted: the model is about the work inside the box, not about how a camera is aimed.

Time. Per kernel family (every bvh2.* shares one traversal kernel; bvh4, bvh8, kdtree.sah,
octree and naive each have their own; "bvh8+bvh2.sbvh" is bvh8), the time per ray at one thread
is fitted as t = c_ray + c_node x nodes + c_tri x triangles by non-negative least squares on
the MEASURED counts of all the family's points; the predicted time puts the predicted counts
into the same formula. The costs are fitted once on a machine and can be saved and reloaded
(save_costs, load_costs), with the machine they were fitted on.

    results = [run_bench(hitscan.load("bunny"), ["bvh2.binned", "bvh8"], threads=[1])]
    analysis = analyse(results)              # points, costs, correlations, notes
    print(format_report(analysis))

Where it fails: the model counts every ray as a whole line through the root box, coming
uniformly from outside and never stopping at a hit. Closest-hit rays skip the boxes beyond
their hit, occlusion rays stop at the first hit, and shadow, diffuse and random rays (and
primary rays from a camera inside a building) start inside the box; the correlations of the
counts show by how much per ray kind.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np

from .._core import HitscanError
from . import _fmt, _machine, _table
from ..render.rays import KINDS

#: The per-operation costs, in the order of the fit's columns, as stored (ns).
COST_KEYS = ("ray_ns", "node_ns", "triangle_ns")
#: Marks a costs file (save_costs) so that another JSON file is refused with a clear message.
COSTS_FORMAT = "hitscan-costs-1"
#: A median measured/predicted ratio outside this band gets a note.
RATIO_BAND = (0.8, 1.25)
#: Why each ray kind breaks the model's assumptions.
KIND_FAILURES = {
    "primary": "closest hit: the traversal skips the boxes beyond the nearest hit found (and "
               "from a camera inside the scene, the rays start inside the box)",
    "shadow": "occlusion: stops at the first hit; segments from a surface point to the light",
    "diffuse": "closest hit from surface points inside the scene, mostly hitting a nearby wall",
    "random": "origins inside the box: the lines of the model cross the whole box from outside",
}


def family(structure: str) -> str:
    """The traversal kernel a structure runs: "bvh2" for every bvh2.* (one kernel), else the
    name before any "+source" ("bvh8+bvh2.sbvh" is bvh8)."""
    name = structure.split("+", 1)[0]
    return "bvh2" if name.startswith("bvh2.") else name


def _number(x) -> float | None:
    """x as a finite float, or None (missing, NaN, infinite)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def scene_label(result: dict) -> str:
    """A bench result's scene name, with the eye when the camera was not the outside one
    ("default" in bench files written before the framing and inside cameras)."""
    name = result.get("scene") or "?"
    cam = result.get("camera") or {}
    if cam.get("viewpoint", "default") not in ("default", "outside") and cam.get("eye"):
        name += ", eye (" + ", ".join(f"{c:g}" for c in cam["eye"]) + ")"
    return name


def points(results) -> list[dict]:
    """One point per scene, structure and ray kind of the bench results (run_bench() dicts):
    measured time per ray at 1 thread (ns), measured mean nodes and triangles per ray (over all
    rays), and the predicted ones (SAH per-ray prediction x rays_in_root / rays). A point whose
    structure has no prediction (no tree) or no 1-thread timing has "modelled": False and a
    "why"; it is kept for the table only."""
    out = []
    for result in results:
        label = scene_label(result)
        timed = {r["structure"]: r for r in result["results"]
                 if r.get("peer") is None and r.get("threads") == 1}
        for structure, cost in (result.get("cost_per_ray") or {}).items():
            pred = cost.get("predicted") or {}
            pred_nodes = _number(pred.get("nodes_per_ray"))
            pred_tris = _number(pred.get("triangles_per_ray"))
            row = timed.get(structure)
            for kind in (k for k in KINDS if k in cost.get("measured", {})):
                m = cost["measured"][kind]
                rays = int(m["rays"])
                share = m["rays_in_root"] / rays if rays else 0.0
                seconds = (row or {}).get("seconds", {}).get(kind)
                timed_rays = (row or {}).get("rays", {}).get(kind)
                ns = 1e9 * seconds / timed_rays if seconds and timed_rays else None
                p = {"scene": label, "structure": structure, "family": family(structure),
                     "kind": kind, "rays": rays, "rays_in_root": int(m["rays_in_root"]),
                     "measured_ns": ns, "measured_nodes": float(m["nodes_visited"]),
                     "measured_triangles": float(m["triangles_tested"]),
                     "predicted_nodes": None if pred_nodes is None else share * pred_nodes,
                     "predicted_triangles": None if pred_tris is None else share * pred_tris,
                     "predicted_ns": None, "counted_ns": None, "modelled": True, "why": None}
                if pred_nodes is None or pred_tris is None:
                    p.update(modelled=False, why="no tree to predict from")
                elif ns is None:
                    p.update(modelled=False, why="no 1-thread timing")
                out.append(p)
    return out


def nnls(a, b) -> np.ndarray:
    """min |a x - b| subject to x >= 0, for a few columns: the optimum is the plain least
    squares solution on its set of non-zero columns, so every subset of columns is solved and
    the best non-negative solution kept. Near ties (columns proportional to each other, or
    one column enough) go to the fewest columns, then to the earliest ones."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    best, best_res = np.zeros(a.shape[1]), float(b @ b)
    tol = 1e-9 * best_res
    for size in range(1, a.shape[1] + 1):
        for cols in itertools.combinations(range(a.shape[1]), size):
            x_sub = np.linalg.lstsq(a[:, cols], b, rcond=None)[0]
            if np.any(x_sub < 0):
                continue
            x = np.zeros(a.shape[1])
            x[list(cols)] = x_sub
            r = a @ x - b
            res = float(r @ r)
            if res < best_res - tol:
                best, best_res = x, res
    return best


def fit_costs(pts) -> dict:
    """{family: {"ray_ns", "node_ns", "triangle_ns", "points", "rms_relative_error"}}: the
    costs fitted on the measured counts of each family's modelled points. Residuals are
    relative (each row divided by its measured time): times span orders of magnitude between
    ray kinds and scenes, and plain least squares would fit only the slowest points.
    rms_relative_error is the fit's own error, on measured counts."""
    by_family: dict[str, list[dict]] = {}
    for p in pts:
        if p["modelled"]:
            by_family.setdefault(p["family"], []).append(p)
    costs = {}
    for fam, group in sorted(by_family.items()):
        t = np.array([p["measured_ns"] for p in group])
        a = np.array([[1.0, p["measured_nodes"], p["measured_triangles"]] for p in group])
        x = nnls(a / t[:, None], np.ones(len(t)))
        err = (a @ x - t) / t
        costs[fam] = {**dict(zip(COST_KEYS, (float(c) for c in x))), "points": len(group),
                      "rms_relative_error": float(np.sqrt(np.mean(err ** 2)))}
    return costs


def _time(c: dict, nodes: float, triangles: float) -> float:
    return c["ray_ns"] + c["node_ns"] * nodes + c["triangle_ns"] * triangles


def predict(pts, costs: dict) -> list[dict]:
    """The points with "predicted_ns" = c_ray + c_node x predicted nodes + c_tri x predicted
    triangles, from their family's costs, and "counted_ns", the same on the measured counts
    (what the costs alone explain); a modelled point whose family has no costs gets modelled
    False."""
    out = []
    for p in pts:
        p = dict(p)
        c = costs.get(p["family"])
        if p["modelled"] and c is None:
            p.update(modelled=False, why=f"no fitted costs for {p['family']}")
        elif p["modelled"]:
            p["predicted_ns"] = _time(c, p["predicted_nodes"], p["predicted_triangles"])
            p["counted_ns"] = _time(c, p["measured_nodes"], p["measured_triangles"])
        out.append(p)
    return out


def _pearson(x, y) -> float | None:
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return None
    return float(np.corrcoef(x, y)[0, 1])


def _agreement(pairs) -> dict:
    """Pearson r of log values (positive pairs only) and of raw values, and the median of
    measured / predicted (pairs with predicted > 0)."""
    pairs = np.array([(p, m) for p, m in pairs if p is not None and m is not None], float)
    pairs = pairs.reshape(-1, 2)
    pos = pairs[(pairs[:, 0] > 0) & (pairs[:, 1] > 0)]
    ratio = pairs[pairs[:, 0] > 0]
    return {"points": len(pairs),
            "r_log": _pearson(np.log(pos[:, 0]), np.log(pos[:, 1])),
            "r": _pearson(pairs[:, 0], pairs[:, 1]),
            "median_ratio": float(np.median(ratio[:, 1] / ratio[:, 0])) if len(ratio) else None}


#: What is correlated: (predicted, measured) keys of a point. "counted" is the time the costs
#: give on the measured counts: its error is the costs', the rest is the counts'.
QUANTITIES = {"time": ("predicted_ns", "measured_ns"), "counted": ("counted_ns", "measured_ns"),
              "nodes": ("predicted_nodes", "measured_nodes"),
              "triangles": ("predicted_triangles", "measured_triangles")}


def correlations(pts) -> dict:
    """{kind or "all": {"time" | "counted" | "nodes" | "triangles": {"points", "r_log", "r",
    "median_ratio"}}} over the modelled points (every structure and scene): Pearson r of the
    logs and of the values, predicted against measured, and the median of measured/predicted."""
    pts = [p for p in pts if p["modelled"]]
    groups = {k: [p for p in pts if p["kind"] == k] for k in KINDS}
    groups = {k: g for k, g in groups.items() if g}
    groups["all"] = pts
    return {k: {q: _agreement((p[pred], p[meas]) for p in g)
                for q, (pred, meas) in QUANTITIES.items()}
            for k, g in groups.items()}


def _rms_relative(pairs) -> float | None:
    """rms of (predicted - measured) / measured over the pairs with both."""
    err = [(p - m) / m for p, m in pairs if p is not None and m]
    return float(np.sqrt(np.mean(np.square(err)))) if err else None


#: How the out-of-sample check holds points out: by scene, then by ray kind.
HOLDOUTS = ("scene", "kind")


def out_of_sample(pts, by: str) -> dict | None:
    """The model scored on points it was not fitted on: for each value of `by` ("scene" or
    "kind"), the costs are fitted on the modelled points of the other values and predict this
    one's (leave one out). Returns {"by", "groups", "points", "in_sample", "out_of_sample"},
    each sample {"time": _agreement, "rms_relative_error"} over the same points (those whose
    family the other groups also measured), in-sample with the costs fitted on every point;
    None with fewer than two groups."""
    pts = [p for p in pts if p["modelled"]]
    groups = list(dict.fromkeys(p[by] for p in pts))
    if len(groups) < 2:
        return None
    everything = fit_costs(pts)
    pairs_in, pairs_out = [], []
    for g in groups:
        costs = fit_costs([p for p in pts if p[by] != g])
        for p in (p for p in pts if p[by] == g and p["family"] in costs):
            pairs_in.append((_time(everything[p["family"]], p["predicted_nodes"],
                                   p["predicted_triangles"]), p["measured_ns"]))
            pairs_out.append((_time(costs[p["family"]], p["predicted_nodes"],
                                    p["predicted_triangles"]), p["measured_ns"]))

    def score(pairs):
        return {"time": _agreement(pairs), "rms_relative_error": _rms_relative(pairs)}

    return {"by": by, "groups": groups, "points": len(pairs_out),
            "in_sample": score(pairs_in), "out_of_sample": score(pairs_out)}


def save_costs(path, costs: dict, fitted_on=()) -> None:
    """Write fitted costs as JSON, with this machine's description and the scenes fitted on."""
    with open(path, "w") as f:
        json.dump({"format": COSTS_FORMAT, "units": "ns", "machine": _machine(),
                   "fitted_on": list(fitted_on), "families": costs}, f, indent=2)


def load_costs(path) -> tuple[dict, dict]:
    """(costs, the file's whole content) from a save_costs() file; HitscanError naming the
    file and what is wrong."""
    where = f"costs file {str(path)!r}"
    data = _read_json(path, where)
    fams = data.get("families") if isinstance(data, dict) else None
    if not isinstance(data, dict) or data.get("format") != COSTS_FORMAT or not isinstance(
            fams, dict):
        raise HitscanError(f"{where}: not a costs file (expected a JSON object with format "
                           f"{COSTS_FORMAT!r} and families, as written by --save-costs)")
    for fam, c in fams.items():
        vals = [c.get(k) if isinstance(c, dict) else None for k in COST_KEYS]
        if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in vals):
            raise HitscanError(f"{where}: family {fam!r}: expected {', '.join(COST_KEYS)} as "
                               f"numbers >= 0, got {c!r}")
    return fams, data


def _read_json(path, where: str):
    try:
        with open(path) as f:
            return json.load(f)
    except OSError as exc:
        raise HitscanError(f"{where}: cannot read it: {exc.strerror or exc}") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise HitscanError(f"{where}: not JSON ({exc})") from None


def read_bench(path) -> list[dict]:
    """The bench results in a JSON file: one `hitscan bench --json` result, or the "bench"
    list of a `hitscan plot cost --json` file. HitscanError naming the file when it is
    neither."""
    where = f"bench file {str(path)!r}"
    data = _read_json(path, where)
    results = data.get("bench") if isinstance(data, dict) and "bench" in data else [data]
    ok = isinstance(results, list) and results and all(
        isinstance(r, dict) and isinstance(r.get("results"), list)
        and isinstance(r.get("cost_per_ray"), dict) for r in results)
    if not ok:
        raise HitscanError(f"{where}: no bench results in it (expected the JSON of hitscan "
                           "bench --json, with results and cost_per_ray)")
    if not any(r.get("threads") == 1 for res in results for r in res["results"]):
        raise HitscanError(f"{where}: no 1-thread timings (the cost model needs hitscan bench "
                           "--threads 1)")
    return results


def _machine_note(saved: dict) -> str | None:
    here, there = _machine(), saved.get("machine") or {}
    keys = ("platform", "processor", "cpu_count")
    if all(here.get(k) == there.get(k) for k in keys):
        return None
    return ("the costs were fitted on another machine (" + ", ".join(
        f"{there.get(k)}" for k in keys) + "); this one is " + ", ".join(
        f"{here.get(k)}" for k in keys))


def analyse(results, costs: dict | None = None, costs_file: dict | None = None,
            structures=None, kinds=None) -> dict:
    """The whole check, JSON-ready: points (with predicted_ns), the costs (fitted on these
    results unless given), correlations over all scenes and per scene, and notes.
    structures, kinds: keep only those points. costs_file: load_costs()'s second value, to
    note where given costs come from."""
    pts = [p for p in points(results)
           if (structures is None or p["structure"] in structures)
           and (kinds is None or p["kind"] in kinds)]
    if not pts:
        raise HitscanError("cost model: no points (no structure and ray kind measured among "
                           "those asked for)")
    fitted = costs is None
    costs = fit_costs(pts) if fitted else costs
    pts = predict(pts, costs)
    scenes = list(dict.fromkeys(p["scene"] for p in pts))
    notes = []
    for (s, why) in dict.fromkeys((p["structure"], p["why"]) for p in pts if not p["modelled"]):
        notes.append(f"{s}: {why}: measured only, left out of the fit, plot and correlations")
    if not fitted and costs_file:
        note = _machine_note(costs_file)
        if note:
            notes.append(note)
    corr = correlations(pts)

    def off(*ratios):
        return any(r is not None and not RATIO_BAND[0] <= r <= RATIO_BAND[1] for r in ratios)

    for k, c in corr.items():
        if k == "all":
            continue
        n, t = c["nodes"]["median_ratio"], c["triangles"]["median_ratio"]
        if off(n, t):
            notes.append(f"{k}: measured/predicted nodes x{n:.2f}, triangles x{t:.2f} (median): "
                         + KIND_FAILURES[k])
        counted = c["counted"]["median_ratio"]
        if off(counted):
            notes.append(f"{k}: measured time / (costs x measured counts) x{counted:.2f} "
                         "(median): the cost of a node or a triangle depends on the rays "
                         "(coherent ones find the nodes in cache and share packets, incoherent "
                         "ones miss), which one cost per operation cannot say")
    runs = [{"scene": scene_label(r), "triangles": r.get("triangles"), "size": r.get("size"),
             "repeat": r.get("repeat"), "rays": r.get("rays")} for r in results]
    return {"scenes": scenes, "runs": runs, "machine": _machine(),
            "costs": costs, "costs_source": "fitted" if fitted else "given",
            "costs_machine": None if fitted else (costs_file or {}).get("machine"),
            "points": pts, "correlations": corr,
            "out_of_sample": {by: out_of_sample(pts, by) for by in HOLDOUTS} if fitted else {},
            "correlations_by_scene": {s: correlations([p for p in pts if p["scene"] == s])
                                      for s in scenes},
            "notes": notes}


def _pair(measured, predicted) -> str:
    return f"{_fmt(measured)} / {_fmt(predicted)}"


def _stat(x) -> str:
    return "-" if x is None else f"{x:.3f}"


def _holdout_lines(held: dict) -> list[str]:
    """The out-of-sample table of format_report: in-sample and leave-one-out side by side."""
    rows = []
    for by, h in held.items():
        if h is None:
            continue
        i, o = h["in_sample"], h["out_of_sample"]
        rows.append([f"one {by} left out ({len(h['groups'])})", str(h["points"]),
                     _stat(i["time"]["r_log"]), _stat(o["time"]["r_log"]),
                     _stat(i["time"]["median_ratio"]), _stat(o["time"]["median_ratio"]),
                     _stat(i["rms_relative_error"]), _stat(o["rms_relative_error"])])
    if not rows:
        return []
    return ["", "predicted time, in sample (costs fitted on every point) and out of sample "
            "(costs fitted without the scene or ray kind predicted), on the same points; "
            "rms error: of (predicted - measured) / measured"] + _table(
        ["held out", "points", "r(log) in", "r(log) out", "median in", "median out",
         "rms error in", "rms error out"], rows)


def format_report(analysis: dict, costs_path=None) -> str:
    """analyse()'s result as plain-text tables."""
    lines = ["cost model against the clock: time per ray at 1 thread, predicted from the tree "
             "(SAH counts x the share of rays entering the root box; per-operation costs per "
             "kernel family) against measured",
             f"scenes: {', '.join(analysis['scenes'])}",
             "machine: {cores_usable} cores usable ({cpu_count} CPUs), {platform}; hitscan "
             "{hitscan}".format(**analysis["machine"]), ""]
    source = ("fitted on these points: non-negative least squares on the measured counts, "
              "relative residuals" if analysis["costs_source"] == "fitted"
              else f"loaded from {costs_path or 'a file'}")
    lines.append(f"costs per operation, ns ({source}); fit error: rms of (fit - measured) / "
                 "measured with the measured counts")
    body = [[fam, str(c.get("points", "-")), *(_fmt(c[k]) for k in COST_KEYS),
             _stat(c.get("rms_relative_error"))] for fam, c in analysis["costs"].items()]
    lines += _table(["family", "points", "per ray", "per node", "per triangle", "fit error"],
                    body)
    runs = {r["scene"]: r for r in analysis.get("runs", [])}
    for scene in analysis["scenes"]:
        run = runs.get(scene) or {}
        about = (f": {run['triangles']:,} triangles, {run['size'][0]}x{run['size'][1]} camera, "
                 f"median of {run['repeat']} run(s)" if run.get("size") else "")
        lines += ["", f"{scene}{about}; measured / predicted per ray; in root: share of the rays "
                  "that entered the root box (counted); ns from counts: the costs x the "
                  "measured counts"]
        body = []
        for p in (p for p in analysis["points"] if p["scene"] == scene):
            ratio = (p["measured_ns"] / p["predicted_ns"]
                     if p["modelled"] and p["predicted_ns"] else None)
            body.append([p["structure"], p["kind"],
                         f"{100 * p['rays_in_root'] / max(p['rays'], 1):.0f}%",
                         _pair(p["measured_nodes"], p["predicted_nodes"]),
                         _pair(p["measured_triangles"], p["predicted_triangles"]),
                         _pair(p["measured_ns"], p["predicted_ns"]),
                         _fmt(ratio) if p["modelled"] else "(measured only)",
                         _fmt(p["counted_ns"])])
        lines += _table(["structure", "kind", "in root", "nodes", "triangles", "ns", "ratio",
                         "ns from counts"], body)
    lines += ["", "predicted against measured, over every structure and scene: Pearson r of "
              "the logs, r of the values, median of measured / predicted; counted: the time "
              "from the measured counts (the costs' own error)"]
    head = ["kind", "points"]
    for q in QUANTITIES:
        head += [f"{q} r(log)", "r", "median"]

    def corr_rows(corr):
        return [[k, str(c["time"]["points"]),
                 *(s for q in QUANTITIES for s in (_stat(c[q]["r_log"]), _stat(c[q]["r"]),
                                                   _stat(c[q]["median_ratio"])))]
                for k, c in corr.items()]

    lines += _table(head, corr_rows(analysis["correlations"]))
    if len(analysis["scenes"]) > 1:
        lines += ["", "per scene, all ray kinds"]
        lines += _table(["scene", "points", *head[2:]],
                        [row for s, c in analysis["correlations_by_scene"].items()
                         for row in corr_rows({s: c["all"]})])
    lines += _holdout_lines(analysis.get("out_of_sample") or {})
    lines += ["", "the model assumes whole lines through the root box, uniform from outside, "
              "never stopping at a hit"]
    lines += [f"note: {n}" for n in analysis["notes"]]
    return "\n".join(lines)
