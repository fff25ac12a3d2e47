"""Deforming scenes: a mesh animated over frames and updated by refit only (rebuild="never"),
by a rebuild every frame ("always") or by the automatic policy ("auto", a rebuild once the
refitted tree's SAH cost per unit of surface has grown 1.5x); per frame the update's time,
the SAH growth and the speed of closest-hit queries.

Two animations of the same mesh, as a triangle soup (three vertices of its own per triangle,
so that triangles can part):
- "wave": a travelling wave over the surface. Neighbours move together, the refitted boxes
  stay tight: refit alone keeps the tree good.
- "explode": every triangle flies off in a random direction of its own (seeded), at up to
  `spread` times the mesh's size by the last frame, half of it away from the centre.
  Neighbours part in different directions, a leaf's box grows while its triangles do not:
  refit alone degrades, the case the policy exists for. (A purely radial explosion, every
  centroid scaled from the centre, only scales the tree's partition with the scene: its
  refit traced as fast as a rebuild, run not kept.)

Rays start at random points of the current frame's box in random directions (the same seed
every frame, scaled to the box); each query time is the median of `repeat` runs.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..api import build
from . import _machine, _median_seconds, cores

ANIMATIONS = ("wave", "explode")
POLICIES = ("never", "always", "auto")


def as_soup(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) with three vertices of its own per triangle."""
    v = np.asarray(mesh.vertices, np.float64)[np.asarray(mesh.faces)].reshape(-1, 3)
    return v, np.arange(len(v)).reshape(-1, 3)


def frame_vertices(v: np.ndarray, animation: str, phase: float, spread: float = 2.0):
    """The soup's vertices at phase in [0, 1] of the animation."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    size = float(np.max(hi - lo))
    centre = (lo + hi) / 2
    if animation == "wave":
        # 2 wavelengths across the mesh, amplitude 3% of its size, one period over the frames
        k = 4 * np.pi / size
        x = (v - lo) @ np.array([1.0, 0.6, 0.3])
        out = v.copy()
        out[:, 1] += 0.03 * size * np.sin(k * x - 2 * np.pi * phase)
        return out
    if animation == "explode":
        centroids = v.reshape(-1, 3, 3).mean(axis=1)
        rng = np.random.default_rng(1)
        away = rng.normal(size=centroids.shape)
        away /= np.linalg.norm(away, axis=1, keepdims=True)
        outward = (centroids - centre) / (0.5 * size)
        move = 0.5 * spread * size * phase * (away + outward)
        return v + np.repeat(move, 3, axis=0)
    raise ValueError(f"unknown animation {animation!r}; expected one of {ANIMATIONS}")


def _rays(v: np.ndarray, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    lo, hi = v.min(axis=0), v.max(axis=0)
    o = lo + rng.random((n, 3)) * (hi - lo)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o.astype(np.float32), d.astype(np.float32)


def run_dynamic_bench(mesh, frames: int = 24, rays: int = 200_000, repeat: int = 3,
                      animations=ANIMATIONS, policies=POLICIES, name: str = "scene",
                      threads: int | None = None) -> dict:
    """{"rows": [...], ...}: per animation, policy and frame: update_seconds, rebuilt,
    sah_growth (after the update), refit_sah_growth (before a rebuild), mrays (closest hits,
    Mrays/s) and hit_share."""
    v0, f = as_soup(mesh)
    rows = []
    for animation in animations:
        for policy in policies:
            start = time.perf_counter()
            scene = build(v0, f, threads=threads or 0)
            build_seconds = time.perf_counter() - start
            for frame in range(frames + 1):
                v = frame_vertices(v0, animation, frame / frames)
                if frame == 0:
                    report = {"seconds": build_seconds, "rebuilt": True, "sah_growth": 1.0,
                              "refit_sah_growth": None}
                else:
                    report = scene.update(v, rebuild=policy, threads=threads)
                o, d = _rays(v, rays)
                hits = scene.intersect(o, d, threads=threads)  # also the timing's warm-up
                seconds = _median_seconds(lambda: scene.intersect(o, d, threads=threads),
                                          repeat, warmup=False)
                rows.append({"animation": animation, "policy": policy, "frame": frame,
                             "update_seconds": report["seconds"],
                             "rebuilt": bool(report["rebuilt"]),
                             "sah_growth": report["sah_growth"],
                             "refit_sah_growth": report["refit_sah_growth"],
                             "mrays": rays / seconds / 1e6,
                             "hit_share": float(hits.hit.mean())})
    return {"scene": name, "triangles": int(len(f)), "frames": frames, "rays": rays,
            "repeat": repeat, "threads": threads or cores(), "rows": rows,
            "machine": _machine()}


def update_costs(mesh, repeat: int = 3, threads: int | None = None) -> dict:
    """Seconds (median of repeat) of a build, a refit and a rebuild through update(), for the
    mesh as it is (its own vertex sharing) moved by a small wave, 1 and all threads."""
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces)
    moved = frame_vertices(v, "wave", 0.25)
    out = {}
    for t in sorted({1, threads or cores()}):
        scene = build(v, f, threads=t)
        out[t] = {"build": _median_seconds(lambda: build(v, f, threads=t), repeat, False),
                  "refit": _median_seconds(lambda: scene.update(moved, rebuild="never",
                                                                threads=t), repeat, False),
                  "rebuild": _median_seconds(lambda: scene.update(moved, rebuild="always",
                                                                  threads=t), repeat, False)}
    return out


def summary(result: dict) -> list[dict]:
    """Per animation and policy: mean update ms, rebuilds, final and worst SAH growth, mean
    Mrays/s, over the frames after the first."""
    out = []
    keys = sorted({(r["animation"], r["policy"]) for r in result["rows"]},
                  key=lambda k: (ANIMATIONS.index(k[0]), POLICIES.index(k[1])))
    for animation, policy in keys:
        rows = [r for r in result["rows"] if (r["animation"], r["policy"]) == (animation, policy)
                and r["frame"] > 0]
        out.append({"animation": animation, "policy": policy,
                    "update_ms": 1e3 * float(np.mean([r["update_seconds"] for r in rows])),
                    "rebuilds": sum(r["rebuilt"] for r in rows),
                    "worst_sah_growth": max(r["sah_growth"] for r in rows),
                    "final_sah_growth": rows[-1]["sah_growth"],
                    "mrays": float(np.mean([r["mrays"] for r in rows])),
                    "hit_share": float(np.mean([r["hit_share"] for r in rows]))})
    return out


def format_dynamic(result: dict) -> str:
    lines = [f"{result['scene']}: {result['triangles']:,} triangles (as a soup), "
             f"{result['frames']} frames, {result['rays']:,} random rays per frame, "
             f"{result['threads']} threads, median of {result['repeat']}",
             f"{'animation':<10}{'policy':<8}{'update ms':>11}{'rebuilds':>10}"
             f"{'SAH growth worst':>18}{'final':>8}{'Mrays/s':>10}{'hit':>6}"]
    for s in summary(result):
        lines.append(f"{s['animation']:<10}{s['policy']:<8}{s['update_ms']:>11.2f}"
                     f"{s['rebuilds']:>10}{s['worst_sah_growth']:>18.2f}"
                     f"{s['final_sah_growth']:>8.2f}{s['mrays']:>10.2f}{s['hit_share']:>6.0%}")
    for threads, c in (result.get("update_costs") or {}).items():
        lines.append(f"the mesh itself, {threads} thread(s): build {1e3 * c['build']:.1f} ms, "
                     f"update by refit {1e3 * c['refit']:.1f} ms "
                     f"({c['build'] / c['refit']:.1f}x faster than a build), by rebuild "
                     f"{1e3 * c['rebuild']:.1f} ms")
    return "\n".join(lines)


def main(argv: Any = None) -> int:
    import argparse
    import json
    from pathlib import Path

    from ..io import load

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", help="a mesh file or a bundled scene name")
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--rays", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--json", type=Path, help="also write the result here")
    args = parser.parse_args(argv)
    mesh = load(args.scene)
    result = run_dynamic_bench(mesh, args.frames, args.rays, args.repeat,
                               name=Path(args.scene).stem, threads=args.threads)
    result["update_costs"] = update_costs(mesh, args.repeat, args.threads)
    print(format_dynamic(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
