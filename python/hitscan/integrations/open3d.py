"""Open3D's RaycastingScene (open3d.t.geometry.RaycastingScene) over hitscan, with numpy
arrays in and out (Open3D tensors are read through .numpy()):

    from hitscan.integrations.open3d import RaycastingScene
    scene = RaycastingScene()
    mesh_id = scene.add_triangles(vertices, triangles)
    ans = scene.cast_rays(rays)                 # rays (..., 6): origin, direction
    ans["t_hit"], ans["geometry_ids"], ans["primitive_ids"], ans["primitive_uvs"]

Differences from Open3D: results are numpy arrays; a ray through an edge shared by two
triangles counts one intersection there; on closed meshes compute_signed_distance takes its
side from the pseudo-normal at the closest point (no rays) and compute_occupancy lets
nsamples rays vote (Scene.contains, 3 when nsamples is 1); on other meshes both take it from
the winding number (inside where its magnitude is 1/2 or more), where Open3D's ray votes
depend on the directions drawn.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..api import HitscanError, build

__all__ = ["RaycastingScene"]


class RaycastingScene:
    """Triangle meshes added one by one, queried together. Adding a mesh after a query
    rebuilds the scene on the next one."""

    INVALID_ID = np.uint32(0xFFFFFFFF)

    def __init__(self, nthreads: int = 0, **options: Any):
        self._threads = int(nthreads)
        self._options = options
        self._vertices: list[np.ndarray] = []
        self._faces: list[np.ndarray] = []
        self._first_prim = [0]  # the id of each geometry's first triangle in the scene
        self._scene = None

    def add_triangles(self, vertex_positions: Any, triangle_indices: Any = None) -> int:
        """Add a mesh: (V, 3) vertices and (F, 3) triangle indices, or an object with
        vertices and triangles (an Open3D TriangleMesh, legacy or tensor, a trimesh.Trimesh).
        Returns its geometry id (0, 1, ... in the order added)."""
        if triangle_indices is None:
            vertex_positions, triangle_indices = _mesh_arrays(vertex_positions)
        v = _numpy(vertex_positions).astype(np.float64).reshape(-1, 3)
        f = _numpy(triangle_indices).astype(np.int64).reshape(-1, 3)
        offset = sum(len(x) for x in self._vertices)
        self._vertices.append(v)
        self._faces.append(f + offset)
        self._first_prim.append(self._first_prim[-1] + len(f))
        self._scene = None
        return len(self._faces) - 1

    @property
    def scene(self):
        """The hitscan.Scene over every mesh added so far."""
        if self._scene is None:
            if not self._faces:
                raise HitscanError("RaycastingScene: no triangles added")
            self._scene = build(np.concatenate(self._vertices), np.concatenate(self._faces),
                                threads=self._threads, **self._options)
        return self._scene

    def _split(self, prim: np.ndarray):
        """(geometry_ids, primitive_ids) of scene triangle ids, INVALID_ID for -1."""
        first = np.asarray(self._first_prim)
        ok = prim >= 0
        geometry = np.full(prim.shape, self.INVALID_ID, np.uint32)
        local = np.full(prim.shape, self.INVALID_ID, np.uint32)
        g = np.searchsorted(first, prim[ok], side="right") - 1
        geometry[ok] = g
        local[ok] = prim[ok] - first[g]
        return geometry, local

    def cast_rays(self, rays: Any, nthreads: int = 0) -> dict:
        """The first hit of each ray (..., 6): t_hit (inf on a miss), geometry_ids,
        primitive_ids (INVALID_ID on a miss), primitive_uvs (..., 2), primitive_normals
        (..., 3, unit geometric normals; 0 on a miss)."""
        shape, o, d = _ray_arrays(rays)
        hits = self.scene.intersect(o, d, threads=nthreads or None, invalid="miss")
        geometry, local = self._split(hits.prim)
        normals = np.nan_to_num(hits.normals(), nan=0.0).astype(np.float32)
        return {"t_hit": hits.t.reshape(shape), "geometry_ids": geometry.reshape(shape),
                "primitive_ids": local.reshape(shape),
                "primitive_uvs": np.stack([hits.u, hits.v], axis=-1).reshape(shape + (2,)),
                "primitive_normals": normals.reshape(shape + (3,))}

    def test_occlusions(self, rays: Any, tnear: float = 0.0, tfar: float = np.inf,
                        nthreads: int = 0) -> np.ndarray:
        """(...,) bool: whether something lies between tnear and tfar along each ray."""
        shape, o, d = _ray_arrays(rays)
        return self.scene.occluded(o, d, tmin=tnear, tmax=tfar, threads=nthreads or None,
                                   invalid="miss").reshape(shape)

    def count_intersections(self, rays: Any, nthreads: int = 0) -> np.ndarray:
        """(...,) int32: the crossings along each ray (t > 0)."""
        shape, o, d = _ray_arrays(rays)
        counts = self.scene.count_hits(o, d, threads=nthreads or None, invalid="miss")
        return counts.astype(np.int32).reshape(shape)

    def list_intersections(self, rays: Any, nthreads: int = 0) -> dict:
        """Every crossing: ray_splits (N + 1,), ray_ids, geometry_ids, primitive_ids,
        primitive_uvs (H, 2) and t_hit, sorted by ray, then t."""
        shape, o, d = _ray_arrays(rays)
        hits = self.scene.intersect_all(o, d, threads=nthreads or None, invalid="miss")
        geometry, local = self._split(hits.prim)
        return {"ray_splits": hits.offsets.astype(np.uint32), "ray_ids": hits.ray.astype(np.uint32),
                "geometry_ids": geometry, "primitive_ids": local,
                "primitive_uvs": np.stack([hits.u, hits.v], axis=-1), "t_hit": hits.t}

    def compute_closest_points(self, query_points: Any, nthreads: int = 0) -> dict:
        """points (..., 3), geometry_ids, primitive_ids, primitive_uvs (..., 2) and
        primitive_normals (..., 3) of the closest point of the surface to each point."""
        shape, p = _point_arrays(query_points)
        c = self.scene.closest_points(p, threads=nthreads or None)
        geometry, local = self._split(c.prim)
        return {"points": c.point.reshape(shape + (3,)), "geometry_ids": geometry.reshape(shape),
                "primitive_ids": local.reshape(shape),
                "primitive_uvs": np.stack([c.u, c.v], axis=-1).reshape(shape + (2,)),
                "primitive_normals": c.normals().astype(np.float32).reshape(shape + (3,))}

    def compute_distance(self, query_points: Any, nthreads: int = 0) -> np.ndarray:
        shape, p = _point_arrays(query_points)
        return self.scene.distance(p, threads=nthreads or None).reshape(shape)

    def compute_signed_distance(self, query_points: Any, nthreads: int = 0,
                                nsamples: int = 1) -> np.ndarray:
        """Negative inside. nsamples is accepted and unused: the side comes from the
        pseudo-normal at the closest point (closed meshes) or the winding number (others)."""
        shape, p = _point_arrays(query_points)
        return self.scene.signed_distance(p, threads=nthreads or None).reshape(shape)

    def compute_occupancy(self, query_points: Any, nthreads: int = 0,
                          nsamples: int = 1) -> np.ndarray:
        """1 inside, 0 outside, as float32: on closed meshes an odd count of crossings along
        most of max(nsamples, 3) rays (at most 5), on others the winding number."""
        shape, p = _point_arrays(query_points)
        votes = min(max(int(nsamples), 3), 5)
        return self.scene.occupancy(p, votes=votes, threads=nthreads or None).reshape(shape)


def _numpy(x: Any) -> np.ndarray:
    """Open3D tensors and vectors, torch tensors and array-likes as numpy arrays."""
    if hasattr(x, "numpy") and not isinstance(x, np.ndarray):
        x = x.numpy()
    return np.asarray(x)


def _mesh_arrays(mesh: Any):
    if hasattr(mesh, "vertex") and hasattr(mesh, "triangle"):  # open3d.t TriangleMesh
        return mesh.vertex.positions, mesh.triangle.indices
    if hasattr(mesh, "vertices") and hasattr(mesh, "triangles"):  # legacy TriangleMesh
        return mesh.vertices, mesh.triangles
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):  # trimesh
        return mesh.vertices, mesh.faces
    raise HitscanError(f"add_triangles(): a {type(mesh).__name__} is no mesh; expected "
                       "vertices and triangle indices, or a mesh object")


def _ray_arrays(rays: Any):
    r = _numpy(rays)
    if r.ndim < 1 or r.shape[-1] != 6:
        raise HitscanError(f"rays has shape {r.shape}; expected (..., 6): origin, direction")
    flat = r.reshape(-1, 6)
    return r.shape[:-1], flat[:, :3], flat[:, 3:]


def _point_arrays(points: Any):
    p = _numpy(points)
    if p.ndim < 1 or p.shape[-1] != 3:
        raise HitscanError(f"query_points has shape {p.shape}; expected (..., 3)")
    return p.shape[:-1], p.reshape(-1, 3)
