"""The four deterministic benchmark ray sets of docs/benchmarks.md: primary, shadow, diffuse, random.

    sets = make_rays(mesh, None, 1024, 768)         # {"primary": RaySet, "shadow": ..., ...}
    hits = sets["primary"].trace(scene)
    hits, counters = sets["primary"].trace_counted(scene)   # also the work per ray

Shadow and diffuse rays start at the primary hits, so making them traces the primary rays
once, through the given scene or (None) the library's default structure; every structure is
then measured on the same rays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._core import HitscanError
from .camera import UP, Camera, make_camera, scene_frame
from ..sampling import cosine_directions, face_normals, orthonormal_basis

KINDS = ("primary", "shadow", "diffuse", "random")

#: Fixed seeds: the same rays on every run and machine.
DIFFUSE_SEED = 1
RANDOM_SEED = 2

#: Shadow segments stop just short of the light (direction = light - origin, t in units of it).
SHADOW_TMAX = 1.0 - 1e-4


@dataclass
class RaySet:
    """One batch of rays and the query it is meant for ("intersect" or "occluded")."""

    kind: str
    origins: np.ndarray      # (N, 3) float32
    directions: np.ndarray   # (N, 3) float32, not necessarily unit length
    tmin: np.ndarray         # (N,) float32
    tmax: np.ndarray         # (N,) float32
    query: str

    def __len__(self) -> int:
        return len(self.origins)

    def subset(self, index) -> "RaySet":
        """The rays at index (an index array or slice), as a new RaySet."""
        return RaySet(self.kind, self.origins[index], self.directions[index], self.tmin[index],
                      self.tmax[index], self.query)

    def strided(self, count: int) -> "RaySet":
        """About count rays spread evenly over the set (all of them if it is smaller)."""
        return self.subset(strided_index(len(self), count))

    def trace(self, scene, threads=None):
        """Run the set's query: Hits for "intersect", a bool array for "occluded"."""
        run = scene.intersect if self.query == "intersect" else scene.occluded
        return run(self.origins, self.directions, self.tmin, self.tmax, threads=threads)

    def trace_counted(self, scene, threads=None):
        """trace() through the counting kernels: (Hits or bool array, TraversalCounters)."""
        if self.query == "intersect":
            hits = scene.intersect(self.origins, self.directions, self.tmin, self.tmax,
                                   threads=threads, stats=True)
            return hits, hits.counters
        return scene.occluded(self.origins, self.directions, self.tmin, self.tmax,
                              threads=threads, stats=True)


def strided_index(n: int, count: int) -> np.ndarray:
    """A fixed, evenly spread subset of range(n) with at most count entries."""
    if n <= count:
        return np.arange(n)
    return np.arange(count) * n // count


def light_position(bounds, camera: Camera) -> np.ndarray:
    """The point light: centre + largest_side * (up + 0.3 * side), side being the camera's right."""
    centre, side = scene_frame(bounds)
    _, right, _ = camera.basis()
    return centre + side * (np.asarray(UP) + 0.3 * right)


def ray_set(kind, origins, directions, tmax, query) -> RaySet:
    """A RaySet with float32 rows, tmin 0 (Embree's tnear is fixed at 0) and one tmax for all."""
    n = len(origins)
    return RaySet(kind, np.ascontiguousarray(origins, np.float32),
                  np.ascontiguousarray(directions, np.float32), np.zeros(n, np.float32),
                  np.broadcast_to(np.float32(tmax), (n,)).copy(), query)


def _cosine_directions(normals: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Cosine-weighted unit directions about each unit normal, from random numbers."""
    return cosine_directions(normals, rng.random(len(normals)), rng.random(len(normals)))


def random_rays(bounds, count: int, seed: int = RANDOM_SEED) -> RaySet:
    """Origins uniform in the bounding box, directions uniform on the unit sphere."""
    b = np.asarray(bounds, float)
    rng = np.random.default_rng(seed)
    o = b[0] + rng.random((count, 3)) * (b[1] - b[0])
    z = rng.uniform(-1, 1, count)
    phi = rng.uniform(0, 2 * np.pi, count)
    r = np.sqrt(1 - z * z)
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return ray_set("random", o, d, np.inf, "intersect")


def surface_points(mesh, primary: RaySet, hits):
    """Hit points and the hit faces' normals turned towards the camera, for the rays that hit.

    Points come from the barycentrics in float64 (more exact than o + t*d far from the eye).
    """
    hit = hits.prim >= 0
    prim = hits.prim[hit]
    u = hits.u[hit].astype(np.float64)[:, None]
    v = hits.v[hit].astype(np.float64)[:, None]
    verts = np.asarray(mesh.vertices, np.float64)
    tri = np.asarray(mesh.faces)[prim]
    p = (1 - u - v) * verts[tri[:, 0]] + u * verts[tri[:, 1]] + v * verts[tri[:, 2]]
    n = face_normals(mesh, prim)
    facing = np.sum(n * primary.directions[hit], axis=1) > 0  # normal points away from the eye
    n[facing] *= -1
    return p, n, hit


def make_rays(mesh, scene=None, width: int = 1024, height: int = 768, kinds=KINDS,
              camera=None, threads=None) -> dict[str, RaySet]:
    """The requested ray kinds for mesh, in KINDS order.

    scene: a built hitscan.Scene of mesh, used once to find the primary hits that the shadow
    and diffuse rays start from; None builds the library's default structure (with the default
    options) when shadow or diffuse rays are asked for. camera: None (the default camera),
    (eye, target) or a Camera.
    """
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        raise HitscanError(f"make_rays(): unknown ray kind {unknown[0]!r}; expected some of "
                           f"{', '.join(KINDS)}")
    cam = make_camera(mesh.bounds, width, height, camera)
    out: dict[str, RaySet] = {}
    o, d = cam.rays()
    out["primary"] = primary = ray_set("primary", o, d, np.inf, "intersect")
    if {"shadow", "diffuse"} & set(kinds):
        if scene is None:
            from ..api import build

            scene = build(mesh, threads=0 if threads is None else threads)
        p, n, _ = surface_points(mesh, primary, primary.trace(scene, threads))
        _, side = scene_frame(mesh.bounds)
        start = p + 1e-4 * side * n  # lift off the surface so the ray cannot hit its own face
        if "shadow" in kinds:
            out["shadow"] = ray_set("shadow", start, light_position(mesh.bounds, cam) - start,
                                    SHADOW_TMAX, "occluded")
        if "diffuse" in kinds:
            rng = np.random.default_rng(DIFFUSE_SEED)
            out["diffuse"] = ray_set("diffuse", start, _cosine_directions(n, rng), np.inf,
                                     "intersect")
    if "random" in kinds:
        out["random"] = random_rays(mesh.bounds, int(width) * int(height))
    return {k: out[k] for k in KINDS if k in kinds}
