"""The public Python API: meshes, building a scene, and the three batch queries.

This layer checks shapes and dtypes and converts arrays to what the native core reads
(float32 rows for rays, float32/float64 vertices, int32/int64/uint32 faces); the core checks
values (NaN, infinities, index ranges, zero-length directions) and raises HitscanError.
"""

from __future__ import annotations

import numbers
import os
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from . import _core
from ._core import HitscanError
from .progress import build_progress
from .surface import OnSurface

_FACE_DTYPES = (np.int32, np.int64, np.uint32)


def structures() -> list[str]:
    """Names of every structure that can be built here, e.g. ["naive", "bvh2.median"]
    (structure_availability() also lists the others, with the reason)."""
    return list(_core.structures())


def structure_availability() -> dict[str, str | None]:
    """Every registered structure, usable here or not: {name: None} where it can be built,
    {name: reason} where it cannot, e.g. {"cuda.bvh2": "hitscan was built without CUDA"} or
    "no CUDA device: cudaGetDeviceCount returned ...". structures() lists only the usable
    ones; building another raises HitscanError with its reason."""
    return dict(_core.structure_availability())


def kernels() -> list[str]:
    """Instruction sets this CPU runs bvh4/bvh8's SIMD kernels for, narrowest first, e.g.
    ["scalar", "sse4", "avx2", "avx512"]: the values of build(kernel=...) besides "auto"."""
    return list(_core.kernels())


def _array(where: str, name: str, value: Any, kinds: str = "fiu") -> np.ndarray:
    """value as an array of one of the dtype kinds (f: float, i/u: integer). numpy arrays,
    objects with __dlpack__ (PyTorch CPU tensors, ...), the buffer protocol or __array__ are
    read without a copy where their memory allows."""
    if not isinstance(value, np.ndarray) and hasattr(value, "__dlpack__"):
        try:
            value = np.from_dlpack(value)
        except (TypeError, ValueError, RuntimeError, BufferError):
            pass  # not on the CPU, or no DLPack numpy takes: asarray below says why
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise HitscanError(f"{where}: {name} cannot be read as an array ({exc})") from None
    if arr.dtype == np.bool_ or arr.dtype.kind not in kinds:
        expected = "an integer dtype" if "f" not in kinds else "a real number dtype"
        raise HitscanError(f"{where}: {name} has dtype {arr.dtype}; expected {expected}")
    return arr


_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _float32(where: str, name: str, arr: np.ndarray) -> np.ndarray:
    """arr as C-contiguous float32; finite values beyond float32's range are an error (numpy
    would make them infinite, with a warning)."""
    if arr.dtype == np.float32:
        return np.ascontiguousarray(arr)
    with np.errstate(over="ignore", invalid="ignore"):
        out = np.ascontiguousarray(arr, dtype=np.float32)
    if arr.dtype.kind == "f" and out.size:
        overflow = np.isinf(out) & np.isfinite(arr)
        if overflow.any():
            i = np.unravel_index(int(np.argmax(overflow)), arr.shape)
            index = ", ".join(str(int(k)) for k in i)
            raise HitscanError(f"{where}: {name}[{index}] = {float(arr[i]):g} is beyond "
                               f"float32's range (|x| <= {_FLOAT32_MAX:.4g}); hitscan traces "
                               "in float32")
    return out


def _rows(where: str, name: str, value: Any, count: int | None = None) -> np.ndarray:
    arr = _array(where, name, value)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise HitscanError(f"{where}: {name} has shape {arr.shape}; expected (N, 3)")
    if count is not None and arr.shape[0] != count:
        raise HitscanError(f"{where}: {name} has {arr.shape[0]} rows; expected {count} "
                           "(one per ray)")
    return arr


def _ray_rows(where: str, name: str, value: Any, count: int | None = None) -> np.ndarray:
    return _float32(where, name, _rows(where, name, value, count))


def _interval_bound(where: str, name: str, value: Any, count: int) -> np.ndarray:
    arr = _array(where, name, value)
    if arr.ndim == 0:
        return _float32(where, name, arr.reshape(1))
    if arr.ndim != 1 or arr.shape[0] != count:
        raise HitscanError(f"{where}: {name} has shape {arr.shape}; expected a scalar or "
                           f"({count},) (one per ray)")
    return _float32(where, name, arr)


def _threads(where: str, value: Any) -> int:
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0
            or value > 0xFFFFFFFF):
        raise HitscanError(f"{where}: threads = {value!r}; expected an integer in "
                           "[0, 2**32) (0 = all cores; more than the cores means all of them)")
    return int(value)


class Mesh:
    """A validated triangle mesh.

    vertices: (V, 3) float32 or float64 (integers are converted); stored as float32.
    faces: (F, 3) of any integer dtype, each index in [0, V).
    Degenerate (zero-area) triangles are kept and never hit.
    vertex_normals: optional (V, 3), for Hits.normals(smooth=True).
    shift: (3,) float64, zero unless the mesh lies far from the origin (its box's centre
    farther than 16 times its size): then the core keeps its coordinates relative to that
    centre (subtracted in float64), and every query translates its points the same way, so
    float32 keeps the precision of the mesh's own size. Results are in the caller's
    coordinates either way.
    """

    def __init__(self, vertices: Any, faces: Any, *, vertex_normals: Any = None,
                 _where: str = "Mesh()", _shift: np.ndarray | None = None):
        v = _rows(_where, "vertices", vertices)
        if v.dtype not in (np.float32, np.float64):
            v = v.astype(np.float64)
        f = _array(_where, "faces", faces, kinds="iu")
        if f.ndim != 2 or f.shape[1] != 3:
            raise HitscanError(f"{_where}: faces has shape {f.shape}; expected (F, 3)")
        if f.dtype not in _FACE_DTYPES:
            if f.dtype == np.uint64 and f.size and int(f.max()) > np.iinfo(np.int64).max:
                i = int(np.argmax(f))
                raise HitscanError(f"{_where}: faces[{i // 3}, {i % 3}] = {int(f.max())} but "
                                   f"vertices has {len(v)} rows; expected 0 <= index < {len(v)}")
            f = f.astype(np.int64)
        v = np.ascontiguousarray(v)
        f = np.ascontiguousarray(f)
        # Own copies, read-only: the caller's arrays stay writeable, and changing them later
        # cannot make mesh.vertices disagree with the geometry the trees were built from.
        # (A view of memory we did not allocate, e.g. read through DLPack, is copied too.)
        if not v.flags.owndata or np.may_share_memory(v, vertices):
            v = v.copy()
        if not f.flags.owndata or np.may_share_memory(f, faces):
            f = f.copy()
        self.shift = _shift_of(v) if _shift is None else _shift
        if self.shift.any():
            # Far from the origin: the core keeps coordinates relative to the box's centre,
            # subtracted in float64, so float32 keeps the precision of the mesh's own size.
            with np.errstate(invalid="ignore", over="ignore"):
                self._core = _core.Mesh(v.astype(np.float64) - self.shift, f)
        else:
            self._core = _core.Mesh(v, f)  # validates values; raises HitscanError
        self.vertices = v
        self.faces = f
        self.vertices.flags.writeable = False
        self.faces.flags.writeable = False
        self._vertex_normals = None
        if vertex_normals is not None:
            n = _rows(_where, "vertex_normals", vertex_normals, len(v)).astype(np.float64)
            if not np.isfinite(n).all():
                raise HitscanError(f"{_where}: vertex_normals has NaN or infinite values")
            self._vertex_normals = n
            self._vertex_normals.flags.writeable = False

    @property
    def vertex_normals(self) -> np.ndarray:
        """(V, 3) float64 unit normals: those given to Mesh(), else the area-weighted mean of
        the normals of the triangles around each vertex (zero for unused vertices)."""
        if self._vertex_normals is None:
            tri = self.vertices[self.faces].astype(np.float64)
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            acc = np.zeros((len(self.vertices), 3))
            for k in range(3):
                np.add.at(acc, self.faces[:, k], n)
            length = np.linalg.norm(acc, axis=1, keepdims=True)
            acc = np.divide(acc, length, out=np.zeros_like(acc), where=length > 0)
            acc.flags.writeable = False
            self._vertex_normals = acc
        return self._vertex_normals

    @classmethod
    def _from_core(cls, core, vertices: np.ndarray, faces: np.ndarray, shift: np.ndarray) -> Mesh:
        """The Mesh of a loaded scene: its core's arrays, already validated."""
        mesh = cls.__new__(cls)
        mesh.shift = shift
        mesh._core = core
        mesh.vertices = vertices.astype(np.float64) + shift if shift.any() else vertices
        mesh.faces = faces
        mesh.vertices.flags.writeable = False
        mesh.faces.flags.writeable = False
        mesh._vertex_normals = None
        return mesh

    def moved(self, vertices: Any, *, vertex_normals: Any = None) -> Mesh:
        """The same faces over new vertices (V, 3), validated as Mesh() validates them, with
        the same shift (a mesh that moves far from where it was built keeps its origin).
        Normals given to Mesh() do not follow: pass the new ones, or they are recomputed."""
        where = "moved()"
        v = _rows(where, "vertices", vertices)
        if len(v) != self.vertex_count:
            raise HitscanError(f"{where}: vertices has {len(v)} rows; expected the mesh's "
                               f"{self.vertex_count} (the same faces over moved vertices)")
        return Mesh(v, self.faces, vertex_normals=vertex_normals, _where=where,
                    _shift=self.shift)

    @property
    def triangle_count(self) -> int:
        return self._core.triangle_count

    @property
    def vertex_count(self) -> int:
        return self._core.vertex_count

    @property
    def degenerate_count(self) -> int:
        """Number of zero-area triangles (kept, never hit)."""
        return self._core.degenerate_count

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) array: minimum and maximum corner of the bounding box."""
        return np.array(self._core.bounds, dtype=np.float64) + self.shift

    def __reduce__(self):
        # Pickled as its arrays (checked again when unpickled) and shift: Dask and
        # multiprocessing ship meshes as they ship scenes.
        return (_mesh_from, (self.vertices, self.faces, self._vertex_normals, self.shift))

    def __repr__(self) -> str:
        return f"hitscan.Mesh({self.vertex_count} vertices, {self.triangle_count} triangles)"


def _mesh_from(vertices, faces, vertex_normals, shift) -> Mesh:
    return Mesh(vertices, faces, vertex_normals=vertex_normals, _where="unpickle",
                _shift=np.asarray(shift, np.float64))


#: A mesh whose box centre lies farther from the origin than this many times its size is
#: stored relative to that centre (Mesh.shift).
_SHIFT_RATIO = 16.0


def _shift_of(vertices: np.ndarray) -> np.ndarray:
    """(3,) float64: the translation the core's coordinates are relative to, zero for meshes
    near the origin. At |x| ~ 5e5 float32 steps by 0.03: a mesh of size 1 there would be
    traced at a thirtieth of its size in precision; relative to its centre it keeps it all."""
    if not len(vertices) or not np.isfinite(vertices).all():
        return np.zeros(3)  # the core reports the bad values
    lo = vertices.min(axis=0).astype(np.float64)
    hi = vertices.max(axis=0).astype(np.float64)
    centre = (lo + hi) / 2
    size = float((hi - lo).max())
    if float(np.abs(centre).max()) <= _SHIFT_RATIO * size:
        return np.zeros(3)
    return centre


def as_mesh(mesh: Any, faces: Any = None, where: str = "build()") -> Mesh:
    """A Mesh from a Mesh, a trimesh.Trimesh, a file path, or vertices plus faces."""
    if faces is not None:
        return Mesh(mesh, faces, _where=where)
    if isinstance(mesh, Mesh):
        return mesh
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):  # trimesh.Trimesh and look-alikes
        return Mesh(mesh.vertices, mesh.faces, _where=where)
    if isinstance(mesh, (str, bytes)) or hasattr(mesh, "__fspath__"):
        from .io import load
        return load(mesh)
    raise HitscanError(f"{where}: mesh is a {type(mesh).__name__}; expected a hitscan.Mesh, a "
                       "trimesh.Trimesh, a file path, or vertices and faces arrays")


class TraversalCounters:
    """Work done per ray, each an (N,) uint32 array: nodes_visited (boxes entered),
    boxes_tested, triangles_tested."""

    __slots__ = ("nodes_visited", "boxes_tested", "triangles_tested")

    def __init__(self, n: int):
        self.nodes_visited = np.zeros(n, np.uint32)
        self.boxes_tested = np.zeros(n, np.uint32)
        self.triangles_tested = np.zeros(n, np.uint32)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.nodes_visited, self.boxes_tested, self.triangles_tested

    def mean(self) -> dict:
        """Average of each counter over the rays."""
        return {k: float(getattr(self, k).mean()) if len(self.nodes_visited) else 0.0
                for k in self.__slots__}

    def __repr__(self) -> str:
        m = self.mean()
        return ("hitscan.TraversalCounters(" +
                ", ".join(f"{k}={v:.2f}/ray" for k, v in m.items()) + ")")


class Hits(OnSurface):
    """Closest-hit results, each an (N,) array: t (inf on a miss), prim (-1 on a miss), u, v.

    Barycentrics: the hit point is (1 - u - v) * v0 + u * v1 + v * v2; points() gives it in
    float64 from the mesh's vertices and normals() the normal there (NaN for misses).
    counters: a TraversalCounters when the query was made with stats=True, else None.
    """

    __slots__ = ("t", "prim", "u", "v", "counters", "invalid", "_mesh")

    def __init__(self, t: np.ndarray, prim: np.ndarray, u: np.ndarray, v: np.ndarray,
                 counters: TraversalCounters | None = None, mesh: Mesh | None = None,
                 invalid: np.ndarray | None = None):
        self.t, self.prim, self.u, self.v = t, prim, u, v
        self.counters = counters
        self.invalid = np.empty(0, np.int64) if invalid is None else invalid
        self._mesh = mesh

    @staticmethod
    def concatenate(parts: list[Hits]) -> Hits:
        """One Hits from the results of consecutive batches (counters kept if all have them)."""
        cat = {f: np.concatenate([getattr(h, f) for h in parts]) for f in ("t", "prim", "u", "v")}
        counters = None
        if parts and all(h.counters is not None for h in parts):
            counters = TraversalCounters(0)
            for f in TraversalCounters.__slots__:
                setattr(counters, f, np.concatenate([getattr(h.counters, f) for h in parts]))
        same_mesh = parts and all(h._mesh is parts[0]._mesh for h in parts)
        return Hits(**cat, counters=counters, mesh=parts[0]._mesh if same_mesh else None)

    @property
    def hit(self) -> np.ndarray:
        """(N,) bool: True where the ray hit something."""
        return self.prim >= 0

    def __len__(self) -> int:
        return len(self.t)

    def __repr__(self) -> str:
        return f"hitscan.Hits({len(self)} rays, {int(self.hit.sum())} hits)"


@dataclass(frozen=True)
class TreeBoxes:
    """The nodes of a scene's stored tree (Scene.node_boxes()), depth first: a node comes
    before its children, the root first.

    lower, upper: (K, 3) float32 corners of each node's box: for BVHs the box around what
        lies under the node, for kdtree.sah and octree the node's cell.
    depth: (K,) int32, the root at 0 (stats()["depth"] counts the root as 1). A wide BVH's
        (bvh4, bvh8) children, inner or leaf, lie one level below their wide node.
    leaf: (K,) bool.
    primitives: (K,) int32, the triangle references of a leaf (0 for inner nodes); they sum
        to references_per_triangle * triangles of stats().
    K is stats()["nodes"].
    """

    lower: np.ndarray
    upper: np.ndarray
    depth: np.ndarray
    leaf: np.ndarray
    primitives: np.ndarray

    def __len__(self) -> int:
        return len(self.depth)

    def at_depth(self, depth: int) -> TreeBoxes:
        """The nodes at that depth, in the same order."""
        keep = self.depth == depth
        return TreeBoxes(self.lower[keep], self.upper[keep], self.depth[keep], self.leaf[keep],
                         self.primitives[keep])

    def __repr__(self) -> str:
        depth = int(self.depth.max()) + 1 if len(self) else 0
        return (f"hitscan.TreeBoxes({len(self)} nodes, {int(self.leaf.sum())} leaves, "
                f"depth {depth})")


class Scene:
    """A mesh with a built acceleration structure. Queries are thread-safe and release the GIL."""

    def __init__(self, mesh: Mesh, options: dict, progress=None):
        self.mesh = mesh
        self.structure = options["structure"]
        self.threads = options["threads"]
        self.options = dict(options)
        rest = {k: v for k, v in options.items() if k not in ("structure", "threads")}
        self._accel = _core.Accel.build(mesh._core, self.structure, self.threads, rest,
                                        progress=progress)

    def _rays(self, where: str, origins: Any, directions: Any, tmin: Any, tmax: Any,
              invalid: str = "raise", include_start: bool = False):
        """The rays as the core reads them (origins in its coordinates) and the invalid ones
        (see prepare_rays)."""
        return prepare_rays(where, self._points(where, "origins", origins), directions, tmin,
                            tmax, invalid, include_start)

    def _points(self, where: str, name: str, value: Any, count: int | None = None):
        """Points (ray origins, query points) in the core's coordinates: translated by the
        mesh's shift in float64 first, for meshes far from the origin."""
        if not self.mesh.shift.any():
            return _ray_rows(where, name, value, count)
        arr = _rows(where, name, value, count)
        return _float32(where, name, arr.astype(np.float64) - self.mesh.shift)

    def _query_threads(self, where: str, threads: Any) -> int:
        return self.threads if threads is None else _threads(where, threads)

    def intersect(self, origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf, *,
                  threads: int | None = None, stats: bool = False, invalid: str = "raise",
                  include_start: bool = False, exclude_prim: Any = None) -> Hits:
        """Closest hit of each ray in the open interval (tmin, tmax).

        origins, directions: (N, 3); directions need not be unit length (t is measured in
        units of each direction's length). tmin, tmax: scalars or (N,) arrays.
        stats=True also counts the work per ray (hits.counters), in a separate kernel
        instance: queries without it pay nothing.
        invalid="raise" (default): a ray with NaN or infinite values, a zero direction or a
        NaN or negative tmin/tmax raises HitscanError naming it, before anything is traced;
        "miss": such rays report a miss and hits.invalid lists them.
        include_start=True: a hit at exactly t = tmin counts too (a ray that starts on a
        surface reports it at t = 0).
        exclude_prim: (N,) triangle ids, -1 for none: ray i never reports triangle
        exclude_prim[i] (the one a secondary ray leaves; robust where an offset along the
        normal is not).
        hits.points() and hits.normals() give the hit points and normals.
        """
        where = "intersect()"
        rays, bad = self._rays(where, origins, directions, tmin, tmax, invalid, include_start)
        n = len(rays[0])
        hits = Hits(np.empty(n, np.float32), np.empty(n, np.int32), np.empty(n, np.float32),
                    np.empty(n, np.float32), TraversalCounters(n) if stats else None,
                    self.mesh, bad)
        self._accel.intersect(*rays, hits.t, hits.prim, hits.u, hits.v,
                              self._query_threads(where, threads),
                              hits.counters.arrays() if stats else None, bool(include_start),
                              _exclude_prim(where, exclude_prim, n))
        return hits

    def occluded(self, origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf, *,
                 threads: int | None = None, stats: bool = False, invalid: str = "raise",
                 exclude_prim: Any = None):
        """(N,) bool: True where something lies in (tmin, tmax) along the ray (shadow rays).

        With stats=True, returns (mask, TraversalCounters). invalid="miss": invalid rays
        (see intersect) are reported unblocked instead of raising. exclude_prim: as for
        intersect() (a shadow ray never blocked by the triangle it leaves).
        """
        where = "occluded()"
        rays, _ = self._rays(where, origins, directions, tmin, tmax, invalid)
        out = np.empty(len(rays[0]), np.bool_)
        counters = TraversalCounters(len(out)) if stats else None
        self._accel.occluded(*rays, out, self._query_threads(where, threads),
                             counters.arrays() if stats else None,
                             _exclude_prim(where, exclude_prim, len(out)))
        return (out, counters) if stats else out

    def intersect_all(self, origins: Any, directions: Any, tmin: Any = 0.0,
                      tmax: Any = np.inf, *, max_hits: int | None = None,
                      dedup: str = "shared", threads: int | None = None,
                      invalid: str = "raise", include_start: bool = False,
                      exclude_prim: Any = None):
        """Every hit of each ray in (tmin, tmax), in one traversal per ray: a HitList (CSR:
        ray i's hits are offsets[i]:offsets[i + 1] of t, prim, u, v, sorted by t, then prim).

        max_hits: keep each ray's nearest max_hits crossings (None: all); the traversal
        stops looking beyond the last one kept. dedup="shared" (default): a ray through an
        edge or vertex that several triangles share (same position) reports that crossing
        once, by the triangle of smallest (t, prim); "none": every triangle hit there.
        A triangle that a structure stores in several leaves counts once either way.
        invalid, include_start, exclude_prim: as for intersect(). Answered by naive and every tree
        structure (not dacrt or cuda.bvh2).
        """
        from .surface import HitList
        where = "intersect_all()"
        rays, bad = self._rays(where, origins, directions, tmin, tmax, invalid, include_start)
        if max_hits is None:
            limit = 0
        elif (isinstance(max_hits, bool) or not isinstance(max_hits, numbers.Integral)
              or max_hits < 1):
            raise HitscanError(f"{where}: max_hits = {max_hits!r}; expected None or an "
                               "integer >= 1")
        else:
            limit = int(max_hits)
        d = self._accel.intersect_all(*rays, limit, _dedup(where, dedup),
                                      self._query_threads(where, threads), bool(include_start),
                                      _exclude_prim(where, exclude_prim, len(rays[0])))
        return HitList(d["offsets"], d["t"], d["prim"], d["u"], d["v"], self.mesh, bad)

    def count_hits(self, origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf,
                   *, dedup: str = "shared", threads: int | None = None,
                   invalid: str = "raise", include_start: bool = False,
                   exclude_prim: Any = None) -> np.ndarray:
        """(N,) uint32: the number of crossings of each ray in (tmin, tmax), as
        intersect_all() would list them, without keeping them."""
        where = "count_hits()"
        rays, _ = self._rays(where, origins, directions, tmin, tmax, invalid, include_start)
        out = np.empty(len(rays[0]), np.uint32)
        self._accel.count_hits(*rays, out, _dedup(where, dedup),
                               self._query_threads(where, threads), bool(include_start),
                               _exclude_prim(where, exclude_prim, len(out)))
        return out

    def closest_points(self, points: Any, max_distance: float = np.inf, *,
                       threads: int | None = None):
        """The closest point of the surface to each of points (N, 3), within max_distance:
        a ClosestPoints (point, prim, u, v, distance; prim -1 and distance inf where nothing
        lies within reach). Of equally close triangles, the lowest id; degenerate triangles
        are never closest. Exact in double precision for the float32 points. The first point
        query builds a binary BVH of its own (tens of ms per 100k triangles)."""
        from .surface import ClosestPoints
        where = "closest_points()"
        p = self._points(where, "points", points)
        if (isinstance(max_distance, bool) or not isinstance(max_distance, numbers.Real)
                or not float(max_distance) >= 0):
            raise HitscanError(f"{where}: max_distance = {max_distance!r}; expected a number "
                               ">= 0 (or inf)")
        n = len(p)
        out = ClosestPoints(np.empty((n, 3), np.float32), np.empty(n, np.int32),
                            np.empty(n, np.float32), np.empty(n, np.float32),
                            np.empty(n, np.float32), self.mesh)
        self._accel.closest_points(p, float(max_distance), out.point.reshape(-1), out.prim,
                                   out.u, out.v, out.distance,
                                   self._query_threads(where, threads))
        if self.mesh.shift.any():
            out.point = out.point + self.mesh.shift  # float64: float32 would lose the shift's bits
        return out

    def distance(self, points: Any, *, threads: int | None = None) -> np.ndarray:
        """(N,) float32: the distance from each point to the surface."""
        return self.closest_points(points, threads=threads).distance

    def signed_distance(self, points: Any, *, threads: int | None = None) -> np.ndarray:
        """(N,) float32: the distance to the surface, negative inside, 0 on it. On a closed
        mesh (Scene.topology()["closed"]) the side is that of the angle-weighted pseudo-normal
        at the closest point (exact near edges and vertices), and a mesh whose faces all
        point inwards is read as pointing outwards. On any other mesh (holes, gaps, overlaps)
        a point is inside where the magnitude of its winding_number() is 1/2 or more."""
        where = "signed_distance()"
        p = self._points(where, "points", points)
        out = np.empty(len(p), np.float32)
        self._accel.signed_distance(p, out, self._query_threads(where, threads))
        return out

    def winding_number(self, points: Any, *, beta: float = 2.0,
                       threads: int | None = None) -> np.ndarray:
        """(N,) float32: the generalised winding number of the surface at each point, the
        solid angle it covers over 4 pi, signed by the faces' orientation: 1 inside a closed
        mesh whose faces point outwards, 0 outside, a fraction near holes (Jacobson et al.
        2013). Parts of the mesh farther than beta times their radius count by a
        second-order dipole expansion (Barill et al. 2018): the error falls as about
        beta**-3 (worst on the bunny: 0.005 at 2, 2.4e-4 at 4) and the time grows as
        about beta**2.4; beta=inf sums every triangle exactly."""
        where = "winding_number()"
        if (isinstance(beta, bool) or not isinstance(beta, numbers.Real)
                or not float(beta) > 0):
            raise HitscanError(f"{where}: beta = {beta!r}; expected a number > 0 (or inf)")
        p = self._points(where, "points", points)
        out = np.empty(len(p), np.float32)
        self._accel.winding_number(p, out, float(beta), self._query_threads(where, threads))
        return out

    def contains(self, points: Any, *, votes: int = 3, method: str = "auto",
                 threads: int | None = None) -> np.ndarray:
        """(N,) bool: True for points inside the mesh.

        method="rays" (the default for closed meshes, Scene.topology()["closed"]): each point
        casts `votes` rays (fixed directions, none along an axis or a diagonal) and counts
        their crossings (count_hits, a shared edge or vertex crossed once); a point is inside
        when most counts are odd, so that a ray grazing the surface or running along a face
        does not decide alone. An open mesh raises HitscanError: it has no parity.
        method="winding" (the default for other meshes): inside where the magnitude of the
        winding_number() is 1/2 or more, the robust answer for meshes with holes, gaps or
        overlaps. Points on the surface may go either way."""
        where = "contains()"
        if method not in ("auto", "rays", "winding"):
            raise HitscanError(f"{where}: method = {method!r}; expected 'auto', 'rays' or "
                               "'winding'")
        if isinstance(votes, bool) or not isinstance(votes, numbers.Integral) or not (
                1 <= votes <= len(_VOTE_DIRECTIONS)):
            raise HitscanError(f"{where}: votes = {votes!r}; expected an integer in "
                               f"[1, {len(_VOTE_DIRECTIONS)}]")
        topology = self.topology()
        if method == "auto":
            method = "rays" if topology["closed"] else "winding"
        if method == "winding":
            return np.abs(self.winding_number(points, threads=threads)) >= 0.5
        if not topology["closed"]:
            raise HitscanError(
                f"{where}: the mesh is not closed ({topology['boundary_edges']} boundary, "
                f"{topology['non_manifold_edges']} non-manifold and "
                f"{topology['misoriented_edges']} misoriented edges); ray parity needs a "
                "closed, consistently oriented mesh (method='winding' answers any mesh)")
        p = _rows(where, "points", points)
        n = len(p)
        origins = np.repeat(p, votes, axis=0)
        directions = np.tile(_VOTE_DIRECTIONS[:votes], (n, 1))
        odd = self.count_hits(origins, directions, threads=threads).reshape(n, votes) % 2
        return odd.sum(axis=1) * 2 > votes

    def occupancy(self, points: Any, *, votes: int = 3, method: str = "auto",
                  threads: int | None = None) -> np.ndarray:
        """(N,) float32: 1 inside the mesh, 0 outside (contains() as numbers)."""
        return self.contains(points, votes=votes, method=method,
                             threads=threads).astype(np.float32)

    def topology(self) -> dict:
        """The mesh's edges as the point queries see them (vertices at one position are one,
        degenerate triangles take no part): closed, boundary_edges, non_manifold_edges,
        misoriented_edges and volume (negative when the faces point inwards)."""
        return dict(self._accel.topology())

    def visible(self, p: Any, q: Any, *, eps: float = 1e-6, threads: int | None = None) -> np.ndarray:
        """(N,) bool: True where the open segment from p[i] to q[i] is unobstructed.

        Each end is trimmed by eps times the magnitude of the coordinates there (the largest
        |coordinate| of that point and of the scene's box), so that points lying on a surface
        do not occlude themselves at any scale: 1e-6 is 8 to 17 float32 spacings, 0.1 mm at
        coordinates of 100, whatever the segment's length. Segments shorter than their two
        trims are visible; eps=0 tests the whole open segment.
        """
        where = "visible()"
        pp = self._points(where, "p", p)
        qq = self._points(where, "q", q, len(pp))
        if not isinstance(eps, numbers.Real) or not 0.0 <= float(eps) < 1.0:
            raise HitscanError(f"{where}: eps = {eps!r}; expected 0 <= eps < 1")
        out = np.empty(len(pp), np.bool_)
        self._accel.visible(pp, qq, float(eps), out, self._query_threads(where, threads))
        return out

    def update(self, vertices: Any, *, vertex_normals: Any = None, rebuild: str = "auto",
               max_sah_growth: float = 1.5, threads: int | None = None) -> dict:
        """Moves the mesh's vertices (V, 3), the faces unchanged, and refits the tree to them
        (Wald, Boulos and Shirley 2007) or rebuilds it: rebuild="auto" refits, then rebuilds
        when the refitted tree's SAH cost per unit of surface has grown more than
        max_sah_growth times since it was built; "never" only refits, "always" rebuilds.
        kdtree.sah, octree, naive, dacrt and cuda.bvh2 have no tree to refit and are rebuilt.
        Answers are those of the tree on the new vertices either way. Returns what it did:
        refitted, rebuilt, refit_sah_cost and refit_sah_growth (None without a refit),
        sah_cost, build_sah_cost, sah_growth and seconds. On an error (other vertex count,
        NaN, an interrupted rebuild) the scene is left as it was. Not thread-safe with
        queries on this scene."""
        where = "update()"
        max_sah_growth = update_policy(where, rebuild, max_sah_growth)
        mesh = self.mesh.moved(vertices, vertex_normals=vertex_normals)
        report = self._accel.update(mesh._core, rebuild, max_sah_growth,
                                    self._query_threads(where, threads))
        self.mesh = mesh
        return dict(report)

    def _metadata(self) -> str:
        import json
        return json.dumps({"python": {"shift": self.mesh.shift.tolist(),
                                      "threads": self.threads, "options": self.options}})

    def save(self, path: Any) -> None:
        """Writes the scene to path (hitscan.open reads it back): a versioned, checksummed
        file holding the mesh, the build options and the stored tree, so that a program
        need not build again (a fraction of the build's time to load: README). naive and
        dacrt store no tree and cuda.bvh2 keeps its on the device: those are rebuilt on
        load. The file is written beside path and renamed over it: a failed save leaves an
        earlier file whole."""
        self._accel.save(os.fspath(path), self._metadata())

    def to_bytes(self) -> bytes:
        """The bytes save() writes (hitscan.Scene.from_bytes reads them)."""
        return self._accel.to_bytes(self._metadata())

    @classmethod
    def from_bytes(cls, data: bytes, *, threads: int | None = None) -> Scene:
        """The scene of to_bytes()'s bytes; bad bytes raise HitscanError naming the reason."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise HitscanError(f"from_bytes(): data is {type(data).__name__}; expected bytes")
        threads = 0 if threads is None else _threads("from_bytes()", threads)
        return cls._from_accel(_core.Accel.from_bytes(bytes(data), None, threads))

    def __reduce__(self):
        # Pickled through the saved format: multiprocessing and concurrent.futures workers
        # receive the built tree, not a rebuild.
        return (_scene_from_bytes, (self.to_bytes(),))

    @classmethod
    def _from_accel(cls, accel) -> Scene:
        import json
        try:
            meta = json.loads(accel.metadata).get("python", {}) if accel.metadata else {}
        except ValueError:
            meta = {}  # saved by C++ with other metadata
        shift = np.array(meta.get("shift", [0.0, 0.0, 0.0]), dtype=np.float64)
        vertices, faces = accel.mesh_arrays()
        scene = cls.__new__(cls)
        scene.mesh = Mesh._from_core(accel.mesh, vertices, faces, shift)
        scene.structure = accel.structure
        scene.threads = int(meta.get("threads", 0))
        scene.options = dict(meta.get("options", {"structure": scene.structure,
                                                  "threads": scene.threads}))
        scene._accel = accel
        return scene

    def stats(self) -> dict:
        """Build figures and tree quality: structure, triangles, nodes, leaves, depth,
        memory_bytes, bytes_per_triangle, build_seconds, sah_cost and epo (with the
        traversal_cost and intersection_cost they use), predicted_nodes_per_ray,
        predicted_triangles_per_ray, average_leaf_depth, leaf_size_histogram; after update():
        build_sah_cost (the cost when last built), sah_growth (sah_cost against it per unit
        of surface) and refits (since the last build).
        The first call computes EPO (about a second per million triangles)."""
        return dict(self._accel.stats())

    def node_boxes(self) -> TreeBoxes:
        """Every node of the stored tree with its box, depth and leaf size (see TreeBoxes).
        Raises HitscanError for structures that store no tree (naive, dacrt,
        dacrt.sampled)."""
        d = self._accel.node_boxes()
        lower, upper = d["lower"], d["upper"]
        if self.mesh.shift.any():  # back in the caller's coordinates
            lower, upper = lower + self.mesh.shift, upper + self.mesh.shift
        return TreeBoxes(lower, upper, d["depth"], d["leaf"].view(np.bool_), d["primitives"])

    def __repr__(self) -> str:
        return f"hitscan.Scene({self.structure!r}, {self.mesh.triangle_count} triangles)"


def open_scene(path: Any, mesh: Any = None, *, threads: int | None = None) -> Scene:
    """The scene Scene.save() wrote to path (also hitscan.open). With mesh (a Mesh, a
    trimesh.Trimesh, (vertices, faces), ...), a file saved for another mesh is refused. Files
    that are not saved scenes, of another format or hitscan version, truncated or corrupted
    raise HitscanError naming the reason; the tree is read, not rebuilt (naive, dacrt and
    cuda.bvh2 are rebuilt), its kernels chosen for this machine."""
    where = "open()"
    expected = None
    if mesh is not None:
        pair = isinstance(mesh, tuple) and len(mesh) == 2
        expected = as_mesh(*mesh, where=where) if pair else as_mesh(mesh, where=where)
    scene = Scene._from_accel(_core.Accel.load(os.fspath(path),
                                               expected._core if expected is not None else None,
                                               0 if threads is None else _threads(where, threads)))
    # The core compares the meshes relative to their shifts: a far mesh moved as a whole
    # differs only in its shift.
    if expected is not None and not np.array_equal(expected.shift, scene.mesh.shift):
        raise HitscanError(f"{where}: the scene was saved for another mesh (its origin differs "
                           f"by {(expected.shift - scene.mesh.shift).tolist()})")
    return scene


#: The first bytes of every file Scene.save() writes (query/accel.cpp's scene_magic).
SAVED_SCENE_MAGIC = b"hitscan\x1a"


def is_saved_scene(path: Any) -> bool:
    """Whether path is a file that starts as Scene.save()'s files do (what hitscan.open
    reads; whether the rest is sound, open() checks)."""
    try:
        with open(os.fspath(path), "rb") as f:
            return f.read(len(SAVED_SCENE_MAGIC)) == SAVED_SCENE_MAGIC
    except (OSError, TypeError):
        return False


def _scene_from_bytes(data: bytes) -> Scene:
    return Scene._from_accel(_core.Accel.from_bytes(data, None, 0))


def prepare_rays(where: str, origins: np.ndarray, directions: Any, tmin: Any, tmax: Any,
                 invalid: str = "raise", include_start: bool = False):
    """The rays as the core reads them, from (N, 3) float32 origins, and the indices of the
    invalid ones, which with invalid="miss" are replaced by rays with an empty interval (they
    hit nothing)."""
    o = origins
    d = _ray_rows(where, "directions", directions, len(o))
    t0 = _interval_bound(where, "tmin", tmin, len(o))
    t1 = _interval_bound(where, "tmax", tmax, len(o))
    if not isinstance(include_start, (bool, np.bool_)):
        raise HitscanError(f"{where}: include_start = {include_start!r}; expected True or "
                           "False")
    if invalid == "raise":
        return (o, d, t0, t1), None
    if invalid != "miss":
        raise HitscanError(f"{where}: invalid = {invalid!r}; expected \"raise\" or \"miss\"")
    bad = invalid_rays(o, d, t0, t1)
    index = np.flatnonzero(bad)
    if len(index):
        o, d = o.copy(), d.copy()
        o[index], d[index] = 0.0, (1.0, 0.0, 0.0)
        t0 = np.broadcast_to(t0, len(o)).copy()
        t1 = np.broadcast_to(t1, len(o)).copy()
        t0[index], t1[index] = 0.0, 0.0
    return (o, d, t0, t1), index


def update_policy(where: str, rebuild: Any, max_sah_growth: Any) -> float:
    """Checks an update's rebuild policy ("auto", "never", "always") and its threshold (a
    number >= 1), and returns the threshold as a float."""
    if rebuild not in ("auto", "never", "always"):
        raise HitscanError(f"{where}: rebuild = {rebuild!r}; expected 'auto', 'never' or "
                           "'always'")
    if (isinstance(max_sah_growth, bool) or not isinstance(max_sah_growth, numbers.Real)
            or not float(max_sah_growth) >= 1):
        raise HitscanError(f"{where}: max_sah_growth = {max_sah_growth!r}; expected a "
                           "number >= 1")
    return float(max_sah_growth)


def _exclude_prim(where: str, value: Any, count: int, name: str = "exclude_prim",
                  what: str = "a triangle id") -> np.ndarray | None:
    """exclude_prim as the core reads it: (N,) int32, -1 for none; the core checks the ids
    against the mesh. name and what: for other per-ray ids (an instance's)."""
    if value is None:
        return None
    arr = _array(where, name, value, kinds="iu")
    if arr.ndim == 0:
        arr = np.full(count, arr)
    if arr.shape != (count,):
        raise HitscanError(f"{where}: {name} has shape {arr.shape}; expected ({count},) "
                           f"({what} per ray, -1 for none)")
    if arr.size and (int(arr.min()) < -1 or int(arr.max()) > np.iinfo(np.int32).max):
        i = int(np.argmax((arr < -1) | (arr > np.iinfo(np.int32).max)))
        raise HitscanError(f"{where}: {name}[{i}] = {int(arr[i])}; expected -1 (none) "
                           f"or {what}")
    return np.ascontiguousarray(arr, dtype=np.int32)


#: The rays of contains(): unit directions along no axis, diagonal or simple ratio.
_VOTE_DIRECTIONS = np.array([[0.5773502691896258, 0.5848709578424471, 0.5697276591574563],
                             [-0.6245004513516506, 0.3906250000000000, 0.6763872983288890],
                             [0.2417917628329560, -0.8849779335412190, 0.3978546342017450],
                             [-0.3309438200000000, -0.4413751600000000, -0.8340261500000000],
                             [0.7987456300000000, -0.2131451200000000, -0.5625000000000000]])
_VOTE_DIRECTIONS /= np.linalg.norm(_VOTE_DIRECTIONS, axis=1, keepdims=True)


def _dedup(where: str, dedup: Any) -> bool:
    if dedup not in ("shared", "none"):
        raise HitscanError(f"{where}: dedup = {dedup!r}; expected \"shared\" or \"none\"")
    return dedup == "shared"


def invalid_rays(origins: np.ndarray, directions: np.ndarray, tmin: np.ndarray,
                 tmax: np.ndarray) -> np.ndarray:
    """(N,) bool: the rays the core refuses (NaN or infinite coordinates, a direction whose
    largest component is below 2**-64, NaN or negative tmin/tmax)."""
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(origins).all(axis=1) | ~np.isfinite(directions).all(axis=1)
        bad |= ~(np.abs(directions).max(axis=1, initial=0.0) >= 2.0**-64)
        for bound in (tmin, tmax):
            bad |= np.broadcast_to(np.isnan(bound) | (bound < 0), bad.shape)
    return bad


def presets() -> dict:
    """The build presets: {"fast": {...}, "balanced": {...}, "best": {...}}, each the structure
    and options it selects (defined once, in include/hitscan/options.hpp)."""
    return {k: dict(v) for k, v in _core.Accel.presets().items()}


def _uint_option(where: str, name: str, value: Any) -> int:
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral)
            or not 0 <= value < 2**32):
        raise HitscanError(f"{where}: {name} = {value!r}; expected a non-negative integer")
    return int(value)


def _float_option(where: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise HitscanError(f"{where}: {name} = {value!r}; expected a number")
    return float(value)


def _str_option(where: str, name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise HitscanError(f"{where}: {name} = {value!r}; expected a string")
    return value


def _bool_option(where: str, name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise HitscanError(f"{where}: {name} = {value!r}; expected True or False")
    return bool(value)


@dataclass(frozen=True)
class BuildOption:
    """One keyword of build(), as the native module describes it (the one description of the
    build options for Python: python/bindings/build_options.hpp)."""
    name: str
    check: str   # count, positive, cost, positive_cost, name or switch
    help: str
    default: Any  # BuildOptions' default, which is the balanced preset's

    @property
    def python_type(self) -> type:
        return _CHECKS[self.check][0]


#: build()'s keywords past structure, preset and threads, in the order of the description.
BUILD_OPTIONS: dict[str, BuildOption] = {
    f[0]: BuildOption(*f) for f in _core.build_option_fields()}

#: check -> (Python type, the function that checks a value of it)
_CHECKS = {"count": (int, _uint_option), "positive": (int, _uint_option),
           "cost": (float, _float_option), "positive_cost": (float, _float_option),
           "name": (str, _str_option), "switch": (bool, _bool_option)}


def build(mesh: Any, faces: Any = None, *, structure: str | None = None,
          preset: str = "balanced", threads: int = 0, progress: Any = None,
          **options: Any) -> Scene:
    where = "build()"
    unknown = [k for k in options if k not in BUILD_OPTIONS]
    if unknown:
        raise TypeError(f"{where} got an unexpected keyword argument {unknown[0]!r}; build "
                        f"options: {', '.join(BUILD_OPTIONS)}")
    m = as_mesh(mesh, faces, where)
    all_presets = presets()
    if preset not in all_presets:
        raise HitscanError(f"{where}: preset = {preset!r}; expected one of: "
                           f"{', '.join(all_presets)}")
    chosen = dict(all_presets[preset])
    if structure is not None:
        if not isinstance(structure, str):
            raise HitscanError(f"{where}: structure = {structure!r}; expected a name from "
                               f"hitscan.structures(): {', '.join(structures())}")
        chosen["structure"] = structure
    for name, value in options.items():
        if value is not None:  # None: the preset's value
            chosen[name] = _CHECKS[BUILD_OPTIONS[name].check][1](where, name, value)
    chosen["threads"] = _threads(where, threads)
    return Scene(m, chosen, build_progress(where, progress))


def _describe_build() -> None:
    """build()'s docstring and signature, from BUILD_OPTIONS: help(), IDEs and inspect show
    every option with its type, though build() takes them as **options."""
    import inspect
    import textwrap

    lines = [
        "Build an acceleration structure.",
        "",
        "mesh: a hitscan.Mesh, a trimesh.Trimesh, a file path, or (V, 3) vertices with faces.",
        "preset: \"fast\", \"balanced\" (default) or \"best\"; it picks the structure and the "
        "options below, and any option given explicitly (not None) overrides it (see "
        "hitscan.presets()).",
        "structure: one of hitscan.structures(); the default is the preset's (\"bvh8\").",
        "threads: threads for the build and, by default, for queries (0 = all cores).",
        "progress: True draws a bar per build stage on stderr (tqdm); a callable(stage, done) "
        "hears each stage's name (\"bvh2.binned\", \"bvh2.optimized\", ...) and its share done "
        "in [0, 1], or -1 where the stage cannot tell, on the calling thread every 20 ms or so "
        "and with 1 at its end; what it raises stops the build and is re-raised. Collapsing to "
        "a wide tree reports nothing.",
    ]
    for o in BUILD_OPTIONS.values():
        lines.append(f"{o.name}: {o.help} (default {o.default!r}).")
    wrapped = []
    for line in lines:
        wrapped += textwrap.wrap(line, 92, subsequent_indent="    ") or [""]
    build.__doc__ = "\n".join(wrapped)
    P = inspect.Parameter
    params = [P("mesh", P.POSITIONAL_OR_KEYWORD, annotation=Any),
              P("faces", P.POSITIONAL_OR_KEYWORD, default=None, annotation=Any),
              P("structure", P.KEYWORD_ONLY, default=None, annotation=Optional[str]),
              P("preset", P.KEYWORD_ONLY, default="balanced", annotation=str),
              P("threads", P.KEYWORD_ONLY, default=0, annotation=int),
              P("progress", P.KEYWORD_ONLY, default=None, annotation=Any)]
    params += [P(o.name, P.KEYWORD_ONLY, default=None, annotation=Optional[o.python_type])
               for o in BUILD_OPTIONS.values()]
    build.__signature__ = inspect.Signature(params, return_annotation=Scene)


_describe_build()
