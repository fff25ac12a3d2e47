"""The `hitscan` command (also `python -m hitscan`): info, render and bench subcommands.

Errors in the input (a bad scene file, an unknown structure, a malformed option) print one
line, `hitscan: error: ...`, to stderr and exit with status 2; there is no traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

DEFAULT_SCENE = "bunny"
SCENE_HELP = 'mesh file (PLY, OBJ, GLB, STL, OFF, ...); "bunny" (the default) is the bundled bunny'


class UsageError(Exception):
    """A bad command line, reported like any other input error."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and status 2 from main(), instead of usage + exit
        raise UsageError(f"{self.prog.split(' ', 1)[-1]}: {message}" if " " in self.prog
                         else message)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(p) for p in text.lower().split("x"))
        if w < 1 or h < 1:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}; expected WIDTHxHEIGHT, e.g. 1024x768"
                                         ) from None
    return w, h


def _count(text: str) -> int:
    try:
        n = int(text)
        if n < 0:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}; expected an integer >= 0") from None
    return n


def _positive(text: str) -> int:
    n = _count(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r}; expected an integer >= 1")
    return n


def _names(text: str) -> list[str]:
    return [p.strip() for p in text.split(",") if p.strip()]


def _thread_list(text: str) -> list[int]:
    return [_count(p) for p in _names(text)] or [1, 0]


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    p = _Parser(prog="hitscan", description="Ray casting against triangle meshes: scene "
                "information, a shaded render, and benchmarks of every acceleration structure.")
    p.add_argument("--version", action="version", version=f"hitscan {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True,
                           parser_class=_Parser)

    info = sub.add_parser("info", help="triangles, vertices, bounding box of a scene",
                          description="Print a scene's triangle and vertex counts, bounding box "
                          "and number of degenerate (zero-area) triangles.")
    info.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)

    r = sub.add_parser("render", help="render a shaded PNG image",
                       description="Render the scene from the benchmark camera with Lambert "
                       "shading and hard shadows from the benchmark light; print the time "
                       "and MRays/s (primary + shadow rays).")
    r.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)
    r.add_argument("-o", "--output", default="render.png", metavar="PNG",
                   help="output file (default: render.png)")
    r.add_argument("--structure", default="bvh2.median", metavar="NAME",
                   help="acceleration structure (default: bvh2.median; see `hitscan bench`)")
    r.add_argument("--size", type=_size, default=(1024, 768), metavar="WxH",
                   help="image size (default: 1024x768)")
    r.add_argument("--threads", type=_count, default=0, metavar="N",
                   help="threads for build and queries (default: 0 = all cores)")
    r.add_argument("--camera", default="outside", metavar="VIEW",
                   help="outside (default), inside (the interior view of sibenik or "
                   "crytek_sponza) or eye/target as --camera=ex,ey,ez/tx,ty,tz")

    b = sub.add_parser("bench", help="benchmark structures on the four ray kinds",
                       description="Build each structure and time it on the benchmark rays "
                       "(primary, shadow, diffuse, random; docs/benchmarks.md): median of "
                       "--repeat runs after a warm-up, at each thread count, with agreement "
                       "against naive and, with --compare embree, Embree measured in the same run.")
    b.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)
    b.add_argument("--structures", type=_names, default=None, metavar="A,B",
                   help="comma-separated structures (default: all registered ones, without naive "
                   "on scenes over 100k triangles)")
    b.add_argument("--kinds", type=_names, default=None, metavar="K,K",
                   help="comma-separated ray kinds (default: primary,shadow,diffuse,random)")
    b.add_argument("--repeat", type=_positive, default=5, metavar="N",
                   help="timed runs and builds per figure (default: 5)")
    b.add_argument("--threads", type=_thread_list, default=[1, 0], metavar="N,N",
                   help="comma-separated thread counts, 0 = all cores (default: 1,0)")
    b.add_argument("--size", type=_size, default=(1024, 768), metavar="WxH",
                   help="primary ray resolution; random rays are as many (default: 1024x768)")
    b.add_argument("--compare", choices=["embree"], default=None,
                   help="also measure Embree 4 through embreex on the same rays")
    b.add_argument("--camera", default="outside", metavar="VIEW",
                   help="outside (default), inside (the interior view of sibenik or "
                   "crytek_sponza) or eye/target as --camera=ex,ey,ez/tx,ty,tz")
    b.add_argument("--json", default=None, metavar="FILE", help="also write every figure as JSON")
    b.add_argument("--no-progress", action="store_true",
                   help="no progress bar (it is shown on stderr when that is a terminal)")

    info.set_defaults(run=_cmd_info)
    r.set_defaults(run=_cmd_render)
    b.set_defaults(run=_cmd_bench)
    return p


def _load(path):
    from .io import load

    return load(path)


def _cmd_info(args) -> int:
    mesh = _load(args.scene)
    lo, hi = mesh.bounds
    print(f"scene       {args.scene}")
    print(f"triangles   {mesh.triangle_count:,}")
    print(f"vertices    {mesh.vertex_count:,}")
    print(f"degenerate  {mesh.degenerate_count:,} (zero-area triangles, kept, never hit)")
    print(f"bounds min  ({lo[0]:.6g}, {lo[1]:.6g}, {lo[2]:.6g})")
    print(f"bounds max  ({hi[0]:.6g}, {hi[1]:.6g}, {hi[2]:.6g})")
    print(f"size        ({hi[0] - lo[0]:.6g}, {hi[1] - lo[1]:.6g}, {hi[2] - lo[2]:.6g})")
    return 0


def _cmd_render(args) -> int:
    from .api import build, structures
    from .camera import parse_viewpoint
    from .render import render_timed, save_png

    if args.structure not in structures():
        raise UsageError(f"render: unknown structure {args.structure!r}; expected one of "
                         f"{', '.join(structures())}")
    viewpoint = parse_viewpoint(args.camera, args.scene)
    mesh = _load(args.scene)
    start = time.perf_counter()
    scene = build(mesh, structure=args.structure, threads=args.threads)
    build_s = time.perf_counter() - start
    w, h = args.size
    res = render_timed(scene, w, h, viewpoint)
    save_png(res.image, args.output)
    print(f"{args.output}: {w}x{h}, {args.structure}, {mesh.triangle_count:,} triangles; "
          f"build {build_s:.3f} s; {res.rays:,} rays in {res.seconds:.3f} s = "
          f"{res.rays / max(res.seconds, 1e-9) / 1e6:.2f} MRays/s")
    return 0


def _cmd_bench(args) -> int:
    from .api import structures
    from .bench import default_structures, embree_status, format_tables, run_bench
    from .camera import parse_viewpoint
    from .rays import KINDS

    known = structures()
    for s in args.structures or []:
        if s not in known:
            raise UsageError(f"bench: unknown structure {s!r}; expected some of {', '.join(known)}")
    for k in args.kinds or []:
        if k not in KINDS:
            raise UsageError(f"bench: unknown ray kind {k!r}; expected some of {', '.join(KINDS)}")
    if args.structures == [] or args.kinds == []:
        raise UsageError("bench: --structures and --kinds need at least one name")
    viewpoint = parse_viewpoint(args.camera, args.scene)
    mesh = _load(args.scene)
    if args.compare == "embree":
        ok, why = embree_status()
        if not ok:
            print(f"hitscan: warning: {why}; continuing without Embree", file=sys.stderr)
    start = time.perf_counter()
    result = run_bench(mesh, args.structures or default_structures(mesh), args.kinds or KINDS,
                       args.repeat, args.threads, args.compare == "embree", args.size,
                       progress=sys.stderr.isatty() and not args.no_progress, camera=viewpoint,
                       name=os.path.basename(str(args.scene)))
    result["wall_seconds"] = time.perf_counter() - start
    print(format_tables(result))
    print(f"\nbench took {result['wall_seconds']:.1f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
        print(f"wrote {args.json}")
    return 0


def main(argv=None) -> int:
    """Run the command line argv (default: sys.argv[1:]); returns the exit status."""
    from ._core import HitscanError

    try:
        args = _parser().parse_args(argv)
        return args.run(args)
    except SystemExit as exc:  # --help and --version: argparse has printed, report its status
        return exc.code if isinstance(exc.code, int) else 0
    except (UsageError, HitscanError, OSError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"hitscan: error: {msg}", file=sys.stderr)
        return 2
