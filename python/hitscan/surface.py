"""Results of the queries beyond the closest hit: every hit along each ray (HitList) and the
closest points of the surface (ClosestPoints), with the surface points and normals that
hits and closest points stand for."""

from __future__ import annotations

import numpy as np

from ._core import HitscanError


def surface_points(mesh, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(K, 3) float64: (1 - u - v) v0 + u v1 + v v2 of each triangle prim, from the mesh's
    vertices as given (float64 when they were); NaN where prim < 0."""
    out = np.full((len(prim), 3), np.nan)
    ok = prim >= 0
    tri = mesh.vertices[mesh.faces[prim[ok]]].astype(np.float64, copy=False)
    uu = u[ok, None].astype(np.float64)
    vv = v[ok, None].astype(np.float64)
    out[ok] = (1.0 - uu - vv) * tri[:, 0] + uu * tri[:, 1] + vv * tri[:, 2]
    return out


def surface_normals(mesh, prim: np.ndarray, u: np.ndarray, v: np.ndarray,
                    smooth: bool = False) -> np.ndarray:
    """(K, 3) float64 unit normals; NaN where prim < 0. smooth=False: the triangle's
    geometric normal, (v1 - v0) x (v2 - v0) normalised (its side follows the winding).
    smooth=True: the mesh's vertex normals (Mesh.vertex_normals) interpolated with u, v."""
    out = np.full((len(prim), 3), np.nan)
    ok = prim >= 0
    faces = mesh.faces[prim[ok]]
    if smooth:
        vn = mesh.vertex_normals[faces]
        uu = u[ok, None].astype(np.float64)
        vv = v[ok, None].astype(np.float64)
        n = (1.0 - uu - vv) * vn[:, 0] + uu * vn[:, 1] + vv * vn[:, 2]
    else:
        tri = mesh.vertices[faces].astype(np.float64, copy=False)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        out[ok] = n / np.linalg.norm(n, axis=1, keepdims=True)
    return out


class OnSurface:
    """What results that name a triangle (prim, -1 for none) and barycentrics (u, v) per
    entry can say of the surface there. Subclasses keep the mesh in _mesh."""

    __slots__ = ()

    def _surface_mesh(self, where: str):
        if self._mesh is None:
            raise HitscanError(f"{type(self).__name__}.{where}: these results know no mesh "
                               "(made by hand or concatenated); use those of a Scene's query")
        return self._mesh

    def points(self) -> np.ndarray:
        """(K, 3) float64 points from the barycentrics and the mesh's vertices (as given,
        float64 when they were): on the triangle itself; NaN where prim < 0."""
        return surface_points(self._surface_mesh("points()"), self.prim, self.u, self.v)

    def normals(self, smooth: bool = False) -> np.ndarray:
        """(K, 3) float64 unit normals; NaN where prim < 0. smooth=False: the triangle's
        geometric normal (v1 - v0) x (v2 - v0), on the side its winding gives; smooth=True:
        Mesh.vertex_normals interpolated there."""
        return surface_normals(self._surface_mesh("normals()"), self.prim, self.u, self.v,
                               smooth)


class HitList(OnSurface):
    """Every hit of every ray (Scene.intersect_all), in CSR form: the hits of ray i are
    entries offsets[i]:offsets[i + 1] of t, prim, u, v, sorted by t, then prim.

    offsets: (N + 1,) int64; t, u, v: (H,) float32; prim: (H,) int32.
    ray: (H,) the ray of each hit; counts: (N,) hits per ray.
    invalid: with invalid="miss", the indices of the rays that were invalid (reported as
    misses); else an empty array.
    """

    __slots__ = ("offsets", "t", "prim", "u", "v", "invalid", "_mesh")

    def __init__(self, offsets, t, prim, u, v, mesh, invalid=None):
        self.offsets = offsets.astype(np.int64, copy=False)
        self.t, self.prim, self.u, self.v = t, prim, u, v
        self.invalid = np.empty(0, np.int64) if invalid is None else invalid
        self._mesh = mesh

    def __len__(self) -> int:
        return len(self.offsets) - 1

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    @property
    def ray(self) -> np.ndarray:
        return np.repeat(np.arange(len(self)), self.counts)

    def of(self, i: int) -> slice:
        """The slice of t, prim, u, v holding ray i's hits."""
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))

    def __repr__(self) -> str:
        return f"hitscan.HitList({len(self)} rays, {len(self.t)} hits)"


class ClosestPoints(OnSurface):
    """The closest point of the surface to each query point (Scene.closest_points).

    point: (N, 3) float32, float64 for meshes far from the origin (Mesh.shift) (NaN where
    nothing lies within max_distance); prim: (N,) int32 (-1
    there); u, v: (N,) float32 barycentrics on prim; distance: (N,) float32 (inf there).
    """

    __slots__ = ("point", "prim", "u", "v", "distance", "_mesh")

    def __init__(self, point, prim, u, v, distance, mesh):
        self.point, self.prim, self.u, self.v, self.distance = point, prim, u, v, distance
        self._mesh = mesh

    def __len__(self) -> int:
        return len(self.prim)

    def __repr__(self) -> str:
        return f"hitscan.ClosestPoints({len(self)} points)"
