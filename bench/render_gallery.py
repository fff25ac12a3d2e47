"""Render the shared scenes (docs/scenes/*.toml over ../shared/scenes) in the renderer's
modes: every picture to out/gallery/, a contact sheet of them (half size) to
docs/results/render_gallery.png, the render times to docs/results/render_times.{txt,json}.

    python bench/render_gallery.py [--size 480x360] [--samples 32] [--frames out/gallery]

Every image is one `hitscan.render_timed` call on all cores; the times are wall times of the
whole render (tracing plus numpy shading), with the share spent in the queries.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

import hitscan
from hitscan.render.renderer import save_png

HERE = os.path.dirname(os.path.abspath(__file__))
SCENES = ("sibenik", "crytek_sponza", "bunny")
MODES = ("whitted", "ao", "path", "heatmap")
#: The heatmaps compare the default wide tree with the simplest binary one on every scene.
HEATMAP_STRUCTURES = ("bvh8", "bvh2.median")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", default="480x360")
    p.add_argument("--samples", type=int, default=32, help="path: samples per pixel")
    p.add_argument("--light-samples", type=int, default=16)
    p.add_argument("--out", default=os.path.join(HERE, "..", "docs", "results"),
                   help="where the contact sheet and the times go")
    p.add_argument("--frames", default=os.path.join(HERE, "..", "out", "gallery"),
                   help="where the full-size pictures go")
    args = p.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    scene_dir = os.path.join(HERE, "..", "docs", "scenes")
    if not os.path.isdir(os.path.join(HERE, "..", "..", "shared", "scenes")):
        print("render_gallery: ../shared/scenes is missing", file=sys.stderr)
        return 1
    os.makedirs(args.frames, exist_ok=True)
    rows, sheet = [], []
    for name in SCENES:
        desc = hitscan.load_scene(os.path.join(scene_dir, f"{name}.toml"))
        scenes = {s: hitscan.build(desc.mesh, structure=s) for s in HEATMAP_STRUCTURES}
        line = []
        for mode in MODES:
            for structure in (HEATMAP_STRUCTURES if mode == "heatmap" else ("bvh8",)):
                from hitscan.render.world import World

                res = hitscan.render_timed(World(desc, scenes[structure]), w, h, mode=mode,
                                           samples=args.samples if mode == "path" else None,
                                           light_samples=args.light_samples)
                tag = f"{mode}" if mode != "heatmap" else f"heatmap_{structure}"
                path = os.path.join(args.frames, f"render_{name}_{tag}.png")
                save_png(res.image, path)
                line.append(res.image)
                rows.append(dict(scene=name, mode=mode, structure=structure, width=w, height=h,
                                 samples=res.samples, rays=res.rays, seconds=res.seconds,
                                 query_seconds=res.query_seconds, legend=res.legend))
                print(f"{name:14s} {tag:20s} {res.seconds:7.2f} s  {res.rays / 1e6:8.2f} M rays"
                      f"  {res.rays / res.seconds / 1e6:5.2f} MRays/s  queries "
                      f"{res.query_seconds:6.2f} thread-s", flush=True)
        sheet.append(line)
    _contact_sheet(sheet, os.path.join(args.out, "render_gallery.png"))
    with open(os.path.join(args.out, "render_times.json"), "w") as f:
        json.dump(dict(cpu_count=os.cpu_count(), rows=rows), f, indent=1)
    with open(os.path.join(args.out, "render_times.txt"), "w") as f:
        f.write(f"# bench/render_gallery.py --size {args.size} --samples {args.samples} "
                f"--light-samples {args.light_samples}; {os.cpu_count()} cores; wall times "
                "of the whole render; queries = thread time inside intersect/occluded\n")
        f.write(f"{'scene':14s} {'mode':8s} {'structure':12s} {'samples':>7s} {'rays':>12s} "
                f"{'seconds':>8s} {'MRays/s':>8s} {'queries s':>9s}\n")
        for r in rows:
            f.write(f"{r['scene']:14s} {r['mode']:8s} {r['structure']:12s} {r['samples']:7d} "
                    f"{r['rays']:12,d} {r['seconds']:8.2f} "
                    f"{r['rays'] / r['seconds'] / 1e6:8.2f} {r['query_seconds']:9.2f}\n")
            if r["legend"]:
                f.write(f"    {r['legend']}\n")
    return 0


def _contact_sheet(rows, path, scale=0.5):
    """One row per scene, one column per picture, each shrunk by scale."""
    from PIL import Image

    thumbs = [[Image.fromarray(im).reduce(int(1 / scale)) for im in row] for row in rows]
    cw = max(t.width for row in thumbs for t in row)
    ch = max(t.height for row in thumbs for t in row)
    cols = max(len(row) for row in thumbs)
    out = Image.new("RGB", (cols * cw, len(thumbs) * ch), "white")
    for r, row in enumerate(thumbs):
        for c, t in enumerate(row):
            out.paste(t, (c * cw, r * ch))
    out.save(path)


if __name__ == "__main__":
    sys.exit(main())
