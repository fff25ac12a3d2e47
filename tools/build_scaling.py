"""Build time against mesh size: the shared meshes subdivided 4x per level (each triangle into
four at its edge midpoints), each structure built at a fixed thread count, median of --repeat
builds, with its memory, references per triangle, depth and SAH cost (stats()).

Regenerates docs/results/space_build_scaling.txt (issue 4) and sah_build_sponza_1m.txt:
    python tools/build_scaling.py ../shared/scenes/bunny.ply ../shared/scenes/sibenik.ply \
        --levels 0,1,2 --structures bvh2.binned,kdtree.sah,octree --threads 1
    python tools/build_scaling.py ../shared/scenes/crytek_sponza.ply --levels 1 \
        --structures bvh2.binned,bvh2.sweep,bvh2.median --threads 0
Per step, O(N log N) predicts a growth of 4 log(4N) / log N; the script prints it next to
the measured ratio.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

import hitscan


def subdivide(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each triangle into four at its edge midpoints; shared edges share their midpoint."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    keys = np.sort(edges, axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    mids = (vertices[unique[:, 0]].astype(np.float64) + vertices[unique[:, 1]]) / 2
    mid = len(vertices) + inverse.reshape(3, -1)  # (3, F): midpoint of edge 01, 12, 20
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    ab, bc, ca = mid
    new_faces = np.concatenate([np.stack(t, axis=1) for t in
                                ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return np.concatenate([vertices, mids.astype(vertices.dtype)]), new_faces


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", type=Path, nargs="+")
    ap.add_argument("--levels", default="0,1,2", help="subdivision levels (4^L x triangles)")
    ap.add_argument("--structures", default="bvh2.binned,kdtree.sah,octree")
    ap.add_argument("--threads", type=int, default=1, help="build threads (0 = all cores)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    levels = [int(x) for x in args.levels.split(",")]
    structures = args.structures.split(",")
    print(f"build seconds at {args.threads or 'all'} thread(s), median of {args.repeat}; "
          f"hitscan {hitscan.__version__}")
    for path in args.scenes:
        mesh = hitscan.load(path)
        v = np.asarray(mesh.vertices, dtype=np.float32)
        f = np.asarray(mesh.faces, dtype=np.int64)
        previous: dict[str, tuple[int, float]] = {}
        for level in range(max(levels) + 1):
            if level > 0:
                v, f = subdivide(v, f)
            if level not in levels:
                continue
            m = hitscan.Mesh(v, f)
            n = m.triangle_count
            for name in structures:
                times = []
                for _ in range(args.repeat):
                    start = time.perf_counter()
                    scene = hitscan.build(m, structure=name, threads=args.threads)
                    times.append(time.perf_counter() - start)
                s = scene.stats()
                del scene
                t = statistics.median(times)
                growth = ""
                if name in previous:
                    n0, t0 = previous[name]
                    predicted = (n / n0) * math.log(n) / math.log(n0)
                    growth = f"  x{t / t0:.2f} (N log N: x{predicted:.2f})"
                previous[name] = (n, t)
                refs = s.get("references_per_triangle") or 1.0
                print(f"{path.stem:14} x{4 ** level:<4} {n:>10,} {name:13} build {t:7.2f} s "
                      f"{s['memory_bytes'] / 1e6:8.1f} MB  refs/tri {refs:.2f}  depth "
                      f"{s['depth']:>3}  sah {s['sah_cost']:.2f}{growth}", flush=True)


if __name__ == "__main__":
    main()
