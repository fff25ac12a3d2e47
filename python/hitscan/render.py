"""A small shaded image of a scene: Lambert shading and hard shadows from the benchmark light.

    image = render(scene, 640, 480)          # (H, W, 3) uint8
    save_png(image, "out.png")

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


def render_timed(scene, width: int, height: int, camera=None, *, threads=None) -> RenderResult:
    """render(), also returning how many rays were traced and how long the queries took."""
    mesh = scene.mesh
    cam = make_camera(mesh.bounds, width, height, camera)
    o, d = cam.rays()
    primary = ray_set("primary", o, d, np.inf, "intersect")

    start = time.perf_counter()
    parts = _batched(scene.intersect, primary, threads)
    seconds = time.perf_counter() - start
    hits = Hits.concatenate(parts)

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
    image = np.clip(rgb ** (1 / 2.2) * 255 + 0.5, 0, 255).astype(np.uint8)  # gamma for display
    return RenderResult(image.reshape(cam.height, cam.width, 3), len(primary) + len(shadow),
                        seconds)


def render(scene, width: int = 640, height: int = 480, camera=None, *, threads=None) -> np.ndarray:
    """(H, W, 3) uint8 image of scene from the default camera, or camera = (eye, target) or a
    Camera; threads as for Scene.intersect."""
    return render_timed(scene, width, height, camera, threads=threads).image


def save_png(image: np.ndarray, path) -> None:
    """Write an (H, W, 3) uint8 image as PNG."""
    from PIL import Image

    Image.fromarray(np.asarray(image, np.uint8), "RGB").save(path, format="PNG")
