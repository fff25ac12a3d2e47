"""The public Python API: meshes, building a scene, and the three batch queries.

This layer checks shapes and dtypes and converts arrays to what the native core reads
(float32 rows for rays, float32/float64 vertices, int32/int64/uint32 faces); the core checks
values (NaN, infinities, index ranges, zero-length directions) and raises HitscanError.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from . import _core
from ._core import HitscanError
from .progress import build_progress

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
    """value as an array of one of the dtype kinds (f: float, i/u: integer)."""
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
    """

    def __init__(self, vertices: Any, faces: Any, *, _where: str = "Mesh()"):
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
        if np.may_share_memory(v, vertices):
            v = v.copy()
        if np.may_share_memory(f, faces):
            f = f.copy()
        self._core = _core.Mesh(v, f)  # validates values; raises HitscanError
        self.vertices = v
        self.faces = f
        self.vertices.flags.writeable = False
        self.faces.flags.writeable = False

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
        return np.array(self._core.bounds, dtype=np.float64)

    def __repr__(self) -> str:
        return f"hitscan.Mesh({self.vertex_count} vertices, {self.triangle_count} triangles)"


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


class Hits:
    """Closest-hit results, each an (N,) array: t (inf on a miss), prim (-1 on a miss), u, v.

    Barycentrics: the hit point is (1 - u - v) * v0 + u * v1 + v * v2.
    counters: a TraversalCounters when the query was made with stats=True, else None.
    """

    __slots__ = ("t", "prim", "u", "v", "counters")

    def __init__(self, t: np.ndarray, prim: np.ndarray, u: np.ndarray, v: np.ndarray,
                 counters: TraversalCounters | None = None):
        self.t, self.prim, self.u, self.v = t, prim, u, v
        self.counters = counters

    @staticmethod
    def concatenate(parts: list[Hits]) -> Hits:
        """One Hits from the results of consecutive batches (counters kept if all have them)."""
        cat = {f: np.concatenate([getattr(h, f) for h in parts]) for f in ("t", "prim", "u", "v")}
        counters = None
        if parts and all(h.counters is not None for h in parts):
            counters = TraversalCounters(0)
            for f in TraversalCounters.__slots__:
                setattr(counters, f, np.concatenate([getattr(h.counters, f) for h in parts]))
        return Hits(**cat, counters=counters)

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

    def _rays(self, where: str, origins: Any, directions: Any, tmin: Any, tmax: Any):
        o = _ray_rows(where, "origins", origins)
        d = _ray_rows(where, "directions", directions, len(o))
        return (o, d, _interval_bound(where, "tmin", tmin, len(o)),
                _interval_bound(where, "tmax", tmax, len(o)))

    def _query_threads(self, where: str, threads: Any) -> int:
        return self.threads if threads is None else _threads(where, threads)

    def intersect(self, origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf, *,
                  threads: int | None = None, stats: bool = False) -> Hits:
        """Closest hit of each ray in the open interval (tmin, tmax).

        origins, directions: (N, 3); directions need not be unit length (t is measured in
        units of each direction's length). tmin, tmax: scalars or (N,) arrays.
        stats=True also counts the work per ray (hits.counters), in a separate kernel
        instance: queries without it pay nothing.
        """
        where = "intersect()"
        rays = self._rays(where, origins, directions, tmin, tmax)
        n = len(rays[0])
        hits = Hits(np.empty(n, np.float32), np.empty(n, np.int32), np.empty(n, np.float32),
                    np.empty(n, np.float32), TraversalCounters(n) if stats else None)
        self._accel.intersect(*rays, hits.t, hits.prim, hits.u, hits.v,
                              self._query_threads(where, threads),
                              hits.counters.arrays() if stats else None)
        return hits

    def occluded(self, origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf, *,
                 threads: int | None = None, stats: bool = False):
        """(N,) bool: True where something lies in (tmin, tmax) along the ray (shadow rays).

        With stats=True, returns (mask, TraversalCounters).
        """
        where = "occluded()"
        rays = self._rays(where, origins, directions, tmin, tmax)
        out = np.empty(len(rays[0]), np.bool_)
        counters = TraversalCounters(len(out)) if stats else None
        self._accel.occluded(*rays, out, self._query_threads(where, threads),
                             counters.arrays() if stats else None)
        return (out, counters) if stats else out

    def visible(self, p: Any, q: Any, *, eps: float = 1e-6, threads: int | None = None) -> np.ndarray:
        """(N,) bool: True where the open segment from p[i] to q[i] is unobstructed.

        Each end is trimmed by eps times the magnitude of the coordinates there (the largest
        |coordinate| of that point and of the scene's box), so that points lying on a surface
        do not occlude themselves at any scale: 1e-6 is 8 to 17 float32 spacings, 0.1 mm at
        coordinates of 100, whatever the segment's length. Segments shorter than their two
        trims are visible; eps=0 tests the whole open segment.
        """
        where = "visible()"
        pp = _ray_rows(where, "p", p)
        qq = _ray_rows(where, "q", q, len(pp))
        if not isinstance(eps, numbers.Real) or not 0.0 <= float(eps) < 1.0:
            raise HitscanError(f"{where}: eps = {eps!r}; expected 0 <= eps < 1")
        out = np.empty(len(pp), np.bool_)
        self._accel.visible(pp, qq, float(eps), out, self._query_threads(where, threads))
        return out

    def stats(self) -> dict:
        """Build figures and tree quality: structure, triangles, nodes, leaves, depth,
        memory_bytes, bytes_per_triangle, build_seconds, sah_cost and epo (with the
        traversal_cost and intersection_cost they use), predicted_nodes_per_ray,
        predicted_triangles_per_ray, average_leaf_depth, leaf_size_histogram.
        The first call computes EPO (about a second per million triangles)."""
        return dict(self._accel.stats())

    def node_boxes(self) -> TreeBoxes:
        """Every node of the stored tree with its box, depth and leaf size (see TreeBoxes).
        Raises HitscanError for structures that store no tree (naive, dacrt,
        dacrt.sampled)."""
        d = self._accel.node_boxes()
        return TreeBoxes(d["lower"], d["upper"], d["depth"], d["leaf"].view(np.bool_),
                         d["primitives"])

    def __repr__(self) -> str:
        return f"hitscan.Scene({self.structure!r}, {self.mesh.triangle_count} triangles)"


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
