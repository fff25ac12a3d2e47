"""Figures of `hitscan plot`: `cost` draws the cost model's predicted time per ray against the
measured one (the lecture's "modèle vs temps" figure), one panel per scene and one for the
counts.

matplotlib is imported only here and only when a figure is drawn, through its Agg canvas
(no pyplot, so no global backend is chosen for the caller).
"""

from __future__ import annotations

import numpy as np

#: Marker per ray kind (colour is per structure).
KIND_MARKERS = {"primary": "o", "shadow": "s", "diffuse": "^", "random": "D"}
PANEL_INCHES = 4.2
PANELS_PER_ROW = 4


def _figure(panels: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cols = min(panels, PANELS_PER_ROW)
    rows = -(-panels // cols)
    fig = Figure(figsize=(PANEL_INCHES * cols + 2.2, PANEL_INCHES * rows + 1.0),
                 layout="constrained")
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
    fig.suptitle("cost model vs time at 1 thread: " + _r_text(all_time) + " over "
                 f"{all_time['points']} points (costs {analysis['costs_source']})")
    fig.savefig(path, dpi=110, bbox_inches="tight")  # equal aspect can push labels out
