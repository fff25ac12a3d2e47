#!/usr/bin/env python3
"""Paired A/B of two hitscan_bench_trace binaries on saved ray files.

    python tools/ab_trace.py A B THREADS SCENES KINDS ROUNDS [STRUCTURE] [--rays DIR]

Per round the two binaries run back to back (the order alternating between rounds), each
with --runs 3, and the round's ratio B/A is taken: on a shared VM whose speed drifts by tens
of percent within minutes, neighbouring runs see the same drift, so the median of the ratios
is steadier than a ratio of medians. Prints per scene and kind A's median Mrays/s, the median
ratio and its range. Ray files come from tools/dump_bench_rays.py SCENE --out DIR (default
/tmp/rays: DIR/SCENE.KIND.rays); scenes are read from ../shared/scenes/SCENE.ply.
"""
import argparse
import json
import statistics
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(binary, scene, kinds, threads, structure, rays):
    args = [binary, str(ROOT.parent / "shared" / "scenes" / f"{scene}.ply"), "--structures",
            structure, "--runs", "3", "--threads", threads, "--json"]
    for k in kinds:
        args += ["--ray-file", f"{k}={rays}/{scene}.{k}.rays"]
    out = subprocess.run(args, capture_output=True, text=True, check=True).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    return {r["ray_type"]: r["mrays_per_s"] for r in rows if "ray_type" in r}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("threads")
    ap.add_argument("scenes", help="comma-separated scene stems, e.g. sibenik,crytek_sponza")
    ap.add_argument("kinds", help="comma-separated ray kinds, e.g. primary,shadow,diffuse,random")
    ap.add_argument("rounds", type=int)
    ap.add_argument("structure", nargs="?", default="bvh8")
    ap.add_argument("--rays", default="/tmp/rays")
    args = ap.parse_args()
    kinds = args.kinds.split(",")
    for scene in args.scenes.split(","):
        ratios = {k: [] for k in kinds}
        base = {k: [] for k in kinds}
        for r in range(args.rounds):
            first, second = (args.a, args.b) if r % 2 == 0 else (args.b, args.a)
            x = run(first, scene, kinds, args.threads, args.structure, args.rays)
            y = run(second, scene, kinds, args.threads, args.structure, args.rays)
            ra, rb = (x, y) if r % 2 == 0 else (y, x)
            for k in kinds:
                ratios[k].append(rb[k] / ra[k])
                base[k].append(ra[k])
        cells = [f"{k} {statistics.median(base[k]):.2f} x{statistics.median(ratios[k]):.3f} "
                 f"[{min(ratios[k]):.2f}-{max(ratios[k]):.2f}]" for k in kinds]
        print(scene, f"T={args.threads}", "  ".join(cells), flush=True)


if __name__ == "__main__":
    main()
