"""The `hitscan` command (also `python -m hitscan`): info, render, stats, bench, plot and
viewfactor subcommands.

Errors in the input (a bad scene file, an unknown structure, a malformed option) print one
line, `hitscan: error: ...`, to stderr and exit with status 2; there is no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
import warnings

DEFAULT_SCENE = "bunny"
#: render --mode radiosity: rays per patch for the view factors.
RADIOSITY_SAMPLES = 4096
SCENE_HELP = ('mesh file (PLY, OBJ, GLB, STL, OFF, ...), or a saved scene (hitscan build -o): its '
              'mesh, and its tree as built; "bunny" (the default) is the bundled bunny')


SCHEDULER_HELP = ("tcp://HOST:8786 (dask-scheduler, or any Dask deployment's address), or "
                  "local:N for a LocalCluster of N one-thread worker processes on this machine")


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


def _cost(text: str) -> float:
    try:
        x = float(text)
        if not math.isfinite(x) or x < 0:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}; expected a finite number >= 0") from None
    return x


def _positive_cost(text: str) -> float:
    x = _cost(text)
    if x <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}; expected a finite number > 0")
    return x


def _reflectance(text: str) -> float:
    x = _cost(text)
    if x >= 1:
        raise argparse.ArgumentTypeError(f"{text!r}; expected 0 <= reflectance < 1")
    return x


def _add_patch_options(p, samples: int, samples_help: str, groups_required: bool,
                       groups_help: str, common: bool = True):
    """Options of the commands that compute view factors between groups of triangles;
    common=False leaves out --samples, --seed and --no-progress (render has its own)."""
    p.add_argument("--groups", required=groups_required, default=None, metavar="FILE",
                   help=groups_help)
    p.add_argument("--two-sided", action="store_true",
                   help="patches emit and receive on both faces (default: only on the front, "
                   "where the normal of counter-clockwise vertices points)")
    if not common:
        return
    p.add_argument("--samples", type=_positive, default=samples, metavar="N",
                   help=samples_help)
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="random seed (default: 0); the same seed gives the same result")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (it is shown on stderr when that is a terminal)")


GROUPS_FILE_HELP = ("one group id per triangle, in triangle order: a .npy array or text "
                    "(one per line, or separated by commas or spaces; # comments); -1 = in no "
                    "patch (it still blocks the view)")


def _on_off(text: str) -> bool:
    if text not in ("on", "off"):
        raise argparse.ArgumentTypeError(f"{text!r}; expected on or off")
    return text == "on"


def _add_build_options(p) -> None:
    """The build options of hitscan.build(), for every structure a command builds: one flag
    per option of its description (api.BUILD_OPTIONS), --max-leaf-size for max_leaf_size."""
    from .api import BUILD_OPTIONS, presets

    g = p.add_argument_group("build options (applied to every structure built; see "
                             "hitscan.presets())")
    g.add_argument("--preset", choices=list(presets()), default=None,
                   help="preset whose options the others override (default: balanced)")
    kinds = {"count": (_count, "N"), "positive": (_positive, "N"), "cost": (_cost, "X"),
             "positive_cost": (_positive_cost, "X"), "name": (str, "NAME"),
             "switch": (_on_off, "on|off")}
    for o in BUILD_OPTIONS.values():
        kind, metavar = kinds[o.check]
        shown = ("on" if o.default else "off") if o.check == "switch" else o.default
        g.add_argument("--" + o.name.replace("_", "-"), type=kind, default=None,
                       metavar=metavar, dest=o.name,
                       help=f"{o.help} (default: {shown})".replace("%", "%%"))


def _build_options(command: str, args) -> dict:
    """The build options given on the command line, checked by the library on a one-triangle
    mesh before any real work, so that a bad value is reported at once."""
    from .api import build
    from ._core import HitscanError
    from .bench.stats import BUILD_OPTIONS

    options = {k: getattr(args, k) for k in BUILD_OPTIONS if getattr(args, k, None) is not None}
    try:
        build([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], threads=1, **options)
    except HitscanError as exc:
        raise UsageError(f"{command}: {str(exc).replace('build(): ', '', 1)}") from None
    return options


def _check_structures(command: str, names, sources: bool = True) -> None:
    """Registered names, or with sources: "bvh8+bvh2.sbvh" specs (stats.parse_structure)."""
    from ._core import HitscanError
    from .api import structures
    from .bench.stats import parse_structure

    known = structures()
    for s in names:
        if sources and "+" in s:
            try:
                parse_structure(s)
            except HitscanError as exc:
                raise UsageError(f"{command}: {exc}") from None
        elif s not in known:
            raise UsageError(f"{command}: unknown structure {s!r}; expected some of "
                             f"{', '.join(known)}")


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    p = _Parser(prog="hitscan", description="Ray casting against triangle meshes: scene "
                "information, a shaded render, tree quality and benchmarks of every "
                "acceleration structure, figures of them, and view factors between groups "
                "of triangles.")
    p.add_argument("--version", action="version", version=f"hitscan {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True,
                           parser_class=_Parser)

    info = sub.add_parser("info", help="triangles, vertices, bounding box of a scene",
                          description="Print a scene's triangle and vertex counts, bounding box "
                          "and number of degenerate (zero-area) triangles.")
    info.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)

    bu = sub.add_parser("build", help="build a scene's tree once and save it (hitscan.open)",
                        description="Build the acceleration structure of a scene and save it "
                        "with its mesh and options (Scene.save): hitscan.open(PATH) reads it "
                        "back in a fraction of the build's time.")
    bu.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)
    bu.add_argument("-o", "--output", required=True, metavar="PATH",
                    help="the saved scene to write (e.g. scene.hsc)")
    bu.add_argument("--structure", default=None, metavar="NAME",
                    help="structure to build (default: the preset's, bvh8)")
    bu.add_argument("--threads", type=_count, default=0, metavar="N",
                    help="build threads (default: 0 = all cores)")
    _add_build_options(bu)

    r = sub.add_parser("render", help="render an image: whitted, ao, path, depth, normals, "
                       "heatmap, shaded or radiosity",
                       description="Render a scene file (TOML/JSON: meshes, materials, lights, "
                       "camera; see docs/scene_format.md), a mesh file or a bundled scene "
                       "(bunny, cornell, showcase) in tiles over all cores, with a progress bar; "
                       "print the time and MRays/s (every ray traced). Modes: whitted (direct "
                       "light, hard and soft shadows, mirrors, glass), ao (ambient occlusion), "
                       "path (path tracing with next-event estimation), depth, normals, heatmap "
                       "(work per primary ray of --structure), shaded (the benchmark's rays, "
                       "Lambert shading) and radiosity (each patch's radiosity: view factors "
                       "between the patches, --groups or automatic ones, emission from "
                       "--emission or the benchmark light, B = E + rho F B solved).")
    r.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE",
                   help="scene file (.toml, .json), mesh file, or bunny (default), cornell, "
                   "showcase")
    r.add_argument("-o", "--output", default="render.png", metavar="PNG",
                   help="output file (default: render.png)")
    r.add_argument("--mode", choices=["whitted", "ao", "path", "depth", "normals", "heatmap",
                                      "shaded", "radiosity"], default="whitted",
                   help="what to draw (default: whitted)")
    r.add_argument("--structure", default=None, metavar="NAME",
                   help="acceleration structure (default: the library's, bvh8); for heatmap, "
                   "the one whose work is drawn")
    r.add_argument("--size", type=_size, default=None, metavar="WxH",
                   help="image size (default: the scene's camera, else 640x480)")
    r.add_argument("--threads", type=_count, default=0, metavar="N",
                   help="threads for build and tiles (default: 0 = all cores)")
    r.add_argument("--camera", default=None, metavar="VIEW",
                   help="the scene file's camera (default), outside (the benchmark's outside "
                   "view), inside (the interior view of sibenik or crytek_sponza), framing (the "
                   "object fills the frame), auto (inside where known, else framing) or "
                   "eye/target as --camera=ex,ey,ez/tx,ty,tz")
    r.add_argument("--samples", type=_positive, default=None, metavar="N",
                   help="camera samples per pixel (default: 1; path: 16); radiosity: rays "
                   f"per patch for the view factors (default: {RADIOSITY_SAMPLES})")
    r.add_argument("--light-samples", type=_count, default=16, metavar="N",
                   help="whitted: shadow rays per diffuse hit to the area lights (default: 16)")
    r.add_argument("--ao-samples", type=_positive, default=16, metavar="N",
                   help="ao: occlusion rays per pixel (default: 16)")
    r.add_argument("--ao-radius", type=_positive_cost, default=None, metavar="R",
                   help="ao: occluders count within this distance (default: 10%% of the "
                   "scene's largest side)")
    r.add_argument("--max-depth", type=_positive, default=None, metavar="N",
                   help="bounces (default: whitted 6, path 8)")
    r.add_argument("--exposure", type=float, default=0.0, metavar="STOPS",
                   help="whitted, path: scale the image by 2^STOPS before tone mapping")
    r.add_argument("--counter", choices=["nodes", "boxes", "triangles"], default="nodes",
                   help="heatmap: what to count per ray (default: nodes visited)")
    r.add_argument("--seed", type=_count, default=0, metavar="S",
                   help="random seed (the image is the same for any thread count)")
    r.add_argument("--linear", default=None, metavar="FILE",
                   help="also write the linear values (.exr or .npy): radiance, AO, distance, "
                   "normals or the counters per pixel")
    r.add_argument("--progressive", action="store_true",
                   help="path: rewrite the PNG after each pass of samples")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    rad = r.add_argument_group("radiosity (--mode radiosity)")
    _add_patch_options(rad, RADIOSITY_SAMPLES, "", False, GROUPS_FILE_HELP + " (default: "
                       "automatic patches, see --patch-grid)", common=False)
    rad.add_argument("--patch-grid", type=_positive, default=8, metavar="K",
                     help="without --groups: a patch is the triangles in one cell of a K^3 "
                     "grid over the bounding box whose normals share a dominant axis and "
                     "sign (default: 8)")
    rad.add_argument("--emission", default=None, metavar="FILE",
                     help="emission of each patch in group id order (a file like --groups'); "
                     "default: the benchmark light's irradiance times the reflectance")
    rad.add_argument("--reflectance", type=_reflectance, default=0.7, metavar="R",
                     help="reflectance of every patch, 0 <= R < 1 (default: 0.7)")

    st = sub.add_parser("stats", help="tree quality of each structure: SAH cost, EPO, shape",
                        description="Build each structure and print its build time, nodes, "
                        "leaves, depth, memory, SAH cost and EPO (in units of one ray/triangle "
                        "test, with the traversal and intersection costs given), the SAH's "
                        "predicted nodes and triangles per ray, and the leaf size histogram.")
    st.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)
    st.add_argument("--structure", action="append", default=None, metavar="NAME",
                    dest="structure_list", help="a structure to build (repeatable)")
    st.add_argument("--structures", type=_names, default=None, metavar="A,B",
                    help="comma-separated structures (default: every registered one but naive); "
                    "NAME+SOURCE builds NAME from the binary tree SOURCE, e.g. bvh8+bvh2.sbvh")
    st.add_argument("--threads", type=_count, default=0, metavar="N",
                    help="build threads (default: 0 = all cores)")
    st.add_argument("--json", default=None, metavar="FILE", help="also write every figure as JSON")
    st.add_argument("--no-progress", action="store_true",
                    help="no progress bar (it is shown on stderr when that is a terminal)")
    _add_build_options(st)

    b = sub.add_parser("bench", help="benchmark structures on the four ray kinds",
                       description="Build each structure and time it on the benchmark rays "
                       "(primary, shadow, diffuse, random; docs/benchmarks.md): median of "
                       "--repeat runs after a warm-up, at each thread count, with agreement "
                       "against naive and, with --compare, peers (Embree 4, Embree 3, "
                       "Mitsuba 3) measured in the same run, with each structure's ratio to "
                       "the fastest of them.")
    b.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)
    b.add_argument("--structures", type=_names, default=None, metavar="A,B",
                   help="comma-separated structures, NAME+SOURCE as for stats (default: all "
                   "registered ones, without naive "
                   "on scenes over 100k triangles)")
    b.add_argument("--kinds", type=_names, default=None, metavar="K,K",
                   help="comma-separated ray kinds (default: primary,shadow,diffuse,random)")
    b.add_argument("--repeat", type=_positive, default=5, metavar="N",
                   help="timed runs and builds per figure (default: 5)")
    b.add_argument("--threads", type=_thread_list, default=[1, 0], metavar="N,N",
                   help="comma-separated thread counts, 0 = all cores (default: 1,0)")
    b.add_argument("--size", type=_size, default=(1024, 768), metavar="WxH",
                   help="primary ray resolution; random rays are as many (default: 1024x768)")
    b.add_argument("--compare", type=_names, action="append", default=None, metavar="PEER",
                   help="also measure peers on the same rays (comma list or repeated): embree "
                   "(Embree 4 through embreex at 1 thread, and Embree 3 through the C++ driver "
                   "hitscan_embree3_peer, one ray at a time and in 16-ray packets, at every "
                   "thread count; the driver is found through $HITSCAN_EMBREE3_PEER or in "
                   "build/release/bench), mitsuba (Mitsuba 3, llvm_ad_rgb, at every thread "
                   "count), tinybvh (BVH4_CPU and BVH8_CPU, BuildHQ and Build, single rays, "
                   "through hitscan_tinybvh_peer: $HITSCAN_TINYBVH_PEER or build/release/"
                   "bench); a peer that is missing is reported as not measured, with why")
    b.add_argument("--embree3-quality", type=_names, default=["medium"], metavar="Q,Q",
                   help="build qualities of the Embree 3 peer, each measured in the same run "
                   "(comma list of low, medium, high; default: medium, Embree's default; high "
                   "adds spatial splits, as Mitsuba 3 builds): --embree3-quality medium,high")
    b.add_argument("--camera", default="auto", metavar="VIEW",
                   help="auto (default: inside for sibenik and crytek_sponza, else framing), "
                   "framing (the object fills the frame, seen from the outside view's "
                   "direction), inside, outside (the view from outside the bounding box, "
                   "where most rays miss) or eye/target as --camera=ex,ey,ez/tx,ty,tz")
    b.add_argument("--json", default=None, metavar="FILE", help="also write every figure as JSON")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="also trace each ray kind through a Dask cluster (the first structure, "
                   "--chunk rays per task) against the same rays in-process: " + SCHEDULER_HELP)
    b.add_argument("--chunk", type=_positive, default=65536, metavar="N",
                   help="rays per task with --scheduler (default: 65536)")
    b.add_argument("--no-progress", action="store_true",
                   help="no progress bar (it is shown on stderr when that is a terminal)")
    _add_build_options(b)

    pl = sub.add_parser("plot", help="figures (cost: the cost model against the clock; tree: "
                        "a tree's boxes; bench: MRays/s of bench files)",
                        description="Draw a figure (matplotlib) and print the figures behind "
                        "it.")
    plots = pl.add_subparsers(dest="figure", metavar="FIGURE", required=True,
                              parser_class=_Parser)
    c = plots.add_parser("cost", help="predicted against measured time per ray",
                         description="Bench each scene at 1 thread (or read --bench files), "
                         "fit per-operation costs (ns per ray, node, triangle) for each kernel "
                         "family on the counted work, predict each structure's time per ray "
                         "from its tree (SAH counts) and draw predicted against measured, one "
                         "point per structure and ray kind; print the tables and the "
                         "correlations (hitscan.cost_model).")
    c.add_argument("scenes", nargs="*", metavar="SCENE",
                   help='mesh files (PLY, OBJ, GLB, STL, OFF, ...) or "bunny", the bundled '
                   "bunny; none are needed with --bench")
    c.add_argument("-o", "--output", default="cost.png", metavar="PNG",
                   help="output figure (default: cost.png)")
    c.add_argument("--structures", type=_names, default=None, metavar="A,B",
                   help="comma-separated structures, NAME+SOURCE as for stats (default: as "
                   "bench; with --bench, every one in the files)")
    c.add_argument("--kinds", type=_names, default=None, metavar="K,K",
                   help="comma-separated ray kinds (default: primary,shadow,diffuse,random)")
    c.add_argument("--size", type=_size, default=(1024, 768), metavar="WxH",
                   help="primary ray resolution; random rays are as many (default: 1024x768)")
    c.add_argument("--repeat", type=_positive, default=5, metavar="N",
                   help="timed runs per figure (default: 5)")
    c.add_argument("--camera", default="outside", metavar="VIEW",
                   help="outside (default), inside (the interior view of sibenik or "
                   "crytek_sponza) or eye/target as --camera=ex,ey,ez/tx,ty,tz")
    c.add_argument("--bench", action="extend", nargs="+", default=None, metavar="FILE.json",
                   help="also (or instead of benching SCENEs) read bench results: the JSON of "
                   "hitscan bench --json (with 1-thread rows) or of hitscan plot cost --json")
    c.add_argument("--costs", default=None, metavar="FILE",
                   help="per-operation costs from FILE (written by --save-costs) instead of "
                   "fitting them")
    c.add_argument("--save-costs", default=None, metavar="FILE",
                   help="write the costs used, with this machine's description, as JSON")
    c.add_argument("--json", default=None, metavar="FILE",
                   help="also write the points, costs, correlations and bench results as JSON")
    c.add_argument("--no-progress", action="store_true",
                   help="no progress bar (it is shown on stderr when that is a terminal)")

    tr = plots.add_parser("tree", help="the boxes of a tree's levels over the mesh",
                          description="Build SCENE with --structure and draw, one panel per "
                          "level, the boxes of the nodes at that depth (root = 0) over the mesh "
                          "projected along --axis, the leaves above it faded; a last panel "
                          "colours the leaves by triangle count. With --slice, the boxes the "
                          "plane cuts, over the mesh's cross-section. Any tree structure "
                          "(bvh2.*, bvh4, bvh8, kdtree.sah, octree).")
    tr.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)
    tr.add_argument("--structure", default="bvh2.binned", metavar="NAME",
                    help="structure with a stored tree (default: bvh2.binned)")
    tr.add_argument("-o", "--output", default="tree.png", metavar="PNG",
                    help="output figure (default: tree.png)")
    tr.add_argument("--levels", type=_plot_levels, default=None, metavar="L,L|A-B",
                    help="depths to draw, e.g. 1,2,4,8 or 0-5 (default: four from 1 to the "
                    "deepest)")
    tr.add_argument("--axis", type=_plot_axis, default=None, metavar="x|y|z",
                    help="projection axis (default: the mesh's smallest extent)")
    tr.add_argument("--slice", type=_plot_slice, default=None, metavar="AXIS=C",
                    help="a 2D slice instead of a projection, e.g. z=0.3: the boxes the plane "
                    "cuts and the mesh's cross-section")
    tr.add_argument("--size", type=_size, default=None, metavar="WxH",
                    help="figure size in pixels (default: from the panels)")
    tr.add_argument("--max-leaf-size", type=_positive, default=None, metavar="N",
                    help="max triangles per leaf (default: the structure's)")

    bp = plots.add_parser("bench", help="MRays/s of hitscan bench --json files as bars",
                          description="Draw the MRays/s of each structure and peer in bench "
                          "files (the JSON of hitscan bench --json) as grouped bars: one "
                          "panel per file and thread count, a group per ray kind, Embree and "
                          "other peers hatched.")
    bp.add_argument("bench", nargs="+", metavar="BENCH.json",
                    help="JSON files written by hitscan bench --json")
    bp.add_argument("-o", "--output", default="bench.png", metavar="PNG",
                    help="output figure (default: bench.png)")
    bp.add_argument("--size", type=_size, default=None, metavar="WxH",
                    help="figure size in pixels (default: from the panels)")
    bp.add_argument("--log", action="store_true",
                    help="log MRays/s axis (default: when a panel spans more than 30x)")

    dy = plots.add_parser("dynamic", help="a deforming scene's updates, per frame and policy",
                          description="Draw the result of python -m hitscan.bench.dynamic "
                          "--json: update time, SAH growth and closest-hit speed per frame, "
                          "one line per update policy (refit only, rebuild always, auto), "
                          "rebuilds marked.")
    dy.add_argument("dynamic", metavar="DYNAMIC.json",
                    help="JSON written by python -m hitscan.bench.dynamic --json")
    dy.add_argument("-o", "--output", default="dynamic.png", metavar="PNG",
                    help="output figure (default: dynamic.png)")
    dy.add_argument("--size", type=_size, default=None, metavar="WxH",
                    help="figure size in pixels (default: from the panels)")

    vf = sub.add_parser("viewfactor", help="view factors between groups of triangles",
                        description="Monte Carlo view factors F[i, j] between the patches "
                        "given by --groups (the share of what patch i emits diffusely that "
                        "reaches patch j first), with a standard error per entry, written "
                        "as CSV (rows and columns in group id order); prints the "
                        "reciprocity (A_i F_ij = A_j F_ji) and closure (rows summing to 1 "
                        "in a closed enclosure) checks, which are reported, not enforced.")
    vf.add_argument("scene", nargs="?", default=DEFAULT_SCENE, metavar="SCENE", help=SCENE_HELP)
    vf.add_argument("-o", "--output", default="viewfactors.csv", metavar="CSV",
                    help="view factor matrix (default: viewfactors.csv)")
    vf.add_argument("--stderr-out", default=None, metavar="CSV",
                    help="standard errors (default: beside --output, NAME.stderr.csv)")
    _add_patch_options(vf, _default_samples(), "samples per entry: rays from each patch "
                       "(rays) or point pairs per pair of patches (area); with "
                       f"--target-stderr, the most (default: {_default_samples():,})", True,
                       GROUPS_FILE_HELP)
    vf.add_argument("--target-stderr", type=_positive_cost, default=None, metavar="X",
                    help="add samples until every standard error is below X (or --samples "
                    "is reached)")
    vf.add_argument("--method", choices=["rays", "area"], default="rays",
                    help="rays (default): cosine-distributed rays, robust everywhere; area: "
                    "point pairs, more precise for separated patches, unreliable for "
                    "patches sharing an edge")
    vf.add_argument("--threads", type=_count, default=0, metavar="N",
                    help="threads for build and queries (default: 0 = all cores)")
    vf.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="compute the samples on a Dask cluster (the result is the one of a "
                    "single machine for the same seed): " + SCHEDULER_HELP)

    info.set_defaults(run=_cmd_info)
    bu.set_defaults(run=_cmd_build)
    r.set_defaults(run=_cmd_render)
    st.set_defaults(run=_cmd_stats)
    b.set_defaults(run=_cmd_bench)
    c.set_defaults(run=_cmd_plot_cost)
    tr.set_defaults(run=_cmd_plot_tree)
    bp.set_defaults(run=_cmd_plot_bench)
    dy.set_defaults(run=_cmd_plot_dynamic)
    vf.set_defaults(run=_cmd_viewfactor)
    return p


def _default_samples() -> int:
    from .radiometry.viewfactor import DEFAULT_SAMPLES

    return DEFAULT_SAMPLES


def _load(path):
    """The mesh of a mesh file, or of a saved scene."""
    saved = _open_saved(path)
    if saved is not None:
        return saved[1].mesh
    from .io import load

    return load(path)


def _open_saved(path):
    """(label, scene, seconds) for a saved scene (hitscan build -o), None for anything else:
    the scene as it was built, measured and drawn without a build."""
    from .api import is_saved_scene, open_scene

    if not is_saved_scene(path):
        return None
    start = time.perf_counter()
    scene = open_scene(path)
    return f"{scene.structure} (saved)", scene, time.perf_counter() - start


def _cmd_build(args) -> int:
    from .api import build

    if args.structure is not None:
        _check_structures("build", [args.structure], sources=False)
    options = _build_options("build", args)
    if args.structure is not None:
        options["structure"] = args.structure
    mesh = _load(args.scene)
    start = time.perf_counter()
    scene = build(mesh, threads=args.threads, **options)
    seconds = time.perf_counter() - start
    scene.save(args.output)
    print(f"built {scene.structure} over {mesh.triangle_count:,} triangles in {seconds:.3f} s; "
          f"wrote {args.output} ({os.path.getsize(args.output) / 2**20:.1f} MiB)")
    return 0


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
    from .api import build
    from .render.camera import parse_viewpoint
    from .render.renderer import render_timed, save_linear, save_png
    from .render.scene_file import load_scene
    from .render.world import World

    if args.structure is not None:
        _check_structures("render", [args.structure], sources=False)
    if args.linear and os.path.splitext(args.linear)[1].lower() not in (".exr", ".npy"):
        raise UsageError(f"render: --linear {args.linear!r}: expected a .exr or .npy file name")
    viewpoint = None if args.camera is None else parse_viewpoint(args.camera, args.scene)
    saved = _open_saved(args.scene)
    if saved:
        from .render.scene_file import scene_from_mesh

        stem = os.path.splitext(os.path.basename(str(args.scene)))[0]
        desc = scene_from_mesh(saved[1].mesh, stem, str(args.scene))
    else:
        desc = load_scene(args.scene)
    if viewpoint is None and args.camera == "outside":
        desc.camera = None
    progress = sys.stderr.isatty() and not args.no_progress
    start = time.perf_counter()
    if saved and args.structure in (None, saved[1].structure):
        scene, build_s = saved[1], saved[2]  # the saved tree: opened, not built
    else:
        scene = build(desc.mesh, structure=args.structure, threads=args.threads,
                      progress=progress)
        build_s = time.perf_counter() - start
    if isinstance(viewpoint, str):  # auto, framing: placed with the mesh (probes through scene)
        from .render.camera import resolve_viewpoint

        w, h = args.size or (640, 480)
        viewpoint, _ = resolve_viewpoint(desc.mesh, viewpoint, args.scene, w, h, scene)
    world = World(desc, scene)
    w, h = args.size or (None, None)
    values = _patch_radiosity(args, scene, viewpoint) if args.mode == "radiosity" else None

    def write(res):
        save_png(res.image, args.output)

    res = render_timed(world, w, h, viewpoint, mode=args.mode, samples=args.samples,
                       light_samples=args.light_samples, ao_samples=args.ao_samples,
                       ao_radius=args.ao_radius, max_depth=args.max_depth,
                       exposure=args.exposure, counter=args.counter, threads=args.threads,
                       seed=args.seed, progress=progress, triangle_values=values,
                       on_pass=write if args.progressive else None)
    write(res)
    if args.linear:
        if res.linear is None:
            raise UsageError(f"render: --linear: mode {args.mode} has no linear values")
        save_linear(res.linear, args.linear)
    height, width = res.image.shape[:2]
    print(f"{args.output}: {width}x{height}, {args.mode}"
          f"{f', {res.samples} samples/pixel' if args.mode in ('whitted', 'ao', 'path') else ''}"
          f", {scene.structure}, {desc.mesh.triangle_count:,} triangles; "
          f"{'opened' if saved and scene is saved[1] else 'build'} {build_s:.3f} s; "
          f"{res.rays:,} rays in {res.seconds:.3f} s = "
          f"{res.rays / max(res.seconds, 1e-9) / 1e6:.2f} MRays/s")
    if res.query_seconds > 0:
        print(f"queries: {res.query_seconds:.3f} s of thread time "
              f"({res.rays / res.query_seconds / 1e6:.2f} MRays/s per thread); the rest is "
              "sampling and shading in numpy")
    if res.legend:
        print(f"colours: {res.legend}")
    return 0


def _patch_radiosity(args, scene, viewpoint):
    """Each triangle's patch radiosity for render --mode radiosity; prints what it solved."""
    from .render.camera import make_camera
    from .radiometry.radiosity import light_patches
    from .render.rays import light_position
    from .radiometry.viewfactor import grid_patches, read_groups

    mesh = scene.mesh
    groups = read_groups(args.groups) if args.groups else grid_patches(mesh, args.patch_grid)
    emission = light = None
    if args.emission:
        from .radiometry.viewfactor import read_values

        emission = read_values(args.emission, "emission")
    else:
        # The light's place depends on the view's direction only, not on the image size.
        light = light_position(mesh.bounds, make_camera(mesh.bounds, 4, 3, viewpoint))
    lit = light_patches(scene, groups, emission=emission, light=light,
                        reflectance=args.reflectance,
                        samples=args.samples or RADIOSITY_SAMPLES,
                        two_sided=args.two_sided, seed=args.seed,
                        progress=sys.stderr.isatty() and not args.no_progress)
    vf, result = lit.view_factors, lit.radiosity
    print(f"radiosity: {len(vf.labels):,} patches, view factors from {vf.samples:,} rays per "
          f"patch in {vf.seconds:.2f} s, {result.iterations} Gauss-Seidel sweeps")
    return lit.triangle_values


def _cmd_viewfactor(args) -> int:
    from .api import build
    from .radiometry.viewfactor import read_groups, view_factors

    if args.scheduler:
        _local_workers(args.scheduler, "viewfactor")
    groups = read_groups(args.groups)
    mesh = _load(args.scene)
    scene = build(mesh, threads=args.threads,
                  progress=sys.stderr.isatty() and not args.no_progress)
    with contextlib.ExitStack() as stack:
        client = (stack.enter_context(_dask_client(args.scheduler, "viewfactor"))
                  if args.scheduler else None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            vf = view_factors(scene, groups, samples=args.samples,
                              target_stderr=args.target_stderr, method=args.method,
                              two_sided=args.two_sided, seed=args.seed,
                              progress=sys.stderr.isatty() and not args.no_progress,
                              client=client)
    for w in caught:
        print(f"hitscan: warning: {w.message}", file=sys.stderr)
    stderr_path = args.stderr_out or _beside(args.output, "stderr")
    header = (f"groups (rows: from, columns: to): {' '.join(map(str, vf.labels))}; "
              f"method {vf.method}, {vf.samples} samples per entry, "
              f"{'two' if vf.two_sided else 'one'}-sided, seed {args.seed}")
    import numpy as np

    np.savetxt(args.output, vf.F, fmt="%.8g", delimiter=",", header=f"view factors; {header}")
    np.savetxt(stderr_path, vf.stderr, fmt="%.3g", delimiter=",",
               header=f"standard errors of the view factors in {os.path.basename(args.output)}"
               f"; {header}")
    where = f" on the cluster at {args.scheduler}" if args.scheduler else ""
    print(f"{args.output}: {len(vf.labels)} x {len(vf.labels)} view factors, {vf.method}, "
          f"{vf.samples:,} samples per entry, {vf.seconds:.2f} s{where}; largest standard error "
          f"{vf.stderr.max():.2e} ({stderr_path})")
    print(vf.format_checks())
    return 0


def _local_workers(address: str, command: str) -> int | None:
    """N of --scheduler local:N (checked before any work starts), None for an address."""
    if not address.startswith("local:"):
        return None
    try:
        workers = int(address[len("local:"):])
    except ValueError:
        workers = 0
    if workers < 1:
        raise UsageError(f"{command}: --scheduler {address!r}: expected local:N with N >= 1")
    return workers


@contextlib.contextmanager
def _dask_client(address: str, command: str):
    """A Client of the scheduler at address, or of a LocalCluster for local:N."""
    from ._optional import require

    require("distributed", f"{command} --scheduler")
    from distributed import Client, LocalCluster

    workers = _local_workers(address, command)
    if workers is not None:
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(address)  # waits distributed.comm.timeouts.connect (30 s)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(f"{command}: cannot reach the Dask scheduler at {address!r}: "
                         f"{exc}") from None
    with client:
        yield client


def _beside(path: str, tag: str) -> str:
    """NAME.csv -> NAME.tag.csv (NAME.tag when there is no extension)."""
    stem, ext = os.path.splitext(path)
    return f"{stem}.{tag}{ext}"


def _write_json(path, result) -> None:
    with open(path, "w") as f:
        json.dump(result, f, indent=2)
    print(f"wrote {path}")


def _cmd_stats(args) -> int:
    from .bench.stats import collect, format_table

    names = list(dict.fromkeys((args.structure_list or []) + (args.structures or [])))
    if (args.structure_list is not None or args.structures is not None) and not names:
        raise UsageError("stats: --structure and --structures need at least one name")
    _check_structures("stats", names)
    options = _build_options("stats", args)
    saved = _open_saved(args.scene)
    mesh = saved[1].mesh if saved else _load(args.scene)
    opened = {saved[0]: saved[1:]} if saved else None
    result = collect(mesh, names or None, options, threads=args.threads,
                     name=os.path.basename(str(args.scene)),
                     progress=sys.stderr.isatty() and not args.no_progress, opened=opened)
    print(format_table(result))
    if args.json:
        _write_json(args.json, result)
    return 0


def _cmd_bench(args) -> int:
    from .bench import (EMBREE3_QUALITIES, PEERS, default_structures, embree3_status,
                        embree_status, format_tables, mitsuba_status, run_bench, tinybvh_status)
    from .render.camera import NAMED_VIEWPOINTS, parse_viewpoint
    from .render.rays import KINDS

    _check_structures("bench", args.structures or [])
    _check_kinds("bench", args.kinds or [])
    if args.scheduler:
        _local_workers(args.scheduler, "bench")
    if args.structures == [] or args.kinds == []:
        raise UsageError("bench: --structures and --kinds need at least one name")
    options = _build_options("bench", args)
    viewpoint = parse_viewpoint(args.camera, args.scene)
    compare = list(dict.fromkeys(p for group in args.compare or [] for p in group))
    for peer in compare:
        if peer not in PEERS:
            raise UsageError(f"bench: unknown peer {peer!r} in --compare; expected some of "
                             f"{', '.join(PEERS)}")
    if args.compare is not None and not compare:
        raise UsageError("bench: --compare needs at least one peer")
    qualities = list(dict.fromkeys(args.embree3_quality))
    for q in qualities:
        if q not in EMBREE3_QUALITIES:
            raise UsageError(f"bench: unknown build quality {q!r} in --embree3-quality; "
                             f"expected some of {', '.join(EMBREE3_QUALITIES)}")
    if not qualities:
        raise UsageError("bench: --embree3-quality needs at least one quality")
    saved = _open_saved(args.scene)
    mesh = saved[1].mesh if saved else _load(args.scene)
    # A saved scene is measured as it was built, alone unless --structures names others.
    structures = args.structures or ([] if saved else default_structures(mesh))
    if "embree" in compare:
        ok, why = embree_status()
        if not ok:
            print(f"hitscan: warning: {why}; continuing without Embree 4", file=sys.stderr)
        ok, why, _ = embree3_status()
        if not ok:
            print(f"hitscan: warning: Embree 3: {why}; continuing without Embree 3",
                  file=sys.stderr)
    if "mitsuba" in compare:
        ok, why = mitsuba_status()
        if not ok:
            print(f"hitscan: warning: {why}; continuing without Mitsuba", file=sys.stderr)
    if "tinybvh" in compare:
        ok, why, _ = tinybvh_status()
        if not ok:
            print(f"hitscan: warning: tinybvh: {why}; continuing without tinybvh",
                  file=sys.stderr)
    start = time.perf_counter()
    result = run_bench(mesh, structures, args.kinds or KINDS,
                       args.repeat, args.threads, False, args.size,
                       progress=sys.stderr.isatty() and not args.no_progress,
                       camera=args.camera.strip() if args.camera.strip() in NAMED_VIEWPOINTS
                       else viewpoint,  # a name, so that the JSON records which one was asked
                       name=os.path.basename(str(args.scene)), build_options=options,
                       compare=compare, embree3_quality=qualities,
                       opened={saved[0]: saved[1:]} if saved else None)
    if args.scheduler:
        result["cluster"] = _bench_cluster(
            args, mesh, structures, saved,
            args.camera.strip() if args.camera.strip() in NAMED_VIEWPOINTS else viewpoint)
    result["wall_seconds"] = time.perf_counter() - start
    print(format_tables(result))
    if args.scheduler:
        print(_format_cluster(result["cluster"]))
    print(f"\nbench took {result['wall_seconds']:.1f} s")
    if args.json:
        _write_json(args.json, result)
    return 0


def _bench_cluster(args, mesh, structures, saved, viewpoint) -> dict:
    """Each ray kind of the bench traced in-process and through the cluster at --scheduler,
    with the first structure (the saved one for a saved scene)."""
    from .api import build
    from .bench import _median_seconds, cores, parse_structure
    from .bench.distributed import cluster_speeds
    from .render.camera import resolve_viewpoint
    from .render.rays import KINDS, make_rays

    if saved:
        scene = saved[1]
    else:
        structure, sources = parse_structure(structures[0])
        scene = build(mesh, structure=structure, **{**_build_options("bench", args), **sources})
    view, _ = resolve_viewpoint(mesh, viewpoint, os.path.basename(str(args.scene)),
                                args.size[0], args.size[1], scene)
    ray_sets = make_rays(mesh, scene, args.size[0], args.size[1], args.kinds or KINDS, view)
    rows = []
    with _dask_client(args.scheduler, "bench") as client:
        workers = len(client.scheduler_info()["workers"])
        for kind, rs in ray_sets.items():
            local = _median_seconds(lambda: rs.trace(scene, 0), args.repeat)
            c = cluster_speeds(scene, client, rs.origins, rs.directions, rs.tmax, rs.query,
                               [args.chunk], args.repeat)
            rows.append({"kind": kind, "rays": len(rs), "local_mrays": len(rs) / local / 1e6,
                         "cluster_mrays": c["rows"][0]["mrays"],
                         "ship_seconds": c["ship_seconds"]})
    return {"scheduler": args.scheduler, "workers": workers, "chunk": args.chunk,
            "structure": scene.structure, "local_threads": cores(), "rows": rows}


def _format_cluster(c: dict) -> str:
    lines = [f"\nthrough the Dask cluster at {c['scheduler']} ({c['workers']} workers, "
             f"{c['structure']}, chunks of {c['chunk']:,} rays shipped from here) against "
             f"in-process on {c['local_threads']} threads, MRays/s",
             f"{'kind':<10}{'rays':>10}{'in-process':>12}{'cluster':>10}{'ratio':>8}"]
    for r in c["rows"]:
        lines.append(f"{r['kind']:<10}{r['rays']:>10,}{r['local_mrays']:>12.2f}"
                     f"{r['cluster_mrays']:>10.2f}{r['cluster_mrays'] / r['local_mrays']:>8.2f}")
    return "\n".join(lines)


def _check_kinds(command: str, kinds) -> None:
    from .render.rays import KINDS

    for k in kinds:
        if k not in KINDS:
            raise UsageError(f"{command}: unknown ray kind {k!r}; expected some of "
                             f"{', '.join(KINDS)}")


def _cmd_plot_cost(args) -> int:
    from .bench import cost_model
    from .bench import default_structures, run_bench
    from .render.camera import parse_viewpoint
    from .plot import cost_figure
    from .render.rays import KINDS

    command = "plot cost"
    if not args.scenes and not args.bench:
        raise UsageError(f"{command}: give at least one SCENE or --bench FILE")
    if args.structures == [] or args.kinds == []:
        raise UsageError(f"{command}: --structures and --kinds need at least one name")
    _check_structures(command, args.structures or [])
    _check_kinds(command, args.kinds or [])
    results = [r for path in args.bench or [] for r in cost_model.read_bench(path)]
    costs, costs_file = cost_model.load_costs(args.costs) if args.costs else (None, None)
    viewpoints = [parse_viewpoint(args.camera, s) for s in args.scenes]  # before any bench
    for scene, viewpoint in zip(args.scenes, viewpoints):
        mesh = _load(scene)
        results.append(run_bench(
            mesh, args.structures or default_structures(mesh), args.kinds or KINDS,
            args.repeat, (1,), False, args.size, camera=viewpoint,
            progress=sys.stderr.isatty() and not args.no_progress,
            name=os.path.basename(str(scene))))
    analysis = cost_model.analyse(results, costs, costs_file, args.structures, args.kinds)
    print(cost_model.format_report(analysis, args.costs))
    cost_figure(analysis, args.output)
    print(f"wrote {args.output}")
    if args.save_costs:
        cost_model.save_costs(args.save_costs, analysis["costs"],
                              (costs_file or {}).get("fitted_on", analysis["scenes"]))
        print(f"wrote {args.save_costs}")
    if args.json:
        _write_json(args.json, {**analysis, "bench": results})
    return 0


def _plot_parse(parse, text):
    try:
        return parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _plot_levels(text: str) -> list[int]:
    from .plot import parse_levels

    return _plot_parse(parse_levels, text)


def _plot_axis(text: str) -> int:
    from .plot import parse_axis

    return _plot_parse(parse_axis, text)


def _plot_slice(text: str) -> tuple[int, float]:
    from .plot import parse_slice

    return _plot_parse(parse_slice, text)


def _cmd_plot_tree(args) -> int:
    from .plot import save_figure, tree_figure

    options = {} if args.max_leaf_size is None else {"max_leaf_size": args.max_leaf_size}
    fig = tree_figure(_load(args.scene), structure=args.structure, levels=args.levels,
                      axis=args.axis, slice=args.slice, size_px=args.size, _where="plot tree",
                      **options)
    save_figure(fig, args.output)
    print(f"wrote {args.output}")
    return 0


def _cmd_plot_bench(args) -> int:
    from .plot import bench_figure, save_figure

    fig = bench_figure(args.bench, size_px=args.size, log=True if args.log else None,
                       _where="plot bench")
    save_figure(fig, args.output)
    print(f"wrote {args.output}")
    return 0


def _cmd_plot_dynamic(args) -> int:
    from .bench.dynamic import format_dynamic
    from .plot import dynamic_figure, save_figure

    try:
        result = json.loads(open(args.dynamic).read())
        rows = result["rows"]
    except (ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"plot dynamic: {args.dynamic} is not a hitscan.bench.dynamic "
                         f"result ({exc})") from None
    if not rows:
        raise UsageError(f"plot dynamic: {args.dynamic} has no frames")
    fig = dynamic_figure(result, size_px=args.size)
    save_figure(fig, args.output)
    print(format_dynamic(result))
    print(f"wrote {args.output}")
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
