"""The queries beyond the closest hit, timed side by side with the same calls through trimesh
(its embreex backend), Open3D's RaycastingScene and libigl (winding numbers): first hit, any
hit, every hit, hit counts, closest points, signed distance, inside tests and winding
numbers, on the same rays and points.

Rays start at random points of the scene's box and point in random directions, so that in
the buildings most hit (the share is printed); query points are uniform in the box grown by a
tenth. Each cell is the median of `repeat` runs after one warm-up (which also builds any
lazily built structure: trimesh's embreex scene, hitscan's point-query tree); builds are timed
on their own. A peer that is not installed is reported as not measured, with the reason.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..api import build
from . import _machine, _median_seconds, cores

#: query -> what it is, in the tables
QUERIES = {
    "first": "first hit",
    "any": "any hit (occlusion)",
    "all": "every hit along the ray",
    "count": "number of hits",
    "closest": "closest point",
    "signed": "signed distance",
    "contains": "inside test",
    "winding": "winding number",
}


def sample(mesh, rays: int, points: int, seed: int = 0):
    """(origins, directions, points) for the scene: rays from inside its box, points around it."""
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds
    o = lo + rng.random((rays, 3)) * (hi - lo)
    d = rng.normal(size=(rays, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pad = 0.1 * (hi - lo)
    p = lo - pad + rng.random((points, 3)) * (hi - lo + 2 * pad)
    return o.astype(np.float32), d.astype(np.float32), p.astype(np.float32)


def _trimesh_calls(tm, o, d, p, closed: bool) -> dict:
    from trimesh.ray.ray_pyembree import RayMeshIntersector
    ray = RayMeshIntersector(tm)
    calls = {"first": lambda: ray.intersects_first(o, d),
             "any": lambda: ray.intersects_any(o, d),
             "all": lambda: ray.intersects_id(o, d, multiple_hits=True),
             "count": lambda: np.bincount(ray.intersects_id(o, d, multiple_hits=True)[1],
                                          minlength=len(o))}
    if closed:
        calls["contains"] = lambda: ray.contains_points(p)
    return calls


def _open3d_calls(o3d, mesh, o, d, p, closed: bool) -> dict:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    rays = o3d.core.Tensor(np.concatenate([o, d], axis=1))
    pts = o3d.core.Tensor(p)
    calls = {"first": lambda: scene.cast_rays(rays),
             "any": lambda: scene.test_occlusions(rays),
             "all": lambda: scene.list_intersections(rays),
             "count": lambda: scene.count_intersections(rays),
             "closest": lambda: scene.compute_closest_points(pts),
             # On open meshes Open3D takes the side from ray votes, hitscan from the winding
             # number: the same call, different rules.
             "signed": lambda: scene.compute_signed_distance(pts),
             "contains": lambda: scene.compute_occupancy(pts)}
    return calls


def _libigl_calls(igl, mesh, p) -> dict:
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64)
    q = p.astype(np.float64)
    # Barill et al.'s own implementation (its default accuracy, beta = 2, as hitscan's)
    return {"winding": lambda: igl.fast_winding_number(v, f, q)}


def _hitscan_calls(scene, o, d, p, closed: bool) -> dict:
    calls = {"first": lambda: scene.intersect(o, d),
             "any": lambda: scene.occluded(o, d),
             "all": lambda: scene.intersect_all(o, d),
             "count": lambda: scene.count_hits(o, d),
             "closest": lambda: scene.closest_points(p),
             "signed": lambda: scene.signed_distance(p),
             "contains": lambda: scene.contains(p),
             "winding": lambda: scene.winding_number(p)}
    return calls


def run_queries_bench(mesh, rays: int = 1_000_000, points: int = 1_000_000, repeat: int = 3,
                      name: str = "scene", queries: Any = None) -> dict:
    """Times every query (or those named in `queries`, keys of QUERIES) through hitscan,
    trimesh (embreex), Open3D and libigl: {"rows": [...], "not_measured": {...}, ...}; rows
    hold peer, query, seconds and Mrays (or Mpoints) per s."""
    unknown = set(queries or ()) - set(QUERIES)
    if unknown:
        raise ValueError(f"unknown queries {sorted(unknown)}; expected some of {list(QUERIES)}")
    o, d, p = sample(mesh, rays, points)
    start = time.perf_counter()
    scene = build(mesh)
    build_seconds = {"hitscan": time.perf_counter() - start}
    closed = scene.topology()["closed"]
    first = scene.intersect(o, d)
    calls = {"hitscan": _hitscan_calls(scene, o, d, p, closed)}
    skipped = {}
    try:
        import trimesh
        tm = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False)
        if not trimesh.ray.has_embree:
            raise ImportError("trimesh found no embreex (pip install embreex)")
        calls["trimesh"] = _trimesh_calls(tm, o, d, p, closed)
    except ImportError as exc:
        skipped["trimesh"] = str(exc)
    try:
        import open3d as o3d
        start = time.perf_counter()
        calls["open3d"] = _open3d_calls(o3d, mesh, o, d, p, closed)
        build_seconds["open3d"] = time.perf_counter() - start  # its BVH is built lazily
    except (ImportError, OSError) as exc:
        skipped["open3d"] = f"open3d not importable ({exc})"
    try:
        import igl
        calls["libigl"] = _libigl_calls(igl, mesh, p)
    except ImportError as exc:
        skipped["libigl"] = f"libigl not importable ({exc}; pip install libigl)"
    rows = []
    for peer, peer_calls in calls.items():
        for query, fn in peer_calls.items():
            if queries and query not in queries:
                continue
            seconds = _median_seconds(fn, repeat)
            count = points if query in ("closest", "signed", "contains", "winding") else rays
            rows.append({"peer": peer, "query": query, "seconds": seconds,
                         "million_per_second": count / seconds / 1e6})
    return {"scene": name, "triangles": int(len(mesh.faces)), "rays": rays, "points": points,
            "repeat": repeat, "threads": cores(), "closed": closed,
            "ray_hit_share": float(first.hit.mean()),
            "hits_per_ray": float(scene.count_hits(o, d).mean()),
            "build_seconds": build_seconds, "rows": rows, "not_measured": skipped,
            "machine": _machine()}


def format_queries(result: dict) -> str:
    """The result as a table: one row per query, seconds per peer, and hitscan's speed-up."""
    peers = ["hitscan", "trimesh", "open3d", "libigl"]
    cell = {(r["peer"], r["query"]): r["seconds"] for r in result["rows"]}
    lines = [f"{result['scene']}: {result['triangles']:,} triangles, {result['rays']:,} rays "
             f"({result['ray_hit_share']:.0%} hit, {result['hits_per_ray']:.2f} hits per ray), "
             f"{result['points']:,} points, {result['threads']} threads, median of "
             f"{result['repeat']}; mesh {'closed' if result['closed'] else 'open'}",
             f"{'query':<26}" + "".join(f"{p + ' s':>12}" for p in peers) +
             "".join(f"{'vs ' + p:>12}" for p in peers[1:])]
    for q, label in QUERIES.items():
        if ("hitscan", q) not in cell:
            continue
        ours = cell[("hitscan", q)]
        row = f"{label:<26}" + "".join(
            f"{cell[(p, q)]:>12.3f}" if (p, q) in cell else f"{'-':>12}" for p in peers)
        for p in peers[1:]:
            row += f"{cell[(p, q)] / ours:>11.2f}x" if (p, q) in cell else f"{'-':>12}"
        lines.append(row)
    for peer, why in result["not_measured"].items():
        lines.append(f"{peer}: not measured ({why})")
    lines.append("trimesh counts hits by its multiple-hit cast (one cast per depth); a '-' is "
                 "a call the peer lacks (trimesh's inside test: closed meshes only).")
    if not result["closed"]:
        lines.append("open mesh: hitscan's signed distance and inside test follow the winding "
                     "number, Open3D's vote by rays.")
    return "\n".join(lines)


def main(argv: Any = None) -> int:
    import argparse
    import json
    from pathlib import Path

    from ..io import load

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", help="a mesh file or a bundled scene name")
    parser.add_argument("--rays", type=int, default=1_000_000)
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--queries", help="comma-separated subset of: " + ",".join(QUERIES))
    parser.add_argument("--json", type=Path, help="also write the result here")
    args = parser.parse_args(argv)
    mesh = load(args.scene)
    queries = args.queries.split(",") if args.queries else None
    result = run_queries_bench(mesh, args.rays, args.points, args.repeat, Path(args.scene).stem,
                               queries)
    print(format_queries(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
