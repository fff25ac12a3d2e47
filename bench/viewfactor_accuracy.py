#!/usr/bin/env python3
"""Accuracy and time of hitscan.view_factors on the analytic cases, against pyviewfactor.

    python bench/viewfactor_accuracy.py [--budgets 1e3,1e4,1e5,1e6] [--seeds 20] [-o FILE]

For each case of hitscan.radiometry.viewfactor_cases.ANALYTIC, each method and each budget (samples per
entry): the estimate of the case's main entry, its exact value, the error, the reported
standard error, the largest |error| / stderr over every exactly known entry, and the time.
Then, at one budget and over --seeds seeds, the root-mean-square error against the mean
reported standard error (their ratio shows how conservative the error estimate is) and the
accuracy per time, 1 / (rms error^2 x seconds), which picks the default method. If
pyviewfactor imports (pip install pyviewfactor pyvista; not a hitscan dependency), its value
and time on the same meshes: each pair of polygons as a whole (compute_viewfactor), and its
matrix over the triangles summed into patches (compute_viewfactor_matrix, with its own
visibility and obstruction tests). Everything is measured in one run; times are wall clock
on whatever machine runs it and move with its load.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import warnings

import numpy as np

import hitscan
from hitscan.radiometry import viewfactor_cases
from hitscan.radiometry.viewfactor import DEFAULT_SAMPLES, METHODS


def _budgets(text):
    return [int(float(x)) for x in text.split(",") if x.strip()]


def timed(fn):
    start = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - start


def accuracy_table(cases, budgets, methods, out):
    out("Estimates of each case's main entry F[i, j] (seed 1). |err|/se: the largest over every "
        "exactly known entry.")
    out(f"{'case':26s} {'method':6s} {'samples':>9s} {'exact':>9s} {'estimate':>9s} "
        f"{'error':>10s} {'stderr':>9s} {'|err|/se':>8s} {'seconds':>8s}")
    for case, scene in cases:
        i, j = case.main
        for method in methods:
            for n in budgets:
                r, seconds = timed(lambda: hitscan.view_factors(scene, case.groups, samples=n,
                                                               method=method, seed=1))
                err = r.F - case.exact
                with np.errstate(divide="ignore", invalid="ignore"):
                    z = np.where(r.stderr > 0, np.abs(err) / r.stderr,
                                 np.where(err == 0, 0.0, np.inf))
                out(f"{case.name:26s} {method:6s} {n:9.0e} {case.exact[i, j]:9.6f} "
                    f"{r.F[i, j]:9.6f} {err[i, j]:+10.2e} {r.stderr[i, j]:9.2e} "
                    f"{z.max():8.2f} {seconds:8.2f}")
        out("")


def seeds_table(cases, n, seeds, methods, out):
    out(f"Over {seeds} seeds at {n:.0e} samples per entry, the main entry: root-mean-square "
        "error, mean reported standard error, their ratio (> 1: the error estimate is "
        "conservative), mean seconds, and accuracy per time 1 / (rms^2 x seconds).")
    out(f"{'case':26s} {'method':6s} {'rms error':>10s} {'mean se':>9s} {'se/rms':>7s} "
        f"{'seconds':>8s} {'1/(rms^2 s)':>12s}")
    for case, scene in cases:
        i, j = case.main
        for method in methods:
            est, se, seconds = [], [], 0.0
            for s in range(seeds):
                r, t = timed(lambda: hitscan.view_factors(scene, case.groups, samples=n,
                                                         method=method, seed=100 + s))
                est.append(r.F[i, j])
                se.append(r.stderr[i, j])
                seconds += t
            rms = float(np.sqrt(np.mean((np.array(est) - case.exact[i, j]) ** 2)))
            seconds /= seeds
            out(f"{case.name:26s} {method:6s} {rms:10.2e} {np.mean(se):9.2e} "
                f"{np.mean(se) / rms:7.2f} {seconds:8.3f} {1 / (rms * rms * seconds):12.3g}")
    out("")


def _patch_matrix(case, per_triangle, area):
    """Patch view factors from a triangle-to-triangle matrix (area-weighted sums)."""
    p = len(case.exact)
    out = np.zeros((p, p))
    for i in range(p):
        for j in range(p):
            src, dst = case.groups == i, case.groups == j
            out[i, j] = (area[src, None] * per_triangle[np.ix_(src, dst)]).sum() / area[src].sum()
    return out


def pyviewfactor_table(cases, out):
    try:
        import pyvista as pv
        import pyviewfactor as pvf
    except ImportError as exc:
        out(f"pyviewfactor: not available ({exc}); pip install pyviewfactor pyvista")
        return
    out(f"pyviewfactor {getattr(pvf, '__version__', '?')} (pyvista {pv.__version__}) on the "
        "same meshes; hitscan at the default budget "
        f"({DEFAULT_SAMPLES:,} rays per patch, seed 1) beside it. main: F[i, j] of the main "
        "entry; max err: the largest |error| over every exactly known entry. 'polygons': the "
        "two patches as one polygon each (compute_viewfactor: semi-analytic, no obstruction "
        "test); 'triangles': compute_viewfactor_matrix over every triangle with the mesh "
        "itself as obstacle (whole triangle pairs are kept or dropped by its obstruction "
        "test), summed into patches. Each pyviewfactor figure is timed on a second call (the "
        "first compiles its Numba kernels).")
    out(f"{'case':34s} {'exact':>9s} | {'hitscan':>9s} {'max err':>9s} {'s':>6s} | "
        f"{'polygons':>9s} {'error':>9s} {'s':>7s} | {'triangles':>9s} {'max err':>9s} "
        f"{'s':>7s}")
    for case, scene in cases:
        i, j = case.main
        exact = case.exact[i, j]
        r, t_hs = timed(lambda: hitscan.view_factors(scene, case.groups, seed=1))
        row = (f"{case.name:34s} {exact:9.6f} | {r.F[i, j]:9.6f} "
               f"{np.abs(r.F - case.exact).max():9.2e} {t_hs:6.2f} | ")
        if case.polygons:
            cells = [pv.PolyData(np.asarray(p, float), [len(p), *range(len(p))])
                     for p in case.polygons]
            # compute_viewfactor(receiver, emitter) = F(emitter -> receiver).
            pvf.compute_viewfactor(cells[j], cells[i])
            value, t = timed(lambda: pvf.compute_viewfactor(cells[j], cells[i]))
            row += f"{value:9.6f} {value - exact:+9.1e} {t:7.4f} | "
        else:
            row += f"{'-':>9s} {'-':>9s} {'-':>7s} | "
        faces = np.asarray(case.mesh.faces)
        poly = pv.PolyData(np.asarray(case.mesh.vertices, float),
                           np.hstack([np.full((len(faces), 1), 3), faces]).ravel())
        if len(faces) <= 256:  # compile on a small mesh; the big ones are timed once
            pvf.compute_viewfactor_matrix(poly, obstacles=[poly])
        per_triangle, t = timed(lambda: pvf.compute_viewfactor_matrix(poly, obstacles=[poly]))
        area = np.asarray(poly.compute_cell_sizes(length=False, volume=False)["Area"])
        # pyviewfactor's F[a, b] is F(b -> a).
        F = _patch_matrix(case, np.asarray(per_triangle).T, area)
        row += f"{F[i, j]:9.6f} {np.abs(F - case.exact).max():9.2e} {t:7.2f}"
        out(row)
    out("")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--budgets", type=_budgets, default=[1000, 10_000, 100_000, 1_000_000,
                                                         DEFAULT_SAMPLES])
    p.add_argument("--seeds", type=int, default=20, help="seeds for the error study")
    p.add_argument("--seed-budget", type=int, default=10_000,
                   help="samples per entry in the error study")
    p.add_argument("--no-peer", action="store_true", help="skip pyviewfactor")
    p.add_argument("-o", "--output", default=None, help="also write the report to FILE")
    args = p.parse_args(argv)

    lines = []

    def out(text=""):
        print(text, flush=True)
        lines.append(text)

    # method="area" warns on the touching patches: measuring that is the point here.
    warnings.filterwarnings("ignore", message=".*method='area' with patches that touch")
    start = time.perf_counter()
    out(f"hitscan {hitscan.__version__} view factor accuracy, {time.strftime('%Y-%m-%d %H:%M')}"
        f"; {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}; load average "
        f"{os.getloadavg()[0]:.1f} at the start")
    cases = []
    for make in viewfactor_cases.ANALYTIC.values():
        case = make()
        cases.append((case, hitscan.build(case.mesh)))
        out(f"  {case.name}: {case.note}; {case.mesh.triangle_count} triangles; main entry "
            f"F[{case.main[0]}, {case.main[1]}] = {case.exact[case.main]:.6f}")
    out("")
    accuracy_table(cases, args.budgets, METHODS, out)
    seeds_table(cases, args.seed_budget, args.seeds, METHODS, out)
    if not args.no_peer:
        split = viewfactor_cases.half_hidden_rectangles(split=True)
        pyviewfactor_table(cases + [(split, hitscan.build(split.mesh))], out)
    out(f"total {time.perf_counter() - start:.0f} s; load average {os.getloadavg()[0]:.1f} "
        "at the end (other work on the machine slows every figure alike)")
    if args.output:
        with open(args.output, "w") as fh:
            fh.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
