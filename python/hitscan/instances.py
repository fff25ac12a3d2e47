"""Two-level scenes: built meshes placed many times by affine transforms.

    tree = hitscan.build(tree_mesh)                       # built once
    forest = hitscan.build_instances([tree, rock], transforms, mesh_index)
    hits = forest.intersect(origins, directions)          # hits.instance, hits.prim, hits.t

A mesh placed a thousand times is stored and built once: the scene keeps one tree per mesh
and a small top-level tree over the instances' world boxes, and maps each ray into an
instance's space as it reaches it. Moving instances (set_transforms) refits the top level
only.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from . import _core
from ._core import HitscanError
from .api import (Hits, Scene, _array, _exclude_prim, _ray_rows, _threads, as_mesh, build,
                  prepare_rays, update_policy)
from .surface import surface_normals, surface_points


def _transforms(where: str, value: Any, count: int | None = None) -> np.ndarray:
    """(K, 3, 4) float64 from (K, 3, 4) or (K, 4, 4) (last row 0 0 0 1), or one (3, 4) or
    (4, 4) matrix."""
    arr = _array(where, "transforms", value)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] not in ((3, 4), (4, 4)):
        raise HitscanError(f"{where}: transforms has shape {arr.shape}; expected (K, 3, 4) or "
                           "(K, 4, 4): one affine matrix per instance")
    arr = arr.astype(np.float64)
    if arr.shape[1] == 4:
        last = arr[:, 3]
        bad = ~(last == (0.0, 0.0, 0.0, 1.0)).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise HitscanError(f"{where}: transforms[{i}] has last row {last[i].tolist()}; "
                               "expected [0, 0, 0, 1] (an affine map)")
        arr = arr[:, :3]
    if count is not None and len(arr) != count:
        raise HitscanError(f"{where}: {len(arr)} transforms; expected {count} (one per "
                           "instance)")
    return np.ascontiguousarray(arr)


class InstanceHits(Hits):
    """Closest hits of an instanced scene: t, prim (the triangle's id in its instance's mesh)
    and u, v as in Hits, and instance, (N,) int32, -1 on a miss. points() and normals() are
    in world space."""

    __slots__ = ("instance", "_scene")

    def __init__(self, t, prim, instance, u, v, scene, invalid=None):
        super().__init__(t, prim, u, v, None, None, invalid)
        self.instance = instance
        self._scene = scene

    def _by_mesh(self, compute) -> np.ndarray:
        """compute(scene of mesh k, rows of its hits, M (n, 3, 3), t (n, 3)) -> (n, 3) per
        mesh, gathered into (N, 3) float64, NaN for misses."""
        out = np.full((len(self.t), 3), np.nan)
        s = self._scene
        hit = self.prim >= 0
        mesh_of = np.where(hit, s.mesh_index[np.maximum(self.instance, 0)], -1)
        for k, mesh_scene in enumerate(s.meshes):
            rows = np.flatnonzero(mesh_of == k)
            if len(rows):
                m = s.transforms[self.instance[rows]]
                out[rows] = compute(mesh_scene, rows, m[:, :, :3], m[:, :, 3])
        return out

    def points(self) -> np.ndarray:
        """(N, 3) float64 world points: the barycentric point of the mesh's triangle, mapped
        by its instance's transform; NaN on a miss."""
        def compute(scene, rows, m, t):
            local = surface_points(scene.mesh, self.prim[rows], self.u[rows], self.v[rows])
            return np.einsum("nij,nj->ni", m, local) + t
        return self._by_mesh(compute)

    def normals(self, smooth: bool = False) -> np.ndarray:
        """(N, 3) float64 unit world normals: the mesh's normal mapped by the inverse
        transpose of its instance's linear part, turned over by mirroring maps (so that
        smooth=False gives the mapped triangle's own winding normal); NaN on a miss."""
        def compute(scene, rows, m, _t):
            local = surface_normals(scene.mesh, self.prim[rows], self.u[rows], self.v[rows],
                                    smooth)
            n = np.einsum("nji,nj->ni", np.linalg.inv(m), local)
            n *= np.sign(np.linalg.det(m))[:, None]
            return n / np.linalg.norm(n, axis=1, keepdims=True)
        return self._by_mesh(compute)

    def __repr__(self) -> str:
        return f"hitscan.InstanceHits({len(self)} rays, {int(self.hit.sum())} hits)"


def _exclusion(where: str, exclude: Any, count: int):
    """(prim, instance) int32 arrays from exclude = (prim, instance), or (None, None)."""
    if exclude is None:
        return None, None
    if not isinstance(exclude, (tuple, list)) or len(exclude) != 2:
        raise HitscanError(f"{where}: exclude = {type(exclude).__name__}; expected a pair "
                           "(prim, instance) of (N,) arrays, -1 for none")
    return (_exclude_prim(where, exclude[0], count, "exclude prim", "a triangle id"),
            _exclude_prim(where, exclude[1], count, "exclude instance", "an instance"))


class Instances:
    """Meshes (Scenes, built once) placed by affine transforms (hitscan.build_instances).

    meshes: the Scenes; transforms: (K, 3, 4) float64, world = M[:, :3] @ p + M[:, 3];
    mesh_index: (K,) which mesh each instance places. Queries take world-space rays, are
    thread-safe and release the GIL; a mesh updated (Scene.update) under its instances is
    refused until set_transforms() refits the top level to it.
    """

    def __init__(self, meshes: list[Scene], transforms: np.ndarray, mesh_index: np.ndarray,
                 threads: int):
        self.meshes = list(meshes)
        self.transforms = transforms
        self.transforms.flags.writeable = False
        self.mesh_index = mesh_index
        self.mesh_index.flags.writeable = False
        self.threads = threads
        self._core = _core.Instances.build([m._accel for m in self.meshes],
                                           self._core_transforms(transforms),
                                           mesh_index.astype(np.uint32), threads)

    def _core_transforms(self, transforms: np.ndarray) -> np.ndarray:
        """The maps from each mesh's core coordinates (its vertices less Mesh.shift) to the
        world: the shift folded into the translation, in float64, then float32."""
        shifts = np.array([m.mesh.shift for m in self.meshes]).reshape(-1, 3)
        out = transforms.copy()
        if len(out) and shifts.any():
            out[:, :, 3] += np.einsum("nij,nj->ni", out[:, :, :3], shifts[self.mesh_index])
        with np.errstate(over="ignore"):
            return np.ascontiguousarray(out, dtype=np.float32)

    def __len__(self) -> int:
        return len(self.transforms)

    def _query_threads(self, where: str, threads: Any) -> int:
        return self.threads if threads is None else _threads(where, threads)

    def intersect(self, origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf, *,
                  threads: int | None = None, invalid: str = "raise",
                  include_start: bool = False, exclude: Any = None) -> InstanceHits:
        """Closest hit of each world-space ray in (tmin, tmax), as Scene.intersect (invalid,
        include_start alike). exclude: (prim, instance), two (N,) arrays: ray i never reports
        triangle prim[i] of instance instance[i] (-1: none), the surface a secondary ray
        leaves. Returns InstanceHits: t, prim, instance, u, v."""
        where = "intersect()"
        rays, bad = prepare_rays(where, _ray_rows(where, "origins", origins), directions, tmin,
                                 tmax, invalid, include_start)
        n = len(rays[0])
        ex_prim, ex_instance = _exclusion(where, exclude, n)
        hits = InstanceHits(np.empty(n, np.float32), np.empty(n, np.int32),
                            np.empty(n, np.int32), np.empty(n, np.float32),
                            np.empty(n, np.float32), self, bad)
        self._core.intersect(*rays, hits.t, hits.prim, hits.instance, hits.u, hits.v,
                             self._query_threads(where, threads), bool(include_start),
                             ex_prim, ex_instance)
        return hits

    def occluded(self, origins: Any, directions: Any, tmin: Any = 0.0, tmax: Any = np.inf, *,
                 threads: int | None = None, invalid: str = "raise",
                 exclude: Any = None) -> np.ndarray:
        """(N,) bool: True where something lies in (tmin, tmax) along the ray. invalid and
        exclude as for intersect()."""
        where = "occluded()"
        rays, _ = prepare_rays(where, _ray_rows(where, "origins", origins), directions, tmin,
                               tmax, invalid)
        out = np.empty(len(rays[0]), np.bool_)
        ex_prim, ex_instance = _exclusion(where, exclude, len(out))
        self._core.occluded(*rays, out, self._query_threads(where, threads), ex_prim,
                            ex_instance)
        return out

    def visible(self, p: Any, q: Any, *, eps: float = 1e-6,
                threads: int | None = None) -> np.ndarray:
        """(N,) bool: True where the open segment p[i]..q[i] is unobstructed, each end
        trimmed as Scene.visible trims it."""
        where = "visible()"
        pp = _ray_rows(where, "p", p)
        qq = _ray_rows(where, "q", q, len(pp))
        if isinstance(eps, bool) or not isinstance(eps, numbers.Real):
            raise HitscanError(f"{where}: eps = {eps!r}; expected 0 <= eps < 1")
        out = np.empty(len(pp), np.bool_)
        self._core.visible(pp, qq, float(eps), out, self._query_threads(where, threads))
        return out

    def set_transforms(self, transforms: Any, *, rebuild: str = "auto",
                       max_sah_growth: float = 1.5, threads: int | None = None) -> dict:
        """New transforms (K, 3, 4) or (K, 4, 4), one per instance; the meshes are untouched
        and the top level is refitted (rebuild="never"), rebuilt ("always"), or refitted and
        rebuilt when its SAH cost per unit of instance surface grew more than max_sah_growth
        times since it was built ("auto"). Also the call that follows a mesh's
        Scene.update(). Returns what it did, as Scene.update does. Bad transforms change
        nothing."""
        where = "set_transforms()"
        max_sah_growth = update_policy(where, rebuild, max_sah_growth)
        arr = _transforms(where, transforms, len(self))
        report = self._core.set_transforms(self._core_transforms(arr), rebuild, max_sah_growth,
                                           self._query_threads(where, threads))
        self.transforms = arr
        self.transforms.flags.writeable = False
        return dict(report)

    def flatten(self) -> tuple:
        """(mesh, offsets): every instance's triangles mapped to the world (float64) as one
        hitscan.Mesh, and (K + 1,) int64 offsets: instance i's triangle p is the flattened
        mesh's triangle offsets[i] + p."""
        from .api import Mesh
        vertices, faces, counts = [], [], []
        base = 0
        for i, k in enumerate(self.mesh_index):
            mesh = self.meshes[k].mesh
            m = self.transforms[i]
            vertices.append(mesh.vertices.astype(np.float64) @ m[:, :3].T + m[:, 3])
            faces.append(mesh.faces.astype(np.int64) + base)
            base += mesh.vertex_count
            counts.append(mesh.triangle_count)
        offsets = np.concatenate([[0], np.cumsum(counts, dtype=np.int64)]).astype(np.int64)
        if not vertices:
            raise HitscanError("flatten(): the scene has no instances")
        return Mesh(np.concatenate(vertices), np.concatenate(faces)), offsets

    def bounds(self) -> np.ndarray:
        """(2, 3) float64: the world box around every instance."""
        lo, hi = self._core.world_bounds()
        return np.array([lo, hi], dtype=np.float64)

    def stats(self) -> dict:
        """instances, meshes, triangles (over every instance: what flattening would hold),
        mesh_triangles (stored), top_nodes, top_depth, memory_bytes = top_memory_bytes (top
        tree, transforms, boxes) + mesh_memory_bytes (each mesh's structure once),
        top_build_seconds (the last build or refit of the top level), top_sah_cost,
        top_build_sah_cost and top_refits."""
        return dict(self._core.stats())

    def __reduce__(self):
        # The meshes pickle through the saved format; the top level is rebuilt (milliseconds).
        return (_instances_from, (self.meshes, np.asarray(self.transforms),
                                  np.asarray(self.mesh_index), self.threads))

    def __repr__(self) -> str:
        return (f"hitscan.Instances({len(self)} instances of {len(self.meshes)} meshes, "
                f"{self.stats()['triangles']} triangles)")


def _instances_from(meshes, transforms, mesh_index, threads) -> Instances:
    return Instances(meshes, np.array(transforms), np.array(mesh_index), threads)


def build_instances(meshes: Any, transforms: Any, mesh_index: Any = None, *,
                    structure: str | None = None, preset: str = "balanced", threads: int = 0,
                    **options: Any) -> Instances:
    """A two-level scene: instance i places meshes[mesh_index[i]] by transforms[i].

    meshes: a list of Scenes (built once, shared with any other use) or of anything
        hitscan.build takes (a Mesh, a trimesh.Trimesh, a path), built here with structure,
        preset and the build options; or one such mesh.
    transforms: (K, 3, 4) or (K, 4, 4) affine matrices, world = M[:, :3] @ p + M[:, 3]
        (float64; mapped rays are computed in double).
    mesh_index: (K,) ints; may be left out with one mesh (all instances place it) or with
        as many meshes as transforms (instance i places mesh i).
    threads: for the builds and, by default, the queries (0 = all cores).
    """
    where = "build_instances()"
    threads = _threads(where, threads)
    if isinstance(meshes, (list, tuple)):
        given = list(meshes)
    else:
        given = [meshes]
    scenes = []
    for m in given:
        if isinstance(m, Scene):
            scenes.append(m)
        else:
            scenes.append(build(as_mesh(m, where=where), structure=structure, preset=preset,
                                threads=threads, **options))
    arr = _transforms(where, transforms)
    if mesh_index is None:
        if len(scenes) == 1:
            index = np.zeros(len(arr), np.int64)
        elif len(scenes) == len(arr):
            index = np.arange(len(arr), dtype=np.int64)
        else:
            raise HitscanError(f"{where}: mesh_index is needed for {len(scenes)} meshes and "
                               f"{len(arr)} transforms")
    else:
        index = _array(where, "mesh_index", mesh_index, kinds="iu")
        if index.shape != (len(arr),):
            raise HitscanError(f"{where}: mesh_index has shape {index.shape}; expected "
                               f"({len(arr)},), one per transform")
        if index.size and (int(index.min()) < 0 or int(index.max()) >= len(scenes)):
            i = int(np.argmax((index < 0) | (index >= len(scenes))))
            raise HitscanError(f"{where}: mesh_index[{i}] = {int(index[i])}; expected an "
                               f"index in [0, {len(scenes)})")
        index = index.astype(np.int64)
    return Instances(scenes, arr, index, threads)
