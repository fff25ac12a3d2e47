"""What the renderer knows about a scene beyond its triangles: materials per triangle as
arrays, shading normals, lights (point lights and emissive triangles), and the surface
interaction at a batch of hits.

    world = World(description, scene)         # a SceneDescription and its built Scene
    surf = world.surface(directions, hits)    # points, normals, materials of the hits
    radiance = world.direct_light(surf, rng, samples=4)   # next-event estimation (shadow rays)

Emissive triangles are the area lights: a rectangular light of a scene file is two of them.
They emit on the front side only (counter-clockwise winding), with a constant radiance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import scene_frame
from .rays import face_normals
from ..sampling import stratified_2d, triangle_points, unit

#: Material kinds as small integers, indexed by Material.kind.
KIND_CODES = {"diffuse": 0, "mirror": 1, "glass": 2, "emissive": 3}
DIFFUSE, MIRROR, GLASS, EMISSIVE = range(4)

#: Rays leave a surface this fraction of the scene's largest side off it (along the geometric
#: normal, on the side they travel to), so that they cannot hit the face they start on.
OFFSET = 1e-5


@dataclass
class Surface:
    """The hits of a batch of rays that hit something; every array has one row per hit."""

    index: np.ndarray      # (K,) rows of the batch that hit
    prim: np.ndarray       # (K,) triangle ids
    point: np.ndarray      # (K, 3) hit points (from the barycentrics, float64)
    geometric: np.ndarray  # (K, 3) unit face normals turned towards the incoming ray
    normal: np.ndarray     # (K, 3) unit shading normals on the same side as geometric
    incoming: np.ndarray   # (K, 3) unit ray directions
    front: np.ndarray      # (K,) bool: the ray hit the counter-clockwise (outer) side
    material: np.ndarray   # (K,) material ids
    kind: np.ndarray       # (K,) material kind codes

    def lifted(self, towards_normal: np.ndarray | bool, offset: float) -> np.ndarray:
        """Points moved offset along the geometric normal (or against it where
        towards_normal is False): where rays leaving the surface start."""
        sign = np.where(towards_normal, 1.0, -1.0)
        sign = np.broadcast_to(sign, (len(self.point),))
        return self.point + (offset * sign)[:, None] * self.geometric


class World:
    """A scene description with its built acceleration structure, ready to shade."""

    def __init__(self, description, scene, default_light: bool = True):
        self.description = description
        self.scene = scene
        mesh = description.mesh
        self.vertices = np.asarray(mesh.vertices, np.float64)
        self.faces = np.asarray(mesh.faces, np.int64)
        self.face_normals = face_normals(mesh)
        self.vertex_normals = (np.asarray(description.vertex_normals, np.float64)
                               if description.vertex_normals is not None else None)
        mats = description.materials
        self.material_ids = np.asarray(description.material_ids, np.int64)
        self.kind = np.array([KIND_CODES[m.kind] for m in mats], np.int64)
        self.color = np.array([np.asarray(m.color, float) for m in mats]).reshape(-1, 3)
        self.ior = np.array([float(m.ior) for m in mats])
        self.emission = np.array([np.asarray(m.emission, float) for m in mats]).reshape(-1, 3)
        self.smooth = np.array([bool(m.smooth) for m in mats])
        centre, self.side = scene_frame(mesh.bounds)
        self.offset = OFFSET * self.side
        self._init_lights(default_light, centre)

    # -- lights ---------------------------------------------------------------------------

    def _init_lights(self, default_light: bool, centre: np.ndarray) -> None:
        from .scene_file import PointLight

        points = [l for l in self.description.lights if isinstance(l, PointLight)]
        tri_kind = self.kind[self.material_ids]
        area = 0.5 * np.linalg.norm(np.cross(self.vertices[self.faces[:, 1]] -
                                             self.vertices[self.faces[:, 0]],
                                             self.vertices[self.faces[:, 2]] -
                                             self.vertices[self.faces[:, 0]]), axis=1)
        emitters = np.flatnonzero((tri_kind == EMISSIVE) & (area > 0))
        radiance = self.emission[self.material_ids[emitters]]
        power = area[emitters] * radiance.mean(axis=1)   # ~ pi * area * L: choose by power
        keep = power > 0
        self.emitters = emitters[keep]
        self.emitter_area = area[self.emitters]
        total = power[keep].sum()
        self.emitter_cdf = np.cumsum(power[keep]) / total if total > 0 else np.zeros(0)
        self.emitter_prob = power[keep] / total if total > 0 else np.zeros(0)
        if not points and not len(self.emitters) and default_light:
            points = [default_point_light(self.description.mesh.bounds, centre, self.side)]
        self.light_positions = np.array([np.asarray(l.position, float) for l in points]
                                        ).reshape(-1, 3)
        self.light_intensity = np.array([np.asarray(l.intensity, float) for l in points]
                                        ).reshape(-1, 3)

    @property
    def has_lights(self) -> bool:
        return len(self.light_positions) > 0 or len(self.emitters) > 0

    # -- surfaces -------------------------------------------------------------------------

    def surface(self, directions: np.ndarray, hits) -> Surface:
        """The surface interaction at the hits of rays with unit directions."""
        index = np.flatnonzero(hits.prim >= 0)
        prim = hits.prim[index].astype(np.int64)
        u = hits.u[index].astype(np.float64)[:, None]
        v = hits.v[index].astype(np.float64)[:, None]
        tri = self.faces[prim]
        w = 1 - u - v
        point = w * self.vertices[tri[:, 0]] + u * self.vertices[tri[:, 1]] + \
            v * self.vertices[tri[:, 2]]
        d = np.asarray(directions, np.float64)[index]
        ng = self.face_normals[prim]
        front = np.sum(ng * d, axis=1) < 0
        material = self.material_ids[prim]
        normal = ng.copy()
        smooth = self.smooth[material]
        if self.vertex_normals is not None and smooth.any():
            s = np.flatnonzero(smooth)
            vn = self.vertex_normals
            ts = tri[s]
            interp = w[s] * vn[ts[:, 0]] + u[s] * vn[ts[:, 1]] + v[s] * vn[ts[:, 2]]
            interp = unit(interp)
            # A shading normal on the wrong side of the face (grazing views of coarse meshes)
            # would send rays into the surface: keep the face normal there.
            good = np.sum(interp * ng[s], axis=1) > 0
            normal[s[good]] = interp[good]
        flip = np.where(front, 1.0, -1.0)[:, None]
        return Surface(index, prim, point, ng * flip, normal * flip, unit(d), front, material,
                       self.kind[material])

    # -- next-event estimation ------------------------------------------------------------

    def direct_light(self, surf: Surface, rng: np.random.Generator, samples: int, tracer
                     ) -> np.ndarray:
        """(K, 3) radiance reflected towards the viewer from the lights by diffuse surfaces of
        albedo colour[material] (Lambert: albedo / pi), with shadow rays through tracer
        (integrators.Tracer): every point light once, and `samples` stratified points on the
        emissive triangles (chosen by power, then uniformly by area)."""
        k = len(surf.point)
        out = np.zeros((k, 3))
        if k == 0:
            return out
        start = surf.lifted(True, self.offset)
        for pos, intensity in zip(self.light_positions, self.light_intensity):
            to_light = pos - start
            dist2 = np.einsum("ij,ij->i", to_light, to_light)
            cos = np.einsum("ij,ij->i", surf.normal, to_light) / np.sqrt(dist2)
            lit = np.flatnonzero(cos > 0)
            lit = lit[~tracer.occluded(start[lit], to_light[lit], 0.0, 1.0 - 1e-4)]
            out[lit] += intensity * (cos[lit] / dist2[lit])[:, None]
        if len(self.emitters) and samples > 0:
            out += self._emitter_light(surf, start, rng, samples, tracer)
        return out * (self.color[surf.material] / np.pi)

    def _emitter_light(self, surf, start, rng, samples, tracer) -> np.ndarray:
        """Irradiance-like sum L cos_s cos_l / (r^2 pdf) from `samples` points per surface
        point on the emissive triangles, averaged: (K, 3)."""
        k = len(start)
        u1, u2 = stratified_2d(rng, k, samples)
        u1, u2 = u1.ravel(), u2.ravel()
        # u1 picks the triangle (by the power CDF) and is then stretched back to [0, 1) inside
        # the triangle's interval: one stratified sample set covers all the emitters.
        tri_of = np.minimum(np.searchsorted(self.emitter_cdf, u1, side="right"),
                            len(self.emitters) - 1)
        lower = np.where(tri_of > 0, self.emitter_cdf[np.maximum(tri_of - 1, 0)], 0.0)
        u1 = np.clip((u1 - lower) / self.emitter_prob[tri_of], 0.0, 1.0 - 1e-12)
        prim = self.emitters[tri_of]
        f = self.faces[prim]
        q = triangle_points(self.vertices[f[:, 0]], self.vertices[f[:, 1]],
                            self.vertices[f[:, 2]], u1, u2).reshape(k, samples, 3)
        to_light = q - start[:, None, :]            # (k, samples, 3), no copies of start
        dist2 = np.einsum("ijk,ijk->ij", to_light, to_light)
        inv_dist = 1.0 / np.sqrt(dist2)
        cos_s = np.einsum("ijk,ik->ij", to_light, surf.normal) * inv_dist
        cos_l = -np.einsum("ijk,ijk->ij", to_light,
                           self.face_normals[prim].reshape(k, samples, 3)) * inv_dist
        lit = np.flatnonzero(((cos_s > 0) & (cos_l > 0)).ravel())
        origin = start[lit // samples]
        lit = lit[~tracer.occluded(origin, to_light.reshape(-1, 3)[lit], 0.0, 1.0 - 1e-4)]
        # Area sampling: pdf = P(triangle) / area, so a sample is L cos_s cos_l / r^2 / pdf.
        t = tri_of[lit]
        weight = (cos_s.ravel()[lit] * cos_l.ravel()[lit] / dist2.ravel()[lit] *
                  self.emitter_area[t] / self.emitter_prob[t])
        acc = np.zeros((k * samples, 3))
        acc[lit] = self.emission[self.material_ids[prim[lit]]] * weight[:, None]
        return acc.reshape(k, samples, 3).mean(axis=1)

    def emitted(self, surf: Surface) -> np.ndarray:
        """(K, 3) radiance emitted towards the viewer (front sides of emissive surfaces)."""
        e = self.emission[surf.material]
        return e * (surf.front & (surf.kind == EMISSIVE))[:, None]


def default_point_light(bounds, centre, side):
    """The benchmark light of bare meshes (rays.light_position's placement for the default
    camera), bright enough that a white surface facing it at the scene's centre reflects
    radiance 1: irradiance pi, i.e. intensity pi * distance^2."""
    from .camera import default_camera
    from .rays import light_position
    from .scene_file import PointLight

    pos = light_position(bounds, default_camera(bounds, 4, 3))
    dist2 = float(np.sum((pos - centre) ** 2))
    return PointLight(position=pos, intensity=np.full(3, np.pi * dist2))
