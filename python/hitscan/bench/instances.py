"""Instanced scenes against their flattened copies: memory, build time and query speed.

A "forest": `count` copies of a mesh on a jittered square grid over a ground quad (a second
mesh, one instance), each turned about the vertical by a random angle and scaled by 0.7 to
1.3 (seeded). The instanced scene builds the mesh once and a top-level tree over the
instances; the flattened one maps every copy's triangles to the world and builds them as one
mesh (only up to `flat_limit` triangles: beyond, its build takes minutes and gigabytes).

Rays (the same for both scenes), each timed as the median of `repeat` runs:
- camera: a pinhole view from inside the forest, looking across it and down (nearly every
  ray hits a copy or the ground; the share is printed);
- diffuse: from each camera hit, a random direction on the side of its normal, leaving the
  surface hit (exclusion): incoherent secondary rays;
- shadow: from each camera hit towards a point light above the forest (occluded()).
Memory counts each structure and the triangles it stores (12 bytes a vertex, 12 a face):
the instanced scene its top level and each mesh once, the flattened scene every copy.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..api import Mesh, build
from ..instances import build_instances
from . import _machine, _median_seconds, cores


def forest_transforms(mesh, count: int, seed: int = 0) -> tuple[np.ndarray, float]:
    """(count, 3, 4) transforms placing the mesh (its box's bottom centre at the origin of
    each cell) on a jittered grid in x, z, and the grid's side length."""
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds
    size = float(np.max(hi - lo))
    side = int(np.ceil(np.sqrt(count)))
    spacing = 1.5 * size
    base = np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2])
    out = np.zeros((count, 3, 4))
    for i in range(count):
        a = rng.uniform(0, 2 * np.pi)
        s = rng.uniform(0.7, 1.3)
        r = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]) * s
        cell = np.array([i % side, 0.0, i // side]) * spacing
        jitter = rng.uniform(-0.2, 0.2, 3) * spacing * np.array([1, 0, 1])
        out[i, :, :3] = r
        out[i, :, 3] = cell + jitter - r @ base
    return out, side * spacing


def ground_mesh(extent: float, margin: float) -> Mesh:
    lo, hi = -margin, extent + margin
    v = np.array([[lo, 0, lo], [hi, 0, lo], [hi, 0, hi], [lo, 0, hi]], np.float64)
    return Mesh(v, np.array([[0, 2, 1], [0, 3, 2]]))


def camera_rays(extent: float, height: float, side: int = 512):
    """A 60-degree view from a corner of the forest, eye at 1.5 copies' height, looking
    across it towards the far corner and 35 degrees down: the top of the frame lies 5
    degrees below the horizon, so every ray meets a copy or the ground."""
    eye = np.array([0.05 * extent, 1.5 * height, 0.05 * extent])
    pitch = np.radians(35)
    forward = np.array([np.cos(pitch) / np.sqrt(2), -np.sin(pitch), np.cos(pitch) / np.sqrt(2)])
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    half = np.tan(np.radians(30))
    x = ((np.arange(side) + 0.5) / side * 2 - 1) * half
    d = forward + x[None, :, None] * right + x[::-1, None, None] * up
    d = (d / np.linalg.norm(d, axis=2, keepdims=True)).reshape(-1, 3)
    return np.tile(eye, (len(d), 1)).astype(np.float32), d.astype(np.float32)


def _flatten_exclude(offsets, prim, instance):
    return np.where(prim >= 0, offsets[np.maximum(instance, 0)] + prim, -1)


def run_instances_bench(mesh, counts=(1, 10, 100, 1000, 10000), flat_limit: int = 8_000_000,
                        image: int = 512, repeat: int = 3, name: str = "mesh",
                        threads: int | None = None) -> dict:
    """{"rows": [...]}: per count, the instanced and (where built) flattened figures."""
    threads = threads or 0
    start = time.perf_counter()
    copy = build(mesh, threads=threads)
    mesh_build = time.perf_counter() - start
    lo, hi = copy.mesh.bounds
    height = float(hi[1] - lo[1])
    rows = []
    for count in counts:
        transforms, extent = forest_transforms(copy.mesh, count)
        # Wide enough that the camera's rays 5 degrees below the horizon meet it.
        ground = build(ground_mesh(extent, 0.5 * extent + 20 * height), threads=threads)
        all_t = np.concatenate([transforms, np.eye(4)[None, :3]])
        index = np.concatenate([np.zeros(count, np.int64), [1]])
        start = time.perf_counter()
        inst = build_instances([copy, ground], all_t, index, threads=threads)
        top_build = time.perf_counter() - start
        refit = _median_seconds(lambda: inst.set_transforms(all_t, rebuild="never"), repeat)
        s = inst.stats()
        stored = copy.mesh.vertex_count * 12 + copy.mesh.triangle_count * 12 + 4 * 24
        row = {"count": count, "triangles": s["triangles"], "top_build_seconds": top_build,
               "mesh_build_seconds": mesh_build, "top_refit_seconds": refit,
               "memory_bytes": s["memory_bytes"] + stored, "top_nodes": s["top_nodes"]}
        o, d = camera_rays(extent, height, image)
        first = inst.intersect(o, d)
        hit = first.hit
        p = first.points()[hit]
        n = first.normals()[hit]
        rng = np.random.default_rng(1)
        dd = rng.normal(size=p.shape)
        dd *= np.where((dd * n).sum(axis=1) < 0, -1.0, 1.0)[:, None]
        ex = (first.prim[hit], first.instance[hit])
        light = np.array([extent / 2, 4 * height + extent / 4, extent / 2])
        sd = light - p
        ray_sets = {"camera": (o, d), "diffuse": (p, dd), "shadow": (p, sd)}
        row["hit_share"] = float(hit.mean())
        row["diffuse_hit_share"] = float(inst.intersect(p, dd, exclude=ex).hit.mean())
        row["shadow_blocked_share"] = float(inst.occluded(p, sd, tmax=1.0, exclude=ex).mean())

        def speeds(scene, exclusion: dict) -> dict:
            calls = {"camera": lambda: scene.intersect(o, d),
                     "diffuse": lambda: scene.intersect(p, dd, **exclusion),
                     "shadow": lambda: scene.occluded(p, sd, tmax=1.0, **exclusion)}
            return {kind: len(ray_sets[kind][0]) / _median_seconds(call, repeat) / 1e6
                    for kind, call in calls.items()}

        for kind, mrays in speeds(inst, {"exclude": ex}).items():
            row[f"{kind}_mrays"] = mrays
        if s["triangles"] <= flat_limit:
            flat_mesh, offsets = inst.flatten()
            start = time.perf_counter()
            flat = build(flat_mesh, threads=threads)
            row["flat_build_seconds"] = time.perf_counter() - start
            fs = flat.stats()
            row["flat_memory_bytes"] = (fs["memory_bytes"] + flat_mesh.vertex_count * 12
                                        + flat_mesh.triangle_count * 12)
            fex = _flatten_exclude(offsets, *ex)
            check = flat.intersect(o, d)
            row["flat_agreement"] = float(np.mean(
                _flatten_exclude(offsets, first.prim, first.instance) == check.prim))
            for kind, mrays in speeds(flat, {"exclude_prim": fex}).items():
                row[f"flat_{kind}_mrays"] = mrays
            del flat
        rows.append(row)
    return {"mesh": name, "mesh_triangles": copy.mesh.triangle_count, "image": image,
            "repeat": repeat, "threads": threads or cores(), "rows": rows,
            "machine": _machine()}


def format_instances(result: dict) -> str:
    mb = 1 / 2**20
    lines = [f"{result['mesh']} ({result['mesh_triangles']:,} triangles) placed `count` times "
             f"over a ground quad; {result['image']}x{result['image']} camera rays, their "
             f"diffuse bounces and shadow rays; {result['threads']} threads, median of "
             f"{result['repeat']}. Mrays/s instanced | flattened.",
             f"{'count':>6}{'triangles':>13}{'memory MB':>11}{'flat MB':>9}{'top ms':>8}"
             f"{'refit ms':>9}{'flat build s':>13}{'camera':>16}{'diffuse':>16}{'shadow':>16}"
             f"{'hit':>6}"]
    for r in result["rows"]:
        def pair(kind):
            flat = r.get(f"flat_{kind}_mrays")
            return f"{r[kind + '_mrays']:>7.2f} | " + (f"{flat:<6.2f}" if flat else f"{'-':<6}")
        flat_mb = f"{r['flat_memory_bytes'] * mb:>9.0f}" if "flat_memory_bytes" in r else f"{'-':>9}"
        flat_s = f"{r['flat_build_seconds']:>13.2f}" if "flat_build_seconds" in r else f"{'-':>13}"
        lines.append(f"{r['count']:>6}{r['triangles']:>13,}{r['memory_bytes'] * mb:>11.1f}"
                     f"{flat_mb}{1e3 * r['top_build_seconds']:>8.2f}"
                     f"{1e3 * r['top_refit_seconds']:>9.2f}{flat_s}{pair('camera'):>16}"
                     f"{pair('diffuse'):>16}{pair('shadow'):>16}{r['hit_share']:>6.0%}")
    mesh_build = result["rows"][0]["mesh_build_seconds"] if result["rows"] else 0
    lines.append(f"the mesh's own build (once for every count): {mesh_build:.2f} s; 'top ms' "
                 "builds the top level, 'refit ms' refits it to new transforms")
    agree = [r["flat_agreement"] for r in result["rows"] if "flat_agreement" in r]
    if agree:
        lines.append(f"camera hits agreeing with the flattened scene's: {min(agree):.4%} or "
                     "more (the rest graze an edge, in one space's rounding or the other's)")
    return "\n".join(lines)


def main(argv: Any = None) -> int:
    import argparse
    import json
    from pathlib import Path

    from ..io import load

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", help="a mesh file or a bundled scene name")
    parser.add_argument("--counts", default="1,10,100,1000,10000",
                        help="comma-separated instance counts")
    parser.add_argument("--flat-limit", type=int, default=8_000_000,
                        help="build the flattened copy only up to this many triangles")
    parser.add_argument("--image", type=int, default=512, help="camera image side, pixels")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--json", type=Path, help="also write the result here")
    args = parser.parse_args(argv)
    counts = [int(c) for c in args.counts.split(",") if c]
    result = run_instances_bench(load(args.scene), counts, args.flat_limit, args.image,
                                 args.repeat, Path(args.scene).stem, args.threads)
    print(format_instances(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
