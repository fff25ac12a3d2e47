"""The kd-tree's build options measured: trace speed, build time and tree shape of kdtree.sah
built with each set of options given, on the same rays (the bench's inside view, fixed seeds).

    python tools/kdtree_options.py --scene ../shared/scenes/sibenik.ply --label old \
        --options '{}' --out docs/results/kdtree_options.jsonl

Appends one JSON line per (scene, label) to --out; --table prints the file as a table, each
label's speed as a ratio to the first label of its scene. Median of --repeat timed runs after
one warm-up, at all cores. Written for issue 23 (the kd-tree honours BuildOptions).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import hitscan
from hitscan.bench import _median_seconds as median_seconds
from hitscan.render.camera import resolve_viewpoint
from hitscan.render.rays import make_rays

KINDS = ("primary", "shadow", "diffuse")


def measure(scene_path: Path, options: dict, repeat: int, size) -> dict:
    mesh = hitscan.load(scene_path)
    name = scene_path.stem
    tracer = hitscan.build(mesh)
    viewpoint, _ = resolve_viewpoint(mesh, "auto", name, size[0], size[1], tracer)
    rays = make_rays(mesh, tracer, size[0], size[1], KINDS, viewpoint)
    builds = []
    for _ in range(repeat):
        start = time.perf_counter()
        scene = hitscan.build(mesh, structure="kdtree.sah", **options)
        builds.append(time.perf_counter() - start)
    stats = scene.stats()
    row = {"scene": name, "triangles": mesh.triangle_count, "options": options,
           "build_seconds": statistics.median(builds), "nodes": stats["nodes"],
           "depth": stats["depth"], "sah_cost": stats["sah_cost"],
           "references_per_triangle": stats["references_per_triangle"], "mrays": {},
           "hits": {}}
    for kind, rs in rays.items():
        row["hits"][kind] = int((rs.trace(scene).prim >= 0).sum()) if rs.query == "intersect" \
            else int(rs.trace(scene).sum())
        row["mrays"][kind] = len(rs) / median_seconds(lambda: rs.trace(scene), repeat) / 1e6
    return row


def table(path: Path) -> str:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    out, first = [], {}
    head = f"{'scene':14} {'label':28} {'build s':>8} {'nodes':>9} {'refs/tri':>8} " + \
        " ".join(f"{k:>14}" for k in KINDS)
    out.append(head)
    for r in rows:
        base = first.setdefault(r["scene"], r)
        speeds = " ".join(f"{r['mrays'][k]:6.2f} ({r['mrays'][k] / base['mrays'][k]:4.2f}x)"
                          for k in KINDS)
        out.append(f"{r['scene']:14} {r['label']:28} {r['build_seconds']:8.2f} {r['nodes']:9d} "
                   f"{r['references_per_triangle']:8.2f} {speeds}")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", type=Path, action="append", default=[])
    ap.add_argument("--label", default="default")
    ap.add_argument("--options", default="{}", help="hitscan.build() keywords, as JSON")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--size", type=int, nargs=2, default=(640, 480))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--table", action="store_true", help="print --out as a table and stop")
    args = ap.parse_args()
    if args.table:
        print(table(args.out))
        return
    for scene in args.scene:
        row = {"label": args.label, **measure(scene, json.loads(args.options), args.repeat,
                                              args.size)}
        with args.out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        print(json.dumps(row))


if __name__ == "__main__":
    main()
