"""Write the rays of `hitscan bench` to files that bench/hitscan_bench_trace reads (--ray-file),
so that a kernel can be profiled (perf, callgrind) on exactly the benchmark's rays.

    python tools/dump_bench_rays.py SCENE [--out DIR] [--size WxH] [--subset N] [--camera VIEW]

Writes DIR/NAME.KIND.rays for the four ray kinds (the "HSRAYS01" format of bench.py and
bench/embree3_peer.cpp). --subset N keeps N rays per kind (the middle rows of the camera for
primary rays, the first N of the others): small enough for valgrind. --camera is bench's
(default auto: inside for sibenik and crytek_sponza, else framing; outside: the old view). E.g.

    python tools/dump_bench_rays.py ../shared/scenes/sibenik.ply --subset 16384 --out /tmp/rays
    valgrind --tool=callgrind --collect-atstart=no --toggle-collect=hitscan_bench_trace_region \\
        build/release/bench/hitscan_bench_trace ../shared/scenes/sibenik.ply --runs 1 \\
        --threads 1 --structures bvh8@avx2 --ray-file diffuse=/tmp/rays/sibenik.diffuse.rays
"""
import argparse
from pathlib import Path

import hitscan
from hitscan.bench import _write_rays_file
from hitscan.render.camera import parse_viewpoint, resolve_viewpoint
from hitscan.render.rays import make_rays


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--out", default="out/rays")
    ap.add_argument("--size", default="1024x768")
    ap.add_argument("--subset", type=int, default=0)
    ap.add_argument("--camera", default="auto")
    args = ap.parse_args()
    width, height = (int(x) for x in args.size.lower().split("x"))
    mesh = hitscan.io.load(args.scene)
    scene = hitscan.build(mesh)  # as bench: places the framing camera, finds the primary hits
    viewpoint, used = resolve_viewpoint(mesh, parse_viewpoint(args.camera, args.scene),
                                        args.scene, width, height, scene)
    print(f"camera: {used}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = Path(args.scene).stem
    for kind, rs in make_rays(mesh, scene, width, height, camera=viewpoint).items():
        if args.subset:
            start = max(0, len(rs) // 2 - args.subset // 2) if kind == "primary" else 0
            rs = rs.subset(slice(start, start + args.subset))
        _write_rays_file(out / f"{name}.{kind}.rays", rs)
        print(f"{out / f'{name}.{kind}.rays'}: {len(rs)} {kind} rays")


if __name__ == "__main__":
    main()
