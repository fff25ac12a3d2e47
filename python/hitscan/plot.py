"""Figures of `hitscan plot`: `cost` draws the cost model's predicted time per ray against the
measured one (the lecture's "modèle vs temps" figure), one panel per scene and one for the
counts; `tree` draws the boxes of a tree's levels over the projected mesh (or a slice of
both); `bench` draws the MRays/s of `hitscan bench --json` files as grouped bars.

matplotlib is imported only here and only when a figure is drawn, through its Agg canvas
(no pyplot, so no global backend is chosen for the caller).
"""

from __future__ import annotations

import numpy as np

from ._optional import require

require("matplotlib", "hitscan.plot (figures)")

#: Marker per ray kind (colour is per structure).
KIND_MARKERS = {"primary": "o", "shadow": "s", "diffuse": "^", "random": "D"}
PANEL_INCHES = 4.2
PANELS_PER_ROW = 4


def _figure(panels: int, panel_inches=(PANEL_INCHES, PANEL_INCHES), extra=(2.2, 1.0),
            per_row: int = PANELS_PER_ROW, size_px=None, dpi: float = 110):
    """A figure of `panels` axes, per_row to a row; size_px (width, height) in pixels at dpi
    overrides the size made of panel_inches per panel plus extra for legends and titles."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cols = min(panels, per_row)
    rows = -(-panels // cols)
    size = ((size_px[0] / dpi, size_px[1] / dpi) if size_px else
            (panel_inches[0] * cols + extra[0], panel_inches[1] * rows + extra[1]))
    fig = Figure(figsize=size, dpi=dpi, layout="constrained")
    fig.hitscan_size_px = size_px  # save_figure keeps a size asked for, else crops to the art
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[panels:]:
        ax.set_visible(False)
    return fig, axes[:panels]


def _log_panel(ax, xs, ys, title: str, xlabel: str, ylabel: str) -> None:
    """Log-log axes over the points with the diagonal y = x."""
    vals = np.array([v for v in (*xs, *ys) if v and v > 0])
    lo, hi = (vals.min() / 1.5, vals.max() * 1.5) if len(vals) else (0.1, 10)
    ax.plot([lo, hi], [lo, hi], color="0.6", lw=1, zorder=0)
    ax.set(xscale="log", yscale="log", xlim=(lo, hi), ylim=(lo, hi), title=title,
           xlabel=xlabel, ylabel=ylabel)
    ax.set_aspect("equal")
    ax.grid(True, which="major", color="0.9", lw=0.6)


def _r_text(c: dict) -> str:
    r = c["r_log"]
    return f"r(log) {r:.2f}" if r is not None else "r(log) -"


def cost_figure(analysis: dict, path) -> None:
    """Write the cost model figure of cost_model.analyse()'s result to path (PNG or any
    format matplotlib knows from the suffix)."""
    from matplotlib.lines import Line2D

    pts = [p for p in analysis["points"] if p["modelled"]]
    structures = list(dict.fromkeys(p["structure"] for p in pts))
    kinds = list(dict.fromkeys(p["kind"] for p in pts))
    colours = {s: f"C{i % 10}" for i, s in enumerate(structures)}
    scenes = analysis["scenes"]
    fig, axes = _figure(len(scenes) + 1)
    for ax, scene in zip(axes, scenes):
        mine = [p for p in pts if p["scene"] == scene]
        for p in mine:
            ax.scatter(p["predicted_ns"], p["measured_ns"], marker=KIND_MARKERS[p["kind"]],
                       color=colours[p["structure"]], s=36, alpha=0.85, linewidths=0)
        corr = analysis["correlations_by_scene"][scene]["all"]["time"]
        _log_panel(ax, [p["predicted_ns"] for p in mine], [p["measured_ns"] for p in mine],
                   f"{scene}\n{_r_text(corr)}", "predicted ns per ray", "measured ns per ray")

    ax = axes[-1]  # counts: filled nodes, open triangles
    for p in pts:
        m, c = KIND_MARKERS[p["kind"]], colours[p["structure"]]
        ax.scatter(p["predicted_nodes"], p["measured_nodes"], marker=m, color=c, s=30,
                   alpha=0.85, linewidths=0)
        ax.scatter(p["predicted_triangles"], p["measured_triangles"], marker=m, s=30,
                   facecolors="none", edgecolors=c, linewidths=1)
    corr = analysis["correlations"]["all"]
    _log_panel(ax, [p[k] for p in pts for k in ("predicted_nodes", "predicted_triangles")],
               [p[k] for p in pts for k in ("measured_nodes", "measured_triangles")],
               f"work per ray, every scene\nnodes (filled) {_r_text(corr['nodes'])}\n"
               f"triangles (open) {_r_text(corr['triangles'])}", "predicted", "measured")

    handles = [Line2D([], [], ls="", marker="o", color=colours[s], label=s) for s in structures]
    handles += [Line2D([], [], ls="", marker=KIND_MARKERS[k], color="0.3", label=k)
                for k in kinds]
    handles.append(Line2D([], [], color="0.6", lw=1, label="predicted = measured"))
    fig.legend(handles=handles, loc="outside right upper", frameon=False)
    all_time = analysis["correlations"]["all"]["time"]
    held = [f"one {by} out {_r_text(h['out_of_sample']['time'])}"
            for by, h in (analysis.get("out_of_sample") or {}).items() if h is not None]
    fig.suptitle("cost model vs time at 1 thread: " + _r_text(all_time) + " over "
                 f"{all_time['points']} points (costs {analysis['costs_source']})"
                 + ("\nout of sample (costs fitted without what is predicted): "
                    + ", ".join(held) if held else ""))
    fig.savefig(path, dpi=110, bbox_inches="tight")  # equal aspect can push labels out


def save_figure(fig, path, dpi: float | None = None) -> None:
    """Write a figure of tree_figure() or bench_figure() to path (PNG, or any format
    matplotlib knows from the suffix) at the figure's dpi unless dpi is given: at exactly
    the size_px it was made with, else cropped to what is drawn (outside legends included)."""
    fixed = getattr(fig, "hitscan_size_px", None) is not None
    fig.savefig(path, dpi=dpi or fig.dpi, bbox_inches=None if fixed else "tight")


# ---- tree: the boxes of a tree's levels ------------------------------------------------------

AXES = "xyz"
#: Meshes with more triangles are drawn from a seeded random subset of this many.
MAX_DRAWN_TRIANGLES = 200_000
MESH_GREY = "0.82"


def parse_levels(text: str) -> list[int]:
    """"1,2,4,8", "0-5" or a mix ("0-2,6") as a sorted list of distinct depths; ValueError
    with the reason otherwise."""
    levels = set()
    for part in str(text).split(","):
        lo, dash, hi = part.strip().partition("-")
        try:
            a = int(lo)
            b = int(hi) if dash else a
        except ValueError:
            raise ValueError(f"{text!r}; expected depths or ranges like 1,2,4,8 or 0-5") from None
        if a < 0 or b < a:
            raise ValueError(f"{text!r}; expected depths >= 0 and ranges LOW-HIGH with "
                             "LOW <= HIGH")
        levels.update(range(a, b + 1))
    return sorted(levels)


def parse_axis(text) -> int:
    """"x", "y", "z" or 0, 1, 2 as an axis index; ValueError otherwise."""
    if isinstance(text, (int, np.integer)) and not isinstance(text, bool) and 0 <= text < 3:
        return int(text)
    if isinstance(text, str) and text.lower() in AXES:
        return AXES.index(text.lower())
    raise ValueError(f"{text!r}; expected x, y or z")


def parse_slice(text) -> tuple[int, float]:
    """"z=0.3" (or a tuple (axis, value)) as (axis index, coordinate); ValueError otherwise."""
    if isinstance(text, (tuple, list)) and len(text) == 2:
        axis, value = text
    else:
        axis, eq, value = str(text).partition("=")
        if not eq:
            raise ValueError(f"{text!r}; expected AXIS=COORDINATE, e.g. z=0.3")
    try:
        axis, value = parse_axis(axis.strip() if isinstance(axis, str) else axis), float(value)
    except ValueError:
        raise ValueError(f"{text!r}; expected AXIS=COORDINATE with AXIS x, y or z and a "
                         "number, e.g. z=0.3") from None
    if not np.isfinite(value):
        raise ValueError(f"{text!r}; expected a finite coordinate")
    return axis, value


def _plane_axes(axis: int) -> tuple[int, int]:
    """The two axes drawn (horizontal, vertical) when looking along `axis`."""
    return tuple(a for a in range(3) if a != axis)


def _rects(lower: np.ndarray, upper: np.ndarray, axes) -> np.ndarray:
    """(K, 4, 2) rectangle corners of boxes projected onto the plane of `axes`."""
    u, v = axes
    x0, x1, y0, y1 = lower[:, u], upper[:, u], lower[:, v], upper[:, v]
    return np.stack([np.stack([x0, y0], 1), np.stack([x1, y0], 1), np.stack([x1, y1], 1),
                     np.stack([x0, y1], 1)], 1)


def _cross_section(vertices: np.ndarray, faces: np.ndarray, axis: int, value: float,
                   axes) -> np.ndarray:
    """(S, 2, 2) segments where the triangles cross the plane x[axis] = value, in the plane's
    coordinates. Triangles lying in the plane are left out (they have no segment)."""
    tri = vertices[faces].astype(np.float64)  # (F, 3, 3)
    d = tri[:, :, axis] - value
    crosses = (d.min(1) < 0) & (d.max(1) > 0) | (np.count_nonzero(d == 0, 1) == 2)
    tri, d = tri[crosses], d[crosses]
    points = []
    for i, j in ((0, 1), (1, 2), (2, 0)):  # each edge: its crossing point or NaN
        di, dj = d[:, i:i + 1], d[:, j:j + 1]
        with np.errstate(divide="ignore", invalid="ignore"):  # edges lying in the plane
            p = tri[:, i] + di / (di - dj) * (tri[:, j] - tri[:, i])
        p[~(((di < 0) & (dj > 0)) | ((di > 0) & (dj < 0)) | (di == 0)).ravel()] = np.nan
        points.append(p[:, list(axes)])
    pts = np.stack(points, 1)  # (S, 3, 2), NaN rows for the edges that do not cross
    valid = ~np.isnan(pts[:, :, 0])
    first = np.argsort(~valid, axis=1, kind="stable")[:, :2]  # the crossing edges first
    segs = np.take_along_axis(pts, first[:, :, None], 1)
    return segs[valid.sum(1) >= 2]


def tree_panels(boxes, levels, axis: int | None = None, slice=None,
                bounds=None) -> list[dict]:
    """What tree_figure draws, without drawing: per level, {"level", "axes" (the two plane
    axes), "boxes" (K, 4, 2) rectangles of the nodes at that depth (cut by the slice plane
    when slice is given), "index" (their rows in boxes), "above" (rectangles of the leaves
    above that depth) and "above_index"}. boxes: a TreeBoxes; slice: (axis, value) or None;
    axis: the projection axis (default: the smallest extent of bounds, else of the root)."""
    if slice is not None:
        view = slice[0]
    elif axis is not None:
        view = axis
    else:
        lo, hi = (bounds if bounds is not None else (boxes.lower[0], boxes.upper[0]))
        view = int(np.argmin(np.asarray(hi, np.float64) - np.asarray(lo, np.float64)))
    axes = _plane_axes(view)
    keep = np.ones(len(boxes), bool)
    if slice is not None:  # boxes the plane cuts (a cell's face on the plane counts)
        keep = (boxes.lower[:, slice[0]] <= slice[1]) & (slice[1] <= boxes.upper[:, slice[0]])
    out = []
    for level in levels:
        at = np.flatnonzero(keep & (boxes.depth == level))
        above = np.flatnonzero(keep & boxes.leaf & (boxes.depth < level))
        out.append({"level": level, "axes": axes, "view_axis": view, "index": at,
                    "boxes": _rects(boxes.lower[at], boxes.upper[at], axes),
                    "above_index": above,
                    "above": _rects(boxes.lower[above], boxes.upper[above], axes)})
    return out


def _default_levels(deepest: int) -> list[int]:
    """Four levels spread from 1 to the deepest (fewer for shallow trees)."""
    if deepest <= 3:
        return list(range(0, deepest + 1))
    return sorted({int(round(x)) for x in np.linspace(1, deepest, 4)})


def tree_figure(scene_or_mesh, structure: str | None = None, levels=None, axis=None,
                slice=None, leaves: bool = True, size_px=None, dpi: float = 110,
                max_triangles: int = MAX_DRAWN_TRIANGLES, _where: str = "tree_figure()",
                **build_options):
    """A figure of a tree's levels: one panel per level, the boxes of the nodes at that
    depth outlined (a colour per box) over the mesh projected along `axis` (light grey), the
    leaves above that depth faded; with leaves=True a last panel colours every leaf by its
    triangle count.

    scene_or_mesh: a hitscan.Scene (its tree is drawn) or anything hitscan.build() takes (a
        Mesh, a trimesh, a file path, "bunny"), built with `structure` (default
        "bvh2.binned") and build_options.
    levels: depths (root = 0) as a list or a string "1,2,4,8" / "0-5"; default: four levels
        from 1 to the deepest.
    axis: projection axis "x", "y" or "z" (default: the mesh's smallest extent).
    slice: "z=0.3" or (axis, value): draw only the boxes the plane cuts, as rectangles in
        the plane, over the mesh's cross-section (segments) instead of its projection.
    size_px: (width, height) of the figure in pixels at dpi (default: from the panels).
    Raises HitscanError for structures without a tree, levels deeper than the tree and a
    slice plane outside the root box.
    """
    from matplotlib.collections import LineCollection, PolyCollection

    from ._core import HitscanError
    from .api import Scene, as_mesh, build

    def bad(message):
        return HitscanError(f"{_where}: {message}")

    try:
        levels = parse_levels(levels) if isinstance(levels, str) else levels
        axis = None if axis is None else parse_axis(axis)
        slice = None if slice is None else parse_slice(slice)
    except ValueError as exc:
        raise bad(str(exc)) from None
    if isinstance(scene_or_mesh, Scene):
        if structure is not None and structure != scene_or_mesh.structure:
            raise bad(f"structure = {structure!r} but the scene is a {scene_or_mesh.structure}")
        scene = scene_or_mesh
    else:
        scene = build(as_mesh(scene_or_mesh, where=_where), structure=structure or "bvh2.binned",
                      **build_options)
    boxes = scene.node_boxes()
    deepest = int(boxes.depth.max())
    levels = _default_levels(deepest) if levels is None else [int(x) for x in levels]
    if not levels:
        raise bad("no levels given")
    if max(levels) > deepest or min(levels) < 0:
        raise bad(f"level {max(levels)} is not in the {scene.structure} tree, whose levels "
                  f"are 0..{deepest}")
    if slice is not None and axis is not None and axis != slice[0]:
        raise bad(f"axis {AXES[axis]} and slice {AXES[slice[0]]}={slice[1]:g}: a slice is "
                  "viewed along its own axis")
    if slice is not None:
        lo, hi = boxes.lower[0, slice[0]], boxes.upper[0, slice[0]]
        if not lo <= slice[1] <= hi:
            raise bad(f"slice {AXES[slice[0]]}={slice[1]:g} misses the root box "
                      f"({AXES[slice[0]]} in [{lo:g}, {hi:g}])")

    mesh = scene.mesh
    panels = tree_panels(boxes, levels, axis, slice, mesh.bounds)
    axes = panels[0]["axes"]
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if slice is not None:
        mesh_art = _cross_section(vertices, faces, slice[0], slice[1], axes)
    else:
        if len(faces) > max_triangles:
            pick = np.random.default_rng(0).choice(len(faces), max_triangles, replace=False)
            faces = faces[np.sort(pick)]
        mesh_art = vertices[faces][:, :, list(axes)]

    n_panels = len(panels) + bool(leaves)
    root = _rects(boxes.lower[:1], boxes.upper[:1], axes)[0]
    span = root[2] - root[0]
    aspect = float(span[1] / span[0]) if span[0] > 0 else 1.0
    panel = (PANEL_INCHES, float(np.clip(PANEL_INCHES * aspect, 1.5, 2 * PANEL_INCHES)) + 0.5)
    # Rows evenly filled, as many as make the figure closest to 16:9.
    per_row = min((-(-n_panels // rows) for rows in range(1, n_panels + 1)),
                  key=lambda c: abs(np.log(c * panel[0] / (-(-n_panels // c) * panel[1]) / 1.8)))
    fig, ax_list = _figure(n_panels, panel, (1.2 if leaves else 0.2, 0.8), per_row, size_px,
                           dpi)
    pad = 0.02 * span

    def base(ax, title):
        if slice is not None:
            ax.add_collection(LineCollection(mesh_art, colors="0.45", linewidths=0.6,
                                             gid="mesh", zorder=1))
        else:
            ax.add_collection(PolyCollection(mesh_art, facecolors=MESH_GREY, edgecolors="none",
                                             gid="mesh", zorder=1))
        ax.set_xlim(root[0, 0] - pad[0], root[2, 0] + pad[0])
        ax.set_ylim(root[0, 1] - pad[1], root[2, 1] + pad[1])
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(AXES[axes[0]], fontsize=8)
        ax.set_ylabel(AXES[axes[1]], fontsize=8)
        ax.tick_params(labelsize=7)

    from matplotlib import colormaps

    cycle = colormaps["tab10"]
    for ax, p in zip(ax_list, panels):
        n = len(p["boxes"])
        extra = f" (+{len(p['above'])} leaves above)" if len(p["above"]) else ""
        cut = " cut" if slice is not None else ""
        base(ax, f"level {p['level']}: {n} box{'es' if n != 1 else ''}{cut}{extra}")
        lw = float(np.clip(2.5 / np.sqrt(max(n, 1)) * 4, 0.25, 1.6))
        if len(p["above"]):
            ax.add_collection(PolyCollection(p["above"], facecolors="none", edgecolors="0.55",
                                             linewidths=lw * 0.7, alpha=0.45,
                                             gid="leaves-above", zorder=2))
        colours = cycle(np.arange(n) % 10)
        ax.add_collection(PolyCollection(p["boxes"], facecolors="none", edgecolors=colours,
                                         linewidths=lw, gid="level-boxes", zorder=3))

    if leaves:
        from matplotlib.colors import Normalize

        ax = ax_list[-1]
        keep = boxes.leaf.copy()
        if slice is not None:
            keep &= ((boxes.lower[:, slice[0]] <= slice[1]) &
                     (slice[1] <= boxes.upper[:, slice[0]]))
        idx = np.flatnonzero(keep)
        rects = _rects(boxes.lower[idx], boxes.upper[idx], axes)
        counts = boxes.primitives[idx]
        # A few crowded leaves (coincident triangles) would squash the scale: clip at the
        # 99th percentile. Empty leaves (space subdivisions cut off empty space) are white.
        top = max(int(np.ceil(np.percentile(counts, 99))) if len(counts) else 1, 1)
        norm = Normalize(0, top)
        cmap = colormaps["viridis"]
        colours = cmap(norm(counts))
        colours[counts == 0] = (1, 1, 1, 1)
        empty = int((counts == 0).sum())
        base(ax, f"{len(idx):,} leaves by triangle count" + (f" ({empty:,} empty, white)"
                                                            if empty else ""))
        if slice is not None:  # cells of a slice tile the plane: fill them
            art = PolyCollection(rects, facecolors=colours, edgecolors="0.3", linewidths=0.2,
                                 alpha=0.75, gid="leaves", zorder=0.5)
        else:
            colours[counts == 0] = (0.75, 0.75, 0.75, 0.5)
            art = PolyCollection(rects, facecolors="none", edgecolors=colours, linewidths=0.4,
                                 gid="leaves", zorder=2)
        ax.add_collection(art)
        from matplotlib.cm import ScalarMappable

        fig.colorbar(ScalarMappable(norm, cmap), ax=ax, shrink=0.8, label="triangles per leaf",
                     extend="max" if top < int(counts.max(initial=0)) else "neither")

    what = (f"slice {AXES[slice[0]]} = {slice[1]:g}" if slice is not None else
            f"projected along {AXES[panels[0]['view_axis']]}")
    fig.suptitle(f"{scene.structure}: {len(boxes):,} nodes, {int(boxes.leaf.sum()):,} leaves, "
                 f"levels 0..{deepest}; {mesh.triangle_count:,} triangles, {what}", fontsize=10)
    return fig


# ---- bench: MRays/s as grouped bars ---------------------------------------------------------

BENCH_KINDS = ("primary", "shadow", "diffuse", "random")


def read_bench_results(source, where: str = "bench_figure()") -> list[dict]:
    """The bench results in a path (the JSON of `hitscan bench --json`, or of `hitscan plot
    cost --json` with its "bench" list) or in an already loaded dict. HitscanError naming
    the file when it cannot be read or holds no results."""
    import json

    from ._core import HitscanError

    if isinstance(source, dict):
        name, data = "a dict", source
    else:
        name = f"bench file {str(source)!r}"
        try:
            with open(source) as f:
                data = json.load(f)
        except OSError as exc:
            raise HitscanError(f"{where}: {name}: cannot read it: {exc.strerror or exc}"
                               ) from None
        except (ValueError, UnicodeDecodeError) as exc:
            raise HitscanError(f"{where}: {name}: not JSON ({exc})") from None
    results = data.get("bench") if isinstance(data, dict) and "bench" in data else [data]
    ok = isinstance(results, list) and results and all(
        isinstance(r, dict) and isinstance(r.get("results"), list) and r["results"]
        and all(isinstance(row, dict) and isinstance(row.get("mrays"), dict)
                and "structure" in row for row in r["results"]) for r in results)
    if not ok:
        raise HitscanError(f"{where}: {name}: no bench results in it (expected the JSON of "
                           "hitscan bench --json, with a results list of rows with mrays)")
    return results


def _is_peer(row: dict) -> bool:
    return row.get("peer") is not None


def bench_panels(results: list[dict]) -> list[dict]:
    """What bench_figure draws: one panel per scene result and thread count, {"scene",
    "threads", "kinds", "bars": [{"structure", "peer", "mrays": [per kind, None where not
    measured]}]}."""
    panels = []
    for res in results:
        rows = res["results"]
        kinds = [k for k in BENCH_KINDS if any(r["mrays"].get(k) for r in rows)]
        kinds += [k for k in dict.fromkeys(k for r in rows for k in r["mrays"])
                  if k not in kinds and any(r["mrays"].get(k) for r in rows)]
        counts = list(dict.fromkeys(r.get("threads") for r in rows))
        for t in counts:
            mine = [r for r in rows if r.get("threads") == t]
            mine = [r for r in mine if not _is_peer(r)] + [r for r in mine if _is_peer(r)]
            panels.append({
                "scene": res.get("scene") or "scene", "triangles": res.get("triangles"),
                "threads": t, "kinds": kinds,
                "bars": [{"structure": r["structure"], "peer": _is_peer(r),
                          "mrays": [r["mrays"].get(k) for k in kinds]} for r in mine]})
    return panels


def bench_figure(paths_or_dicts, size_px=None, dpi: float = 110, log=None,
                 _where: str = "bench_figure()"):
    """A figure of MRays/s from bench results: one panel per scene file and thread count,
    groups of bars per ray kind (primary, shadow, diffuse, random), one bar per structure,
    peers (Embree, Mitsuba) hatched in greys; each bar labelled with its value.

    paths_or_dicts: a path or dict, or a list of them (the JSON `hitscan bench --json`
        writes, or its loaded dict). log: a log axis (default: when a panel's bars span more
        than 30x, e.g. with naive). size_px: (width, height) in pixels at dpi.
    """
    from matplotlib.patches import Patch

    if isinstance(paths_or_dicts, (str, dict)) or hasattr(paths_or_dicts, "__fspath__"):
        paths_or_dicts = [paths_or_dicts]
    results = [r for src in paths_or_dicts for r in read_bench_results(src, _where)]
    panels = bench_panels(results)
    names = list(dict.fromkeys(b["structure"] for p in panels for b in p["bars"]))
    peers = {b["structure"] for p in panels for b in p["bars"] if b["peer"]}
    ours = [n for n in names if n not in peers]
    palette = [f"C{i}" for i in (0, 1, 2, 3, 4, 5, 6, 8, 9)]  # tab10 less its grey (peers')
    colours = {n: palette[i % len(palette)] for i, n in enumerate(ours)}
    greys = ["0.35", "0.55", "0.72", "0.85", "0.45", "0.65"]
    colours.update({n: greys[i % len(greys)] for i, n in enumerate(sorted(peers))})

    most = max(len(p["bars"]) * len(p["kinds"]) for p in panels)
    width = float(np.clip(0.16 * most + 1.5, 4.5, 14.0))
    per_row = max(1, int(16 // width))
    fig, axes = _figure(len(panels), (width, 3.6), (2.4, 0.6), per_row, size_px, dpi)
    for ax, p in zip(axes, panels):
        nb, kinds = len(p["bars"]), p["kinds"]
        step = 0.84 / max(nb, 1)
        values = [m for b in p["bars"] for m in b["mrays"] if m]
        use_log = log if log is not None else (
            bool(values) and max(values) / max(min(values), 1e-12) > 30)
        for i, b in enumerate(p["bars"]):
            x = np.arange(len(kinds)) - 0.42 + step * (i + 0.5)
            h = [m if m else 0.0 for m in b["mrays"]]
            bars = ax.bar(x, h, step * 0.92, color=colours[b["structure"]],
                          hatch="///" if b["peer"] else None,
                          edgecolor="0.2" if b["peer"] else "none", linewidth=0.4,
                          label=b["structure"], gid=f"bar:{b['structure']}")
            ax.bar_label(bars, labels=[f"{m:.3g}" if m else "" for m in b["mrays"]],
                         fontsize=5.5, rotation=90, padding=1.5)
        ax.set_xticks(range(len(kinds)), kinds, fontsize=8)
        if use_log:
            ax.set_yscale("log")
            if values:
                ax.set_ylim(min(values) / 2, max(values) * 8)
        elif values:
            ax.set_ylim(0, max(values) * 1.22)
        ax.set_ylabel("MRays/s", fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(True, axis="y", color="0.9", lw=0.6)
        ax.set_axisbelow(True)
        tri = f", {p['triangles']:,} triangles" if p.get("triangles") else ""
        th = p["threads"]
        ax.set_title(f"{p['scene']}{tri}, {th} thread{'s' if th != 1 else ''}", fontsize=9)
    handles = [Patch(facecolor=colours[n], label=n) for n in ours]
    handles += [Patch(facecolor=colours[n], hatch="///", edgecolor="0.2", label=f"{n} (peer)")
                for n in sorted(peers)]
    fig.legend(handles=handles, loc="outside right upper", frameon=False, fontsize=8)
    fig.suptitle("MRays/s per ray kind (higher is faster)", fontsize=10)
    return fig


# ---- dynamic: a deforming scene's updates ------------------------------------------------------

POLICY_STYLES = {"never": ("tab:red", "refit only"), "always": ("tab:blue", "rebuild always"),
                 "auto": ("tab:green", "auto")}


def dynamic_figure(source, size_px=None, dpi: float = 110):
    """The result of hitscan.bench.dynamic (a dict, or the path of its JSON) as a grid: one
    row per animation; update time, SAH growth and Mrays/s against the frame, a line per
    policy, rebuilt frames marked."""
    import json
    result = source if isinstance(source, dict) else json.loads(open(source).read())
    rows = result["rows"]
    animations = [a for a in ("wave", "explode") if any(r["animation"] == a for r in rows)]
    fig, axes = _figure(3 * len(animations), per_row=3, size_px=size_px, dpi=dpi,
                        panel_inches=(4.2, 3.2))
    panels = (("update_seconds", "update (ms)", 1e3, True), ("sah_growth", "SAH growth", 1, True),
              ("mrays", "closest hits (Mrays/s)", 1, False))
    for row, animation in enumerate(animations):
        for col, (key, label, scale, log) in enumerate(panels):
            ax = axes[3 * row + col]
            for policy, (colour, name) in POLICY_STYLES.items():
                rs = sorted((r for r in rows if r["animation"] == animation
                             and r["policy"] == policy and r["frame"] > 0),
                            key=lambda r: r["frame"])
                if not rs:
                    continue
                x = [r["frame"] for r in rs]
                y = [r[key] * scale for r in rs]
                ax.plot(x, y, color=colour, lw=1.4, label=name)
                rebuilt = [(xi, yi) for xi, yi, r in zip(x, y, rs) if r["rebuilt"]]
                if rebuilt and policy != "always":
                    ax.plot(*zip(*rebuilt), "o", color=colour, ms=4)
            ax.set(title=f"{animation}: {label}", xlabel="frame", ylabel=label)
            if log:
                ax.set_yscale("log")
            ax.grid(True, color="0.9", lw=0.6)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{result['scene']} ({result['triangles']:,} triangles), "
                 f"{result['rays']:,} rays per frame, {result['threads']} threads; dots: rebuilds")
    return fig
