"""A small image of a scene: Lambert shading and hard shadows from the benchmark light
("shaded"), or each patch's radiosity ("radiosity").

    image = render(scene, 640, 480)          # (H, W, 3) uint8
    save_png(image, "out.png")
    image = render(scene, 640, 480, mode="radiosity", triangle_values=b[patch_of_triangle])

It uses the same camera, light and shadow rays as the benchmarks (rays.py), traced in batches
through the public queries, so a picture shows what the benchmark rays see.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .api import Hits
from .camera import make_camera, scene_frame
from .rays import SHADOW_TMAX, light_position, ray_set, surface_points

#: Rays per query call: big enough to keep every thread busy, small enough to bound memory.
BATCH = 1 << 18

BACKGROUND = np.array([0.18, 0.20, 0.24])
ALBEDO = np.array([0.85, 0.80, 0.72])
AMBIENT = 0.15
MODES = ("shaded", "radiosity")
#: Radiosity images are exposed so that this percentile of the lit pixels is white.
EXPOSURE_PERCENTILE = 99.0
#: Triangles in no patch (no radiosity value) are drawn in this colour.
NO_PATCH = np.array([0.05, 0.05, 0.06])


@dataclass
class RenderResult:
    image: np.ndarray   # (H, W, 3) uint8
    rays: int           # primary + shadow rays traced
    seconds: float      # wall time spent in the queries


def _batched(query, rs, threads):
    """Run query over rs in BATCH-sized pieces and concatenate (Hits or bool arrays)."""
    parts = []
    for i in range(0, len(rs), BATCH):
        piece = rs.subset(slice(i, i + BATCH))
        parts.append(query(piece.origins, piece.directions, piece.tmin, piece.tmax,
                           threads=threads))
    return parts


def render_timed(scene, width: int, height: int, camera=None, *, threads=None,
                 mode: str = "shaded", triangle_values=None) -> RenderResult:
    """render(), also returning how many rays were traced and how long the queries took."""
    from ._core import HitscanError

    if mode not in MODES:
        raise HitscanError(f"render(): mode = {mode!r}; expected one of {', '.join(MODES)}")
    mesh = scene.mesh
    cam = make_camera(mesh.bounds, width, height, camera)
    o, d = cam.rays()
    primary = ray_set("primary", o, d, np.inf, "intersect")

    start = time.perf_counter()
    parts = _batched(scene.intersect, primary, threads)
    seconds = time.perf_counter() - start
    hits = Hits.concatenate(parts)
    if mode == "radiosity":
        rgb = _radiosity_colours(mesh, hits, triangle_values)
        return RenderResult(_display(rgb).reshape(cam.height, cam.width, 3), len(primary),
                            seconds)

    p, n, hit = surface_points(mesh, primary, hits)
    _, side = scene_frame(mesh.bounds)
    origin = p + 1e-4 * side * n
    to_light = light_position(mesh.bounds, cam) - origin
    shadow = ray_set("shadow", origin, to_light, SHADOW_TMAX, "occluded")
    start = time.perf_counter()
    blocked = np.concatenate(_batched(scene.occluded, shadow, threads)) if len(shadow) else \
        np.zeros(0, bool)
    seconds += time.perf_counter() - start

    lambert = np.sum(n * to_light, axis=1) / np.maximum(np.linalg.norm(to_light, axis=1), 1e-30)
    # The ambient term fades with the viewing angle, so that shapes stay readable where the
    # light cannot reach (inside buildings, whose light is outside).
    facing = -np.sum(n * primary.directions[hit], axis=1)
    light = AMBIENT * (0.4 + 0.6 * facing) + (1 - AMBIENT) * np.clip(lambert, 0, 1) * ~blocked
    rgb = np.tile(BACKGROUND, (len(primary), 1))
    rgb[hit] = ALBEDO * light[:, None]
    return RenderResult(_display(rgb).reshape(cam.height, cam.width, 3),
                        len(primary) + len(shadow), seconds)


def _radiosity_colours(mesh, hits, triangle_values) -> np.ndarray:
    """Each pixel's patch radiosity (the ALBEDO tint, exposed by EXPOSURE_PERCENTILE)."""
    from ._core import HitscanError

    values = np.asarray(triangle_values, np.float64) if triangle_values is not None else None
    if values is None or values.shape != (mesh.triangle_count,):
        raise HitscanError("render(): mode='radiosity' needs triangle_values, one value per "
                           f"triangle ({mesh.triangle_count},); got "
                           f"{None if values is None else values.shape}")
    rgb = np.tile(BACKGROUND, (len(hits), 1))
    hit = hits.prim >= 0
    value = values[hits.prim[hit]]
    known = np.isfinite(value)
    lit = value[known & (value > 0)]
    scale = np.percentile(lit, EXPOSURE_PERCENTILE) if len(lit) else 1.0
    shade = np.tile(NO_PATCH, (len(value), 1))
    shade[known] = ALBEDO / ALBEDO.max() * np.clip(value[known] / scale, 0, 1)[:, None]
    rgb[hit] = shade
    return rgb


def _display(rgb: np.ndarray) -> np.ndarray:
    """Linear colours in [0, 1] to uint8 with the display gamma."""
    return np.clip(rgb ** (1 / 2.2) * 255 + 0.5, 0, 255).astype(np.uint8)


def render(scene, width: int = 640, height: int = 480, camera=None, *, threads=None,
           mode: str = "shaded", triangle_values=None) -> np.ndarray:
    """(H, W, 3) uint8 image of scene from the default camera, or camera = (eye, target) or a
    Camera; threads as for Scene.intersect. mode="shaded" (default): Lambert shading and
    shadows from the benchmark light; mode="radiosity": triangle_values (one per triangle,
    NaN for triangles in no patch), e.g. each patch's radiosity, flat per triangle."""
    return render_timed(scene, width, height, camera, threads=threads, mode=mode,
                        triangle_values=triangle_values).image


def save_png(image: np.ndarray, path) -> None:
    """Write an (H, W, 3) uint8 image as PNG."""
    from PIL import Image

    Image.fromarray(np.asarray(image, np.uint8), "RGB").save(path, format="PNG")
