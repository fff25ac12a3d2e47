"""Timing harness: build time and MRays/s per structure and ray kind, agreement with naive,
and Embree 4 (embreex) measured side by side in the same run (docs/benchmarks.md); next to
them each tree's SAH cost and EPO, and the work per ray it predicts against the work counted
(nodes visited, triangles tested) in one extra, untimed run of each ray kind.

    result = run_bench(hitscan.load("bunny"), compare_embree=True)
    print(format_tables(result))

Speed claims are ratios within one run: the machines are shared and drift between runs.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time

import numpy as np

from . import __version__
from ._core import HitscanError
from .api import Hits, build, structures as registered_structures
from .camera import make_camera
from .rays import KINDS, make_rays
from .stats import build_kwargs, costs_text, quality

#: naive is timed on at most this many ray-triangle pairs per ray kind, to keep runs short.
NAIVE_PAIRS = 1e8
#: Rays per kind compared against naive (a fixed strided subset).
AGREE_RAYS = 1000
#: Relative tolerance on t for two hits to count as the same.
T_RTOL = 1e-4
#: Default structures leave naive out above this many triangles (it is O(rays x triangles)).
NAIVE_MAX_TRIANGLES = 100_000

EMBREE = "embree"


def default_structures(mesh) -> list[str]:
    """Every registered structure, without naive on meshes over NAIVE_MAX_TRIANGLES."""
    names = registered_structures()
    if mesh.triangle_count > NAIVE_MAX_TRIANGLES:
        names = [n for n in names if n != "naive"]
    return names


def cores() -> int:
    """Cores this process may run on: what threads=0 means."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _median_seconds(fn, repeat: int, warmup: bool = True) -> float:
    if warmup:
        fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


class EmbreePeer:
    """Embree 4 through embreex: a serial loop over the rays holding the GIL (1 thread)."""

    def __init__(self, mesh):
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        self.scene = rtcs.EmbreeScene()
        TriangleMesh(self.scene, np.ascontiguousarray(mesh.vertices, np.float32),
                     np.ascontiguousarray(mesh.faces, np.int32))
        # Embree builds lazily on the first query: one ray forces the build into the timing.
        self.scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32))

    def trace(self, rs):
        """Like RaySet.trace. Embree's tnear is fixed at 0, which is every RaySet's tmin;
        dists (tfar) is overwritten in place, hence the copy."""
        if rs.query == "occluded":
            return self.scene.run(rs.origins, rs.directions, dists=rs.tmax.copy(),
                                  query="OCCLUDED") == 0  # 0: hit, -1: miss
        r = self.scene.run(rs.origins, rs.directions, dists=rs.tmax.copy(), output=1)
        prim = r["primID"].astype(np.int32)
        t = np.where(prim >= 0, r["tfar"], np.float32(np.inf)).astype(np.float32)
        return Hits(t, prim, r["u"], r["v"])


def embree_status() -> tuple[bool, str]:
    """(available, version or the reason it is not)."""
    try:
        import embreex  # noqa: F401
        from embreex import rtcore_scene  # noqa: F401
    except Exception as exc:  # ImportError, or a broken shared library
        return False, f"embreex is not importable ({type(exc).__name__}: {exc}); pip install embreex"
    try:
        from importlib.metadata import version
        return True, version("embreex")
    except Exception:
        return True, "unknown"


def agreement(ref, got, query: str) -> dict:
    """Fractions of rays agreeing with the reference: hit/miss, t (relative T_RTOL) and prim
    (a different prim at the same t is a tie, which agrees). t and prim are None for
    occlusion queries, which return only hit/miss."""
    n = len(ref)
    if n == 0:
        return {"rays": 0, "hit": 1.0, "t": None if query == "occluded" else 1.0,
                "prim": None if query == "occluded" else 1.0}
    if query == "occluded":
        return {"rays": n, "hit": float(np.mean(ref == got)), "t": None, "prim": None}
    rh, gh = ref.prim >= 0, got.prim >= 0
    both = rh & gh
    close = np.zeros(n, bool)
    close[both] = (np.abs(got.t[both].astype(np.float64) - ref.t[both])
                   <= T_RTOL * np.abs(ref.t[both].astype(np.float64)))
    t_ok = (~rh & ~gh) | close
    prim_ok = t_ok | (both & (got.prim == ref.prim))
    return {"rays": n, "hit": float(np.mean(rh == gh)), "t": float(np.mean(t_ok)),
            "prim": float(np.mean(prim_ok))}


def _machine() -> dict:
    return {"cpu_count": os.cpu_count(), "cores_usable": cores(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(), "numpy": np.__version__,
            "hitscan": __version__}


def _check(mesh, structures, kinds, repeat, threads, size):
    known = registered_structures()
    bad = [s for s in structures if s not in known]
    if bad or not structures:
        raise HitscanError(f"bench: unknown structure {bad[0]!r}; expected some of "
                           f"{', '.join(known)}" if bad else "bench: no structures given")
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise HitscanError(f"bench: unknown ray kind {bad[0]!r}; expected some of "
                           f"{', '.join(KINDS)}" if bad else "bench: no ray kinds given")
    if int(repeat) < 1:
        raise HitscanError(f"bench: repeat = {repeat}; expected at least 1")
    if not threads or any(int(t) < 0 for t in threads):
        raise HitscanError(f"bench: threads = {list(threads)}; expected integers >= 0 "
                           "(0 = all cores)")
    if size[0] < 1 or size[1] < 1:
        raise HitscanError(f"bench: size {size[0]}x{size[1]}; expected at least 1x1")


def counted_cost(scene, rs, threads=None) -> dict:
    """Mean work per ray of one counted run of rs through scene: nodes_visited, boxes_tested,
    triangles_tested over all rays, and in "in_root" over the rays_in_root that entered the
    root box (what the SAH predicts; every ray for a structure without a tree)."""
    _, c = rs.trace_counted(scene, threads)
    in_root = c.nodes_visited > 0 if scene.stats().get("nodes") else np.ones(len(rs), bool)
    n = int(in_root.sum())
    return {"rays": len(rs), **c.mean(), "rays_in_root": n,
            "in_root": {k: float(getattr(c, k)[in_root].mean()) if n else 0.0
                        for k in c.__slots__}}


def run_bench(mesh, structures=None, kinds=KINDS, repeat: int = 5, threads=(1, 0),
              compare_embree: bool = False, size=(1024, 768), progress: bool = False,
              camera=None, name: str | None = None, build_options: dict | None = None) -> dict:
    """Measure every structure (at each thread count) and, optionally, Embree on the same rays.

    mesh: a hitscan.Mesh. structures: names (default: default_structures(mesh)). kinds: ray
    kinds from rays.KINDS. repeat: timed runs (and builds) per figure, after one warm-up run.
    threads: thread counts, 0 = all cores. size: (width, height) of the primary rays; random
    rays are as many. camera: None (default view) or (eye, target). build_options: keyword
    arguments of hitscan.build() (preset, max_leaf_size, min_leaf_size, bin_count,
    traversal_cost, intersection_cost) applied to every structure measured. Each structure's
    rays are also run once with counters (not timed) for the measured cost per ray.
    Returns a JSON-ready dict.
    """
    from tqdm import tqdm

    structures = list(default_structures(mesh) if structures is None else structures)
    kinds = [k for k in KINDS if k in kinds]  # canonical order
    size = (int(size[0]), int(size[1]))
    _check(mesh, structures, kinds, repeat, threads, size)
    options = build_kwargs(build_options)
    repeat = int(repeat)
    # Distinct thread counts, 0 resolved to the cores we have (1 and 0 coincide on 1 core).
    thread_counts = list(dict.fromkeys(int(t) or cores() for t in threads))
    embree_ok, embree_info = embree_status() if compare_embree else (False, "not requested")

    steps = (len(structures) * len(thread_counts) * (1 + len(kinds)) + 2 + 2 * len(structures)
             + (1 + len(kinds) if embree_ok else 0))
    bar = tqdm(total=steps, desc="rays", file=sys.stderr, disable=not progress, leave=False,
               unit="step")

    def step(desc):
        bar.set_description(desc)
        bar.update(1)

    # One build of the library's default structure (default options, whatever build_options
    # say) finds the primary hits the secondary rays start from; all structures then trace
    # identical rays.
    start = time.perf_counter()
    tracer_scene = build(mesh)
    ray_sets = make_rays(mesh, tracer_scene, size[0], size[1], kinds, camera)
    tracer = tracer_scene.structure
    del tracer_scene
    rays_seconds = time.perf_counter() - start
    step("reference")

    # Reference: naive on a fixed strided subset of each kind.
    check_sets = {k: rs.strided(AGREE_RAYS) for k, rs in ray_sets.items()}
    naive = build(mesh, structure="naive")
    reference = {k: rs.trace(naive) for k, rs in check_sets.items()}
    step("reference")

    naive_rays = max(1, int(NAIVE_PAIRS // max(mesh.triangle_count, 1)))
    rows, agree, cost = [], {}, {}
    for name_ in structures:
        timed_sets = ray_sets
        if name_ == "naive":
            timed_sets = {k: rs.strided(naive_rays) for k, rs in ray_sets.items()}
        for t in thread_counts:
            bar.set_description(f"{name_} build, {t} thr")
            scene = None

            def build_once():
                nonlocal scene
                scene = build(mesh, structure=name_, threads=t, **options)

            build_s = _median_seconds(build_once, repeat, warmup=False)
            bar.update(1)
            bar.set_description(f"{name_} stats, {t} thr")
            stats = scene.stats()  # the first call computes EPO; not part of the build time
            row = {"structure": name_, "threads": t, "build_seconds": build_s, **quality(stats),
                   "subset": name_ == "naive" and any(
                       len(timed_sets[k]) < len(ray_sets[k]) for k in kinds),
                   "rays": {}, "seconds": {}, "mrays": {}}
            for k in kinds:
                bar.set_description(f"{name_} {k}, {t} thr")
                rs = timed_sets[k]
                sec = _median_seconds(lambda: rs.trace(scene, t), repeat)
                row["rays"][k] = len(rs)
                row["seconds"][k] = sec
                row["mrays"][k] = len(rs) / sec / 1e6 if sec > 0 and len(rs) else None
                bar.update(1)
            rows.append(row)
        agree[name_] = {k: agreement(reference[k], check_sets[k].trace(scene), rs.query)
                        for k, rs in check_sets.items()}
        step(f"{name_} agreement")
        # Counted runs: once per kind, on the rays timed, apart from (after) the timed runs.
        cost[name_] = {
            "subset": row["subset"],
            "predicted": {"nodes_per_ray": stats.get("predicted_nodes_per_ray"),
                          "triangles_per_ray": stats.get("predicted_triangles_per_ray")},
            "measured": {k: counted_cost(scene, timed_sets[k], thread_counts[-1])
                         for k in kinds}}
        step(f"{name_} counters")

    embree = {"requested": bool(compare_embree), "available": embree_ok, "info": embree_info}
    if embree_ok:
        bar.set_description("embree build")
        peer = None

        def build_embree():
            nonlocal peer
            peer = EmbreePeer(mesh)

        row = {"structure": EMBREE, "threads": 1, "build_seconds":
               _median_seconds(build_embree, repeat, warmup=False),
               **{k: None for k in quality({})}, "subset": False,
               "rays": {}, "seconds": {}, "mrays": {}}
        bar.update(1)
        for k in kinds:
            bar.set_description(f"embree {k}")
            rs = ray_sets[k]
            sec = _median_seconds(lambda: peer.trace(rs), repeat)
            row["rays"][k] = len(rs)
            row["seconds"][k] = sec
            row["mrays"][k] = len(rs) / sec / 1e6 if sec > 0 and len(rs) else None
            bar.update(1)
        rows.append(row)
        agree[EMBREE] = {k: agreement(reference[k], peer.trace(rs), rs.query)
                         for k, rs in check_sets.items()}
        for r in rows:  # > 1: hitscan is faster than Embree on those rays
            r["ratio_to_embree"] = {k: (r["mrays"][k] / row["mrays"][k]
                                        if r["mrays"][k] and row["mrays"][k] else None)
                                    for k in kinds}
    bar.close()

    cam = make_camera(mesh.bounds, size[0], size[1], camera)
    return {
        "scene": name, "triangles": mesh.triangle_count, "vertices": mesh.vertex_count,
        "degenerate_triangles": mesh.degenerate_count,
        "bounds": np.asarray(mesh.bounds).tolist(), "size": list(size),
        "camera": {"eye": [float(c) for c in cam.eye], "target": [float(c) for c in cam.target],
                   "fov_y": cam.fov_y, "viewpoint": "default" if camera is None else "given"},
        "repeat": repeat, "threads": thread_counts, "threads_requested": [int(t) for t in threads],
        "build_options": options,
        "kinds": kinds, "rays": {k: len(rs) for k, rs in ray_sets.items()},
        "rays_seconds": rays_seconds, "rays_traced_with": tracer,
        "naive_max_rays": naive_rays,
        "agreement_reference": {"structure": "naive", "rays": {k: len(c) for k, c in
                                                              check_sets.items()},
                                "t_rtol": T_RTOL},
        "results": rows, "agreement": agree, "cost_per_ray": cost, "embree": embree,
        "machine": _machine(),
    }


def _fmt(x, digits: int = 3) -> str:
    """Three significant figures, without exponents for ordinary values; '-' for missing."""
    if x is None:
        return "-"
    if x == 0 or abs(x) >= 10 ** (digits - 1):
        return f"{x:.0f}"
    return f"{x:.{max(0, digits - 1 - int(np.floor(np.log10(abs(x)))))}f}"


def _table(header, rows) -> list[str]:
    """Left-aligned first column, right-aligned others."""
    cells = [header] + rows
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    return ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in
                      enumerate(zip(r, widths))).rstrip() for r in cells]


def _label(row, result) -> str:
    if row["structure"] == EMBREE:
        return "embree (embreex)"
    return row["structure"] + ("*" if row["subset"] else "")


def _cost_cell(m: dict) -> str:
    cell = f"{_fmt(m['in_root']['nodes_visited'])} / {_fmt(m['in_root']['triangles_tested'])}"
    if m["rays_in_root"] < m["rays"]:
        pct = 100 * m["rays_in_root"] / max(m["rays"], 1)
        cell += f" ({pct:.0f}%)" if pct < 99 else f" ({np.floor(pct * 10) / 10:.1f}%)"
    return cell


def format_tables(result: dict) -> str:
    """The bench result as plain-text tables: speed, ratio to Embree, agreement with naive."""
    kinds = result["kinds"]
    m = result["machine"]
    lines = [f"scene {result['scene'] or '?'}: {result['triangles']:,} triangles; rays from a "
             f"{result['size'][0]}x{result['size'][1]} {result['camera']['viewpoint']} camera; "
             f"median of {result['repeat']} run(s) after a warm-up",
             f"machine: {m['cores_usable']} cores usable ({m['cpu_count']} CPUs), "
             f"{m['platform']}; hitscan {m['hitscan']}",
             "rays: " + ", ".join(f"{k} {n:,}" for k, n in result["rays"].items()), ""]

    opts = result.get("build_options") or {}
    tree_rows = [r for r in result["results"] if r["structure"] != EMBREE]
    lines.append("MRays/s (higher is better); build in seconds, median of the builds; SAH cost "
                 f"and EPO in triangle tests ({costs_text(tree_rows)})"
                 + ("; build options: " + ", ".join(f"{k} {v}" for k, v in opts.items())
                    if opts else ""))
    body = [[_label(r, result), str(r["threads"]), _fmt(r["build_seconds"]),
             _fmt(r.get("sah_cost")), _fmt(r.get("epo")), _fmt(r["bytes_per_triangle"]),
             *(_fmt(r["mrays"][k]) for k in kinds)]
            for r in result["results"]]
    lines += _table(["structure", "threads", "build s", "SAH", "EPO", "B/tri", *kinds], body)
    if any(r["subset"] for r in result["results"]):
        lines.append(f"* naive: timed on at most {result['naive_max_rays']:,} rays of each kind "
                     f"(rays x triangles under {NAIVE_PAIRS:.0e})")

    emb = result["embree"]
    lines.append("")
    if emb["available"]:
        lines.append(f"ratio to Embree {emb['info']} on the same rays in this run (> 1: hitscan "
                     "faster; embreex is a serial loop, 1 thread)")
        body = [[_label(r, result), str(r["threads"]),
                 *(_fmt(r["ratio_to_embree"][k]) for k in kinds)]
                for r in result["results"] if r["structure"] != EMBREE]
        lines += _table(["structure", "threads", *kinds], body)
        lines.append("")
    elif emb["requested"]:
        lines.append(f"Embree: not measured: {emb['info']}")
        lines.append("")

    ref = result["agreement_reference"]["rays"]
    lines.append("agreement with naive on " + ", ".join(f"{n:,} {k}" for k, n in ref.items())
                 + f" rays: hit / t (rel {T_RTOL:g}) / prim (ties allowed)")
    body = []
    for s, per_kind in result["agreement"].items():
        cells = []
        for k in kinds:
            a = per_kind[k]
            cells.append("/".join(f"{a[f]:.4f}" for f in ("hit", "t", "prim")
                                  if a[f] is not None))
        body.append(["embree (embreex)" if s == EMBREE else s, *cells])
    lines += _table(["structure", *kinds], body)

    cost = result.get("cost_per_ray") or {}
    if cost:
        lines.append("")
        lines.append("cost per ray: measured vs predicted: mean nodes visited / triangles tested "
                     "per ray that enters the root box, counted in one untimed run; predicted "
                     "by the SAH, without early termination; (n%): the share of the rays that "
                     "entered the root box, where not all did")
        body = []
        for s, c in cost.items():
            p = c["predicted"]
            body.append([s + ("*" if c["subset"] else ""),
                         f"{_fmt(p['nodes_per_ray'])} / {_fmt(p['triangles_per_ray'])}",
                         *(_cost_cell(c["measured"][k]) for k in kinds)])
        lines += _table(["structure", "predicted", *kinds], body)
    return "\n".join(lines)
