"""Regenerates docs/results/load_vs_build.txt: Scene.save and hitscan.open against a build of
each shared scene, for the default and the best preset (median of 3; 1 build for best)."""

import os
import sys
import tempfile
import time

import hitscan
from hitscan.io import load


def median_seconds(fn, n=3):
    times = []
    for _ in range(n):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2]


def main(scenes_dir="../shared/scenes", out="docs/results/load_vs_build.txt", note=""):
    lines = ["Scene.save and hitscan.open against a build (tools/load_vs_build.py: median of 3; "
             "1 build for best), all cores" + (f"; {note}" if note else "") + ":"]
    for name in ("bunny", "sibenik", "crytek_sponza"):
        mesh = load(os.path.join(scenes_dir, f"{name}.ply"))
        for preset in ("balanced", "best"):
            scene = hitscan.build(mesh, preset=preset)
            build = median_seconds(lambda: hitscan.build(mesh, preset=preset),
                                   3 if preset == "balanced" else 1)
            path = os.path.join(tempfile.gettempdir(), f"{name}.hsc")
            save = median_seconds(lambda: scene.save(path))
            opened = median_seconds(lambda: hitscan.open(path))
            lines.append(f"{name:<14} {preset:<9} build {build * 1e3:8.1f} ms  save "
                         f"{save * 1e3:6.1f} ms  open {opened * 1e3:6.1f} ms "
                         f"({build / opened:5.1f}x faster than the build)  file "
                         f"{os.path.getsize(path) / 2**20:6.1f} MiB")
            print(lines[-1], flush=True)
            os.remove(path)
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main(note=" ".join(sys.argv[1:]))
