"""trimesh.ray's interface over hitscan:

    import trimesh
    from hitscan.integrations.trimesh import RayMeshIntersector
    mesh = trimesh.load("scene.ply")
    mesh.ray = RayMeshIntersector(mesh)          # mesh.contains() and friends use it too
    locations, index_ray, index_tri = mesh.ray.intersects_location(origins, directions)

Every method answers with one native query: all hits in one traversal per ray (not one cast
per depth with offsets), closest hits, occlusion, and inside tests by voting rays.
Rays that are invalid (NaN, zero directions) miss, as they do in trimesh. Differences from
trimesh's own intersectors: multiple hits come sorted by ray, then by
distance (trimesh lists them by depth); a ray through an edge shared by two triangles reports
one crossing there; contains_points needs a closed mesh (else HitscanError).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..api import build

__all__ = ["RayMeshIntersector"]


class RayMeshIntersector:
    """hitscan's queries with trimesh.ray.ray_pyembree.RayMeshIntersector's methods.

    mesh: a trimesh.Trimesh (or anything with vertices and faces). The scene is built on the
    first query and rebuilt when the mesh changes (as trimesh's intersectors are). options:
    hitscan.build()'s keywords (structure=, preset=, threads=, ...).
    """

    def __init__(self, mesh: Any, **options: Any):
        self.mesh = mesh
        self._options = options
        self._scene = None
        self._built_for = None

    @property
    def scene(self):
        """The hitscan.Scene over the mesh as it is now."""
        key = _mesh_key(self.mesh)
        if self._scene is None or key != self._built_for:
            self._scene = build(np.asarray(self.mesh.vertices), np.asarray(self.mesh.faces),
                                **self._options)
            self._built_for = key
        return self._scene

    def intersects_id(self, ray_origins: Any, ray_directions: Any, multiple_hits: bool = True,
                      max_hits: int | None = None, return_locations: bool = False):
        """(index_tri, index_ray[, locations]): the triangles each ray hits, every one along
        the ray (multiple_hits, the nearest max_hits of them when given) or the first; int64
        indices and float64 (m, 3) locations, sorted by ray, then along it."""
        o, d = _rays(ray_origins, ray_directions)
        scene = self.scene
        if multiple_hits:
            hits = scene.intersect_all(o, d, max_hits=max_hits, invalid="miss")
            index_tri = hits.prim.astype(np.int64)
            index_ray = hits.ray.astype(np.int64)
            locations = hits.points() if return_locations else None
        else:
            first = scene.intersect(o, d, invalid="miss")
            index_ray = np.flatnonzero(first.hit)
            index_tri = first.prim[index_ray].astype(np.int64)
            locations = first.points()[index_ray] if return_locations else None
        if return_locations:
            return index_tri, index_ray, locations
        return index_tri, index_ray

    def intersects_location(self, ray_origins: Any, ray_directions: Any,
                            multiple_hits: bool = True, max_hits: int | None = None):
        """(locations, index_ray, index_tri), as intersects_id with return_locations."""
        index_tri, index_ray, locations = self.intersects_id(
            ray_origins, ray_directions, multiple_hits=multiple_hits, max_hits=max_hits,
            return_locations=True)
        return locations, index_ray, index_tri

    def intersects_first(self, ray_origins: Any, ray_directions: Any) -> np.ndarray:
        """(n,) int64: the first triangle each ray hits, -1 for a miss."""
        o, d = _rays(ray_origins, ray_directions)
        return self.scene.intersect(o, d, invalid="miss").prim.astype(np.int64)

    def intersects_any(self, ray_origins: Any, ray_directions: Any) -> np.ndarray:
        """(n,) bool: whether each ray hits anything."""
        o, d = _rays(ray_origins, ray_directions)
        return self.scene.occluded(o, d, invalid="miss")

    def contains_points(self, points: Any) -> np.ndarray:
        """(n,) bool: points inside the mesh (Scene.contains: three rays vote on closed
        meshes, the winding number decides on others)."""
        return self.scene.contains(np.asarray(points, dtype=np.float64))


def _rays(origins: Any, directions: Any):
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    if o.shape != d.shape:
        raise ValueError(f"ray origins have shape {o.shape} but directions {d.shape}")
    return o.reshape(-1, 3), d.reshape(-1, 3)


def _mesh_key(mesh: Any):
    """What identifies the mesh's geometry: trimesh's own hash of its arrays when it has one,
    else the arrays' identities and a checksum of their bytes."""
    if hasattr(mesh, "__hash__") and type(mesh).__hash__ is not object.__hash__:
        return hash(mesh)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    return (id(mesh.vertices), id(mesh.faces), v.shape, f.shape, hash(v.tobytes()),
            hash(f.tobytes()))
