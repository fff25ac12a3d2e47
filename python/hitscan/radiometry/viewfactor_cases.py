"""Configurations whose view factors are known exactly, built as meshes, for the tests and the
accuracy benchmark (bench/viewfactor_accuracy.py).

    case = coaxial_discs()
    F, stderr = hitscan.view_factors(case.mesh, case.groups)
    abs(F - case.exact)          # every entry of case.exact is exact for the mesh as built

Each exact value is that of the triangles actually built, not of the curved shape they
approximate: the polygonal discs get the contour integral of their polygons, the nested
spheres the ratio of their meshes' areas.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._optional import require
from ..api import Mesh
from .viewfactor import (exact_parallel_rectangles, exact_perpendicular_rectangles,
                         exact_polygons)


@dataclass(frozen=True)
class Case:
    """A mesh, its patches (one group id per triangle, -1 for occluders) and the exact view
    factor matrix; main = the (i, j) entry a table reports."""

    name: str
    mesh: Mesh
    groups: np.ndarray
    exact: np.ndarray
    main: tuple
    note: str
    polygons: tuple = ()   # the two patches as planar polygons, for polygon-based peers


def _mesh(polygons_or_triangles):
    """A Mesh from a list of triangles, each (3, 3)."""
    tri = np.asarray(polygons_or_triangles, np.float64).reshape(-1, 3, 3)
    return Mesh(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3))


def _quad(a, b, c, d):
    """Two triangles of the planar quad a b c d, counter-clockwise seen from its front."""
    return [[a, b, c], [a, c, d]]


def _two_patch_exact(f_ij: float, area_i: float, area_j: float) -> np.ndarray:
    """[[0, F_ij], [F_ji, 0]] for two flat patches, F_ji by reciprocity."""
    return np.array([[0.0, f_ij], [f_ij * area_i / area_j, 0.0]])


def coaxial_discs(radius: float = 1.0, distance: float = 1.0, segments: int = 64) -> Case:
    """Two coaxial discs of the given radius, distance apart, facing each other, each a fan of
    segments triangles (a regular polygon inscribed in the circle)."""
    angle = 2 * np.pi * np.arange(segments) / segments
    rim = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(segments)], axis=1)
    low = rim
    high = rim[::-1] + [0.0, 0.0, distance]  # clockwise seen from below: faces down
    tris = []
    for ring, centre in ((low, [0, 0, 0]), (high, [0, 0, distance])):
        for k in range(segments):
            tris.append([centre, ring[k], ring[(k + 1) % segments]])
    f = exact_polygons(low, high)
    return Case("coaxial discs", _mesh(tris), np.repeat([0, 1], segments),
                _two_patch_exact(f, 1.0, 1.0), (0, 1),
                f"r = {radius:g}, h = {distance:g}, {segments}-gons (exact for the polygons)",
                (low, high))


def parallel_rectangles(a: float = 1.0, b: float = 1.0, distance: float = 1.0) -> Case:
    """Two a x b rectangles, distance apart, directly opposite and facing each other."""
    low = np.array([[0, 0, 0], [a, 0, 0], [a, b, 0], [0, b, 0]], np.float64)
    high = low[::-1] + [0.0, 0.0, distance]
    f = exact_parallel_rectangles(a, b, distance)
    return Case("parallel rectangles", _mesh(_quad(*low) + _quad(*high)),
                np.array([0, 0, 1, 1]), _two_patch_exact(f, 1.0, 1.0), (0, 1),
                f"{a:g} x {b:g}, distance {distance:g}", (low, high))


def perpendicular_rectangles(shared: float = 1.0, width: float = 1.0,
                             height: float = 1.0) -> Case:
    """A floor (shared x width, facing up) and a wall (shared x height, facing the floor)
    meeting along an edge of length shared: the 1/r^2 kernel is singular along it."""
    floor = np.array([[0, 0, 0], [shared, 0, 0], [shared, width, 0], [0, width, 0]], np.float64)
    wall = np.array([[0, 0, 0], [0, 0, height], [shared, 0, height], [shared, 0, 0]],
                    np.float64)
    f = exact_perpendicular_rectangles(shared, width, height)
    return Case("perpendicular rectangles", _mesh(_quad(*floor) + _quad(*wall)),
                np.array([0, 0, 1, 1]),
                _two_patch_exact(f, shared * width, shared * height), (0, 1),
                f"common edge {shared:g}, {width:g} and {height:g} wide", (floor, wall))


def nested_spheres(radius_inner: float = 0.5, radius_outer: float = 1.0,
                   subdivisions: int = 3) -> Case:
    """A sphere facing out inside a concentric sphere facing in (subdivided icosahedra).
    Exact for any convex inner mesh inside a closed outer one: F(inner, outer) = 1,
    F(outer, inner) = A_inner / A_outer (reciprocity), F(outer, outer) = the rest (closure)."""
    trimesh = require("trimesh", "the analytic view factor cases")

    inner = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius_inner)
    outer = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius_outer)
    vertices = np.concatenate([inner.vertices, outer.vertices])
    faces = np.concatenate([inner.faces, outer.faces[:, ::-1] + len(inner.vertices)])
    mesh = Mesh(vertices, faces)
    ratio = float(inner.area / outer.area)
    exact = np.array([[0.0, 1.0], [ratio, 1.0 - ratio]])
    return Case("nested spheres", mesh, np.repeat([0, 1], [len(inner.faces), len(outer.faces)]),
                exact, (1, 0),
                f"r = {radius_inner:g} in {radius_outer:g}, {len(inner.faces)} triangles each; "
                f"area ratio of the meshes {ratio:.6f} (spheres: "
                f"{(radius_inner / radius_outer) ** 2:.6f})")


def half_hidden_rectangles(size: float = 1.0, distance: float = 1.0,
                           split: bool = False) -> Case:
    """A square below a 2 x 1 rectangle; a wall (in no patch) rising from the square's edge to
    the rectangle's middle hides exactly the half not above the square, so F(square,
    rectangle) is that of two opposite squares. The rectangle's two triangles straddle the
    shadow's edge, unless split=True cuts it there into two squares (so that every triangle
    pair is either wholly seen or wholly hidden)."""
    s, h = size, distance
    square = np.array([[-s, 0, 0], [0, 0, 0], [0, s, 0], [-s, s, 0]], np.float64)
    wall = np.array([[0, 0, 0], [0, s, 0], [0, s, h], [0, 0, h]], np.float64)
    if split:
        left = np.array([[-s, s, h], [0, s, h], [0, 0, h], [-s, 0, h]], np.float64)
        receiver = _quad(*left) + _quad(*(left + [s, 0.0, 0.0]))
    else:
        receiver = _quad(*np.array([[-s, s, h], [s, s, h], [s, 0, h], [-s, 0, h]], np.float64))
    f = exact_parallel_rectangles(s, s, h)
    tris = _quad(*square) + receiver + _quad(*wall)
    groups = np.array([0, 0] + [1] * len(receiver) + [-1, -1])
    return Case("half hidden rectangles" + " (split)" * split, _mesh(tris), groups,
                _two_patch_exact(f, s * s, 2 * s * s), (0, 1),
                f"{s:g} x {s:g} square to a {2 * s:g} x {s:g} rectangle {h:g} above, a wall "
                f"over the square's edge; the rectangle {'cut' if split else 'not cut'} "
                "along the shadow's edge")


def hidden_rectangles(size: float = 1.0, distance: float = 1.0) -> Case:
    """Two opposite squares with a larger plate (in no patch) halfway between: F = 0."""
    s, h = size, distance
    low = np.array([[0, 0, 0], [s, 0, 0], [s, s, 0], [0, s, 0]], np.float64)
    high = low[::-1] + [0.0, 0.0, h]
    m = 0.25 * s
    plate = np.array([[-m, -m, h / 2], [s + m, -m, h / 2], [s + m, s + m, h / 2],
                      [-m, s + m, h / 2]], np.float64)
    tris = _quad(*low) + _quad(*high) + _quad(*plate)
    return Case("hidden rectangles", _mesh(tris), np.array([0, 0, 1, 1, -1, -1]),
                np.zeros((2, 2)), (0, 1), "a plate between two squares hides them entirely")


def closed_box(size: float = 1.0) -> Case:
    """The inside of a cube, one patch per face (faces facing in); the exact matrix is that of
    opposite (parallel) and adjacent (perpendicular) squares."""
    c = np.array([[x, y, z] for x in (0, size) for y in (0, size) for z in (0, size)])
    # Corner index = 4x + 2y + z; each face listed counter-clockwise seen from inside.
    faces = [(0, 4, 6, 2), (1, 3, 7, 5),   # z = 0, z = 1
             (0, 1, 5, 4), (2, 6, 7, 3),   # y = 0, y = 1
             (0, 2, 3, 1), (4, 5, 7, 6)]   # x = 0, x = 1
    tris = [t for quad in faces for t in _quad(*c[list(quad)])]
    opposite = exact_parallel_rectangles(size, size, size)
    adjacent = exact_perpendicular_rectangles(size, size, size)
    exact = np.full((6, 6), adjacent)
    for k in range(0, 6, 2):
        exact[k, k] = exact[k + 1, k + 1] = 0.0
        exact[k, k + 1] = exact[k + 1, k] = opposite
    return Case("closed box", _mesh(tris), np.repeat(np.arange(6), 2), exact, (0, 1),
                "inside of a cube, one patch per face")


#: The analytic cases of the accuracy benchmark, by name.
ANALYTIC = {c.__name__: c for c in (coaxial_discs, parallel_rectangles,
                                      perpendicular_rectangles, nested_spheres,
                                      half_hidden_rectangles)}

__all__ = ["Case", "ANALYTIC", "closed_box", "hidden_rectangles", *ANALYTIC]
