"""Tree quality of each structure: SAH cost, EPO, predicted work per ray, shape (`hitscan stats`).

    result = collect(hitscan.load("bunny"), ["bvh2.median", "bvh2.binned"], {"bin_count": 32})
    print(format_table(result))

The SAH figures come from Scene.stats(); they are in units of one ray/triangle test, with the
traversal and intersection costs the build used (reported next to them).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from .._core import HitscanError
from .._optional import require
from ..api import BUILD_OPTIONS as api_build_options, build, presets
from ..api import structures as registered_structures
from ..progress import BuildBar

#: Build options that `hitscan stats` and `hitscan bench` pass on to hitscan.build().
BUILD_OPTIONS = ("preset", *api_build_options)

#: The quality figures of Scene.stats() that bench and stats report.
QUALITY_KEYS = ("kernel", "nodes", "leaves", "depth", "average_leaf_depth", "memory_bytes",
                "bytes_per_triangle", "traversal_cost", "intersection_cost", "sah_cost", "epo",
                "predicted_nodes_per_ray", "predicted_triangles_per_ray",
                "references_per_triangle", "leaf_size_histogram")


def default_structures() -> list[str]:
    """Every registered structure but naive (it has no tree to judge)."""
    return [s for s in registered_structures() if s != "naive"]


def parse_structure(spec: str) -> tuple[str, dict]:
    """A structure name, optionally followed by the binary trees it is made from:
    "bvh8+bvh2.sbvh" is bvh8 collapsed from bvh2.sbvh, "bvh8+bvh2.optimized+bvh2.sbvh" the
    same over an optimised SBVH. Returns (structure, the build options naming the sources)."""
    parts = spec.split("+")
    options = {}
    for made, source in zip(parts, parts[1:]):
        if made == "bvh2.optimized":
            options["optimize_from"] = source
        elif made in ("bvh4", "bvh8"):
            options["collapse_from"] = source
        else:
            raise HitscanError(f"structure {spec!r}: {made} is not made from another tree "
                               "(only bvh4, bvh8 and bvh2.optimized take a '+source')")
    known = registered_structures()
    bad = [p for p in parts if p not in known]
    if bad:
        raise HitscanError(f"structure {spec!r}: {bad[0]!r} is not registered; expected "
                           f"names from: {', '.join(known)}")
    return parts[0], options


def build_kwargs(options: dict | None) -> dict:
    """The options given (not None) among BUILD_OPTIONS, for hitscan.build(**kwargs)."""
    return {k: v for k, v in (options or {}).items() if k in BUILD_OPTIONS and v is not None}


def histogram_text(hist) -> str:
    """A leaf size histogram ([k] = leaves of k triangles) as "1:123 2:456", empty sizes left
    out; "-" when there are no leaves."""
    text = " ".join(f"{k}:{n}" for k, n in enumerate(hist) if n)
    return text or "-"


def quality(stats: dict) -> dict:
    """The QUALITY_KEYS of a Scene.stats() dict (the histogram as a plain list)."""
    out = {k: stats.get(k) for k in QUALITY_KEYS}
    out["leaf_size_histogram"] = [int(n) for n in stats.get("leaf_size_histogram") or []]
    return out


def costs_text(rows) -> str:
    """The SAH constants of rows (dicts with traversal_cost and intersection_cost), once if
    they are the same for all."""
    pairs = {(r["traversal_cost"], r["intersection_cost"]) for r in rows
             if r.get("traversal_cost") is not None}
    if len(pairs) == 1:
        ct, ci = pairs.pop()
        return f"traversal cost {ct:g}, intersection cost {ci:g}"
    return "traversal / intersection cost per structure: " + ", ".join(
        f"{r['structure']} {r['traversal_cost']:g}/{r['intersection_cost']:g}" for r in rows
        if r.get("traversal_cost") is not None)


def collect(mesh, structures=None, options: dict | None = None, threads: int = 0,
            name: str | None = None, progress: bool = False, opened: dict | None = None) -> dict:
    """Build each structure (default: default_structures()) with the same build options and
    return its build time and tree quality, JSON-ready.

    options: any of BUILD_OPTIONS (None values ignored), applied to every structure.
    progress: a bar over the structures on stderr, and one per stage of each build (tqdm).
    opened: {label: (scene, seconds)} of scenes read from saved files (hitscan.open), listed
    first, as they are, with their open time (build_seconds is the saved build's)."""
    opened = dict(opened or {})
    structures = list(default_structures() if structures is None and not opened
                      else structures or [])
    kwargs = build_kwargs(options)
    rows = []
    bar = None
    if progress:
        tqdm = require("tqdm", "stats progress bars").tqdm

        bar = tqdm(total=len(opened) + len(structures), desc="stats", unit="structure",
                   file=sys.stderr,
                   leave=False)
    for s in list(opened) + structures:
        if bar is not None:
            bar.set_description(f"stats: {s}")
        start = time.perf_counter()
        if s in opened:
            scene, wall = opened[s]
        else:
            structure, sources = parse_structure(s)
            scene = build(mesh, structure=structure, threads=threads, **{**kwargs, **sources},
                          progress=BuildBar("  ") if bar is not None else None)
            wall = time.perf_counter() - start
        start = time.perf_counter()
        if bar is not None:
            bar.set_description(f"stats: {s} EPO")
        st = scene.stats()  # the first call computes EPO
        row = {"structure": s, "build_seconds": st.get("build_seconds"),
               "build_wall_seconds": wall, "stats_seconds": time.perf_counter() - start,
               "options": {k: v for k, v in scene.options.items() if k != "structure"},
               **quality(st)}
        rows.append(row)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return {"scene": name, "triangles": mesh.triangle_count, "vertices": mesh.vertex_count,
            "build_options": kwargs, "preset": kwargs.get("preset", "balanced"),
            "preset_options": presets()[kwargs.get("preset", "balanced")],
            "threads": threads, "structures": rows}


def _fmt(x, digits: int = 3) -> str:
    """Three significant figures, without exponents for ordinary values; '-' for missing."""
    if x is None:
        return "-"
    if x == 0 or abs(x) >= 10 ** (digits - 1):
        return f"{x:,.0f}" if abs(x) >= 10000 else f"{x:.0f}"
    return f"{x:.{max(0, digits - 1 - int(np.floor(np.log10(abs(x)))))}f}"


def table(header, rows) -> list[str]:
    """Left-aligned first and last column (the last may be long text), right-aligned others."""
    cells = [header] + rows
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    last = len(header) - 1
    return ["  ".join(c.ljust(w) if i in (0, last) else c.rjust(w) for i, (c, w) in
                      enumerate(zip(r, widths))).rstrip() for r in cells]


def depth_text(row) -> str:
    return f"{row['depth']}/{row['average_leaf_depth']:.1f}" if row.get("nodes") else "-"


def format_table(result: dict) -> str:
    """collect()'s result as a plain-text table."""
    rows = result["structures"]
    given = ", ".join(f"{k} {v}" for k, v in result["build_options"].items() if k != "preset")
    lines = [f"scene {result['scene'] or '?'}: {result['triangles']:,} triangles; preset "
             f"{result['preset']}" + (f", {given}" if given else ""),
             f"SAH cost and EPO in units of one ray/triangle test ({costs_text(rows)}); "
             "predicted work per ray that crosses the root box, without early termination", ""]
    body = [[r["structure"], _fmt(r["build_seconds"]), f"{r['nodes']:,}", f"{r['leaves']:,}",
             depth_text(r), _fmt(r["bytes_per_triangle"]), _fmt(r["sah_cost"]), _fmt(r["epo"]),
             _fmt(r["predicted_nodes_per_ray"]), _fmt(r["predicted_triangles_per_ray"]),
             histogram_text(r["leaf_size_histogram"])] for r in rows]
    lines += table(["structure", "build s", "nodes", "leaves", "depth max/avg", "B/tri",
                    "SAH cost", "EPO", "pred nodes/ray", "pred tris/ray",
                    "leaf sizes (size:leaves)"], body)
    return "\n".join(lines)
