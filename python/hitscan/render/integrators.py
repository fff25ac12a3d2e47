"""The render modes, each a function from one tile of pixels to their linear values:

- whitted: direct light (point lights: hard shadows; emissive triangles / area lights: soft
  shadows, sampled with shadow rays), perfect mirrors and glass (Fresnel-weighted reflection
  and refraction) up to a depth limit (Whitted 1980, with Cook's distributed area light);
- ao: ambient occlusion, the unoccluded share of cosine-distributed rays within a radius;
- path: a path tracer with next-event estimation (Kajiya 1986): diffuse interreflection,
  one light sample per diffuse bounce, Russian roulette after a few bounces;
- depth, normals: the distance to the first hit and its normal;
- heatmap: the work per primary ray (nodes visited, boxes and triangles tested).

A tile is traced wavefront style: all its rays of one bounce go to the scene in one batch
(primary, shadow and indirect rays in separate batches, so that coherent ones form packets),
and each query runs on one thread: the tiles themselves are spread over the cores.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields

import numpy as np

from ..sampling import cosine_directions, fresnel_dielectric, reflect, refract, stratified_2d
from .world import DIFFUSE, EMISSIVE, GLASS, MIRROR, Surface

#: Channels of each mode's linear output.
CHANNELS = {"whitted": 3, "ao": 3, "path": 3, "depth": 1, "normals": 3, "heatmap": 3}
#: Heatmap channels, in order.
COUNTERS = ("nodes", "boxes", "triangles")
#: Paths survive Russian roulette with probability max(throughput), at least this.
MIN_SURVIVAL = 0.05
#: Ambient occlusion radius when none is given, as a fraction of the scene's largest side.
AO_RADIUS = 0.1


@dataclass
class Settings:
    """What the modes need besides the scene; every field has a default that suits them."""

    samples: int = 1            # camera samples per pixel (jittered when > 1)
    light_samples: int = 16     # whitted: points per diffuse hit on the area lights
    ao_samples: int = 16        # ao: rays per pixel
    ao_radius: float = 0.0      # ao: occluders count within this distance (0: AO_RADIUS)
    max_depth: int = 0          # bounces (0: whitted 6, path 8)
    roulette_depth: int = 3     # path: Russian roulette from this bounce on
    ambient: float = 0.0        # whitted: unshadowed light of this radiance at diffuse hits
    background: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class Tile:
    """Pixels of one tile (x, y in pixels, row-major index), in 4x4-block order."""

    x: np.ndarray
    y: np.ndarray
    pixel: np.ndarray


@dataclass
class TileResult:
    values: np.ndarray          # (P, channels) linear values
    rays: int                   # rays traced (all queries)
    query_seconds: float        # time spent in the queries


class Tracer:
    """A tile's access to the scene's queries: one thread each (the tiles run in parallel),
    counting the rays and the time spent in the queries, for the report."""

    def __init__(self, scene):
        self.scene = scene
        self.rays = 0
        self.seconds = 0.0

    def intersect(self, origins, directions, tmin=0.0, tmax=np.inf, stats=False):
        start = time.perf_counter()
        hits = self.scene.intersect(origins, directions, tmin, tmax, threads=1, stats=stats)
        self.seconds += time.perf_counter() - start
        self.rays += len(origins)
        return hits

    def occluded(self, origins, directions, tmin=0.0, tmax=np.inf):
        start = time.perf_counter()
        blocked = self.scene.occluded(origins, directions, tmin, tmax, threads=1)
        self.seconds += time.perf_counter() - start
        self.rays += len(origins)
        return blocked

    def result(self, values: np.ndarray) -> TileResult:
        return TileResult(values, self.rays, self.seconds)


def _subset(surf: Surface, rows: np.ndarray) -> Surface:
    return Surface(**{f.name: getattr(surf, f.name)[rows] for f in fields(Surface)})


def _camera_rays(cam, tile: Tile, rng, jitter: bool, samples: int = 1):
    """Rays through the tile's pixels, the whole tile repeated `samples` times (so that ray i
    belongs to pixel i % len(tile.x) and 4x4 blocks stay together for packets); through the
    pixel centres, or through random points of the pixels when jitter is True."""
    x, y = np.tile(tile.x, samples), np.tile(tile.y, samples)
    n = len(x)
    jx, jy = (rng.random(n), rng.random(n)) if jitter else (np.full(n, 0.5), np.full(n, 0.5))
    o, d = cam.pixel_rays(x + jx, y + jy)
    return np.array(o), d


def _per_pixel(values: np.ndarray, pixels: int) -> np.ndarray:
    """The mean over samples of per-ray values laid out as _camera_rays does."""
    return values.reshape(-1, pixels, *values.shape[1:]).mean(axis=0)


def _specular(world, surf: Surface, rng, stochastic: bool):
    """Continuations at mirror and glass hits: (rows of surf, origins, directions, weights).
    stochastic=False returns both the reflected and the refracted ray of glass, weighted by
    the Fresnel terms (whitted); True picks one of them with those probabilities (path)."""
    rows, origins, dirs, weights = [], [], [], []
    m = np.flatnonzero(surf.kind == MIRROR)
    if len(m):
        s = _subset(surf, m)
        rows.append(m)
        origins.append(s.lifted(True, world.offset))
        dirs.append(reflect(s.incoming, s.normal))
        weights.append(world.color[s.material])
    g = np.flatnonzero(surf.kind == GLASS)
    if len(g):
        s = _subset(surf, g)
        ior = world.ior[s.material]
        eta = np.where(s.front, 1.0 / ior, ior)           # n_incident / n_transmitted
        cos_i = -np.sum(s.incoming * s.normal, axis=1)
        f = fresnel_dielectric(cos_i, eta)
        t, ok = refract(s.incoming, s.normal, eta)
        r = reflect(s.incoming, s.normal)
        tint = world.color[s.material]
        if stochastic:
            take_r = (rng.random(len(g)) < f) | ~ok
            rows.append(g)
            origins.append(s.lifted(take_r, world.offset))
            dirs.append(np.where(take_r[:, None], r, t))
            # Choosing by the Fresnel probability cancels its weight.
            weights.append(np.where(take_r[:, None], 1.0, tint))
        else:
            rows.append(g)
            origins.append(s.lifted(True, world.offset))
            dirs.append(r)
            weights.append(np.repeat(f[:, None], 3, axis=1))
            tr = np.flatnonzero(ok)
            rows.append(g[tr])
            origins.append(s.lifted(False, world.offset)[tr])
            dirs.append(t[tr])
            weights.append((1 - f[tr])[:, None] * tint[tr])
    if not rows:
        e = np.zeros((0, 3))
        return np.zeros(0, np.int64), e, e, e
    return (np.concatenate(rows), np.concatenate(origins), np.concatenate(dirs),
            np.concatenate(weights))


def whitted(world, cam, tile: Tile, rng, st: Settings, tracer: Tracer) -> TileResult:
    o, d = _camera_rays(cam, tile, rng, st.samples > 1, st.samples)
    color = np.zeros((len(o), 3))
    pixel = np.arange(len(o))          # the row of color each ray adds to
    weight = np.ones((len(o), 3))
    depth_limit = st.max_depth or 6
    for depth in range(depth_limit + 1):
        if not len(o):
            break
        hits = tracer.intersect(o, d)
        miss = hits.prim < 0
        # Glass splits a ray in two, so several rays may add to one row: add.at, not +=.
        np.add.at(color, pixel[miss], weight[miss] * st.background)
        surf = world.surface(d, hits)
        w, pix = weight[surf.index], pixel[surf.index]
        np.add.at(color, pix, w * world.emitted(surf))
        diffuse = np.flatnonzero(surf.kind == DIFFUSE)
        if len(diffuse):
            s = _subset(surf, diffuse)
            direct = world.direct_light(s, rng, st.light_samples, tracer)
            ambient = st.ambient * world.color[s.material]
            np.add.at(color, pix[diffuse], w[diffuse] * (direct + ambient))
        if depth == depth_limit:
            break
        rows, o, d, wt = _specular(world, surf, rng, stochastic=False)
        weight, pixel = w[rows] * wt, pix[rows]
        alive = weight.max(axis=1, initial=0) > 1e-4
        o, d, weight, pixel = o[alive], d[alive], weight[alive], pixel[alive]
    return tracer.result(_per_pixel(color, len(tile.x)))


def path(world, cam, tile: Tile, rng, st: Settings, tracer: Tracer) -> TileResult:
    o, d = _camera_rays(cam, tile, rng, True, st.samples)
    color = np.zeros((len(o), 3))
    path_of = np.arange(len(o))        # each path adds to its own row: plain += is safe
    throughput = np.ones((len(o), 3))
    count_emission = np.ones(len(o), bool)   # camera rays and rays after a specular bounce
    for depth in range(st.max_depth or 8):
        if not len(o):
            break
        hits = tracer.intersect(o, d)
        miss = hits.prim < 0
        color[path_of[miss]] += throughput[miss] * st.background
        surf = world.surface(d, hits)
        tp, pix = throughput[surf.index], path_of[surf.index]
        seen = count_emission[surf.index]
        # Emission reached by a diffuse bounce was already counted by its light sample.
        color[pix[seen]] += tp[seen] * world.emitted(surf)[seen]
        diffuse = np.flatnonzero(surf.kind == DIFFUSE)
        s = _subset(surf, diffuse)
        direct = world.direct_light(s, rng, 1, tracer)
        color[pix[diffuse]] += tp[diffuse] * direct
        d_diffuse = cosine_directions(s.normal, rng.random(len(diffuse)), rng.random(len(diffuse)))
        rows_s, o_s, d_s, w_s = _specular(world, surf, rng, stochastic=True)
        rows = np.concatenate([diffuse, rows_s])
        o = np.concatenate([s.lifted(True, world.offset), o_s])
        d = np.concatenate([d_diffuse, d_s])
        # Cosine sampling of a Lambert surface: the weight is just the albedo.
        throughput = tp[rows] * np.concatenate([world.color[s.material], w_s])
        count_emission = np.concatenate([np.zeros(len(diffuse), bool),
                                         np.ones(len(rows_s), bool)])
        path_of = pix[rows]
        if depth + 1 >= st.roulette_depth and len(rows):
            survive = np.clip(throughput.max(axis=1), MIN_SURVIVAL, 1.0)
            keep = rng.random(len(rows)) < survive
            throughput = throughput[keep] / survive[keep, None]
            o, d, path_of, count_emission = o[keep], d[keep], path_of[keep], count_emission[keep]
    return tracer.result(_per_pixel(color, len(tile.x)))


def ao(world, cam, tile: Tile, rng, st: Settings, tracer: Tracer) -> TileResult:
    o, d = _camera_rays(cam, tile, rng, st.samples > 1, st.samples)
    radius = st.ao_radius or AO_RADIUS * world.side
    hits = tracer.intersect(o, d)
    value = np.ones(len(o))            # rays that miss see the open sky
    surf = world.surface(d, hits)
    k, m = len(surf.index), st.ao_samples
    u1, u2 = stratified_2d(rng, k, m)
    dirs = cosine_directions(np.repeat(surf.normal, m, axis=0), u1.ravel(), u2.ravel())
    start = np.repeat(surf.lifted(True, world.offset), m, axis=0)
    blocked = tracer.occluded(start, dirs, 0.0, radius)
    value[surf.index] = 1.0 - blocked.reshape(k, m).mean(axis=1)
    value = _per_pixel(value, len(tile.x))
    return tracer.result(np.repeat(value[:, None], 3, axis=1))


def depth(world, cam, tile: Tile, rng, st: Settings, tracer: Tracer) -> TileResult:
    o, d = _camera_rays(cam, tile, rng, False)
    hits = tracer.intersect(o, d)
    return tracer.result(hits.t.astype(np.float64)[:, None])  # unit directions: t = distance


def normals(world, cam, tile: Tile, rng, st: Settings, tracer: Tracer) -> TileResult:
    o, d = _camera_rays(cam, tile, rng, False)
    hits = tracer.intersect(o, d)
    surf = world.surface(d, hits)
    out = np.zeros((len(o), 3))
    # The normal of the side the camera sees, in world space (the face's own orientation).
    out[surf.index] = surf.normal * np.where(surf.front, 1.0, -1.0)[:, None]
    return tracer.result(out)


def heatmap(world, cam, tile: Tile, rng, st: Settings, tracer: Tracer) -> TileResult:
    o, d = _camera_rays(cam, tile, rng, False)
    c = tracer.intersect(o, d, stats=True).counters
    return tracer.result(np.stack([c.nodes_visited, c.boxes_tested, c.triangles_tested],
                                  axis=1).astype(np.float64))


MODES = {"whitted": whitted, "ao": ao, "path": path, "depth": depth, "normals": normals,
         "heatmap": heatmap}
