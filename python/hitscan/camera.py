"""Pinhole camera: primary rays as numpy arrays (see docs/benchmarks.md for the default view).

    cam = default_camera(mesh.bounds, 1024, 768)
    origins, directions = cam.rays()        # (W*H, 3) float32, row-major, top row first
    origins, directions, pixel = cam.tiled_rays(4)   # the same in 4x4 pixel tiles
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ._core import HitscanError

#: World up axis: the benchmark scenes are Y-up.
UP = (0.0, 1.0, 0.0)

#: Camera positions inside the interior scenes (docs/benchmarks.md), keyed by file stem:
#: eye, target. Almost every primary ray hits from there and secondary rays stay inside.
INSIDE_VIEWPOINTS = {
    "sibenik": ((-17.0, -11.0, 0.0), (10.0, -9.0, 0.0)),
    "crytek_sponza": ((-110.0, 20.0, -4.0), (100.0, 35.0, 0.0)),
}


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking from eye at target; fov_y is the vertical field of view in degrees."""

    eye: tuple
    target: tuple
    width: int
    height: int
    fov_y: float = 60.0
    up: tuple = UP

    def __post_init__(self):
        if int(self.width) < 1 or int(self.height) < 1:
            raise HitscanError(f"Camera: size {self.width}x{self.height}; expected at least 1x1")
        if not 0.0 < float(self.fov_y) < 180.0:
            raise HitscanError(f"Camera: fov_y = {self.fov_y}; expected 0 < fov_y < 180")
        eye, target = np.asarray(self.eye, float), np.asarray(self.target, float)
        if eye.shape != (3,) or target.shape != (3,) or not np.all(np.isfinite([eye, target])):
            raise HitscanError(f"Camera: eye {self.eye} and target {self.target}; expected two "
                               "finite 3-vectors")
        if np.array_equal(eye, target):
            raise HitscanError(f"Camera: eye and target are the same point {tuple(eye)}")

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit forward, right and up vectors (float64), right-handed: right = forward x up."""
        forward = _unit(np.subtract(self.target, self.eye, dtype=float))
        up = np.asarray(self.up, float)
        if abs(float(np.dot(forward, _unit(up)))) > 0.999:  # looking straight up or down
            up = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        right = _unit(np.cross(forward, up))
        return forward, right, np.cross(right, forward)

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """(W*H, 3) float32 origins and unit directions through pixel centres, row-major from
        the top-left pixel, so that reshape(H, W, ...) gives the image."""
        w, h = int(self.width), int(self.height)
        forward, right, up = self.basis()
        half_h = np.tan(np.radians(self.fov_y) / 2)
        half_w = half_h * w / h
        x = ((np.arange(w) + 0.5) / w * 2 - 1) * half_w
        y = (1 - (np.arange(h) + 0.5) / h * 2) * half_h
        d = forward + x[None, :, None] * right + y[:, None, None] * up  # (H, W, 3)
        d = (d / np.linalg.norm(d, axis=2, keepdims=True)).reshape(-1, 3).astype(np.float32)
        o = np.tile(np.asarray(self.eye, np.float32), (len(d), 1))
        return o, d

    def pixel_rays(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) float64 origins and unit directions through image-plane points x, y given in
        pixels from the top-left corner (x + 0.5, y + 0.5 is a pixel's centre; add random
        offsets in [0, 1) instead for antialiasing)."""
        w, h = int(self.width), int(self.height)
        forward, right, up = self.basis()
        half_h = np.tan(np.radians(self.fov_y) / 2)
        half_w = half_h * w / h
        sx = (np.asarray(x, float) / w * 2 - 1) * half_w
        sy = (1 - np.asarray(y, float) / h * 2) * half_h
        d = forward + sx[:, None] * right + sy[:, None] * up
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return np.broadcast_to(np.asarray(self.eye, float), d.shape), d

    def tiled_rays(self, tile: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """rays() reordered into tile x tile pixel blocks (row-major blocks, row-major inside;
        clipped at the right and bottom edges), with pixel[i] the row-major index of ray i:
        image.flat[pixel] = values puts results back. Neighbouring pixels then sit in the same
        group of 16 rays, which the wide BVHs trace as one packet."""
        tile = int(tile)
        if tile < 1:
            raise HitscanError(f"Camera.tiled_rays(): tile = {tile}; expected at least 1")
        w, h = int(self.width), int(self.height)
        y, x = np.divmod(np.arange(w * h), w)
        blocks_per_row = -(-w // tile)
        key = ((y // tile) * blocks_per_row + x // tile) * tile * tile + (y % tile) * tile + x % tile
        pixel = np.argsort(key, kind="stable")
        o, d = self.rays()
        return o[pixel], d[pixel], pixel


def scene_frame(bounds) -> tuple[np.ndarray, float]:
    """Bounding-box centre (float64) and largest side: the scale every ray set is derived from."""
    b = np.asarray(bounds, float)
    return (b[0] + b[1]) / 2, float(max(np.max(b[1] - b[0]), 1e-30))


def default_camera(bounds, width: int, height: int, fov_y: float = 60.0) -> Camera:
    """The benchmark camera: looks at the bounding-box centre from
    centre + 1.5 * largest_side * normalize(1, 1, 1.2), Y up."""
    centre, side = scene_frame(bounds)
    eye = centre + 1.5 * side * _unit(np.array([1.0, 1.0, 1.2]))
    return Camera(tuple(eye), tuple(centre), int(width), int(height), fov_y)


def parse_viewpoint(text: str, scene: str | None = None):
    """A viewpoint from the command line: "outside" (None: the default camera), "inside" (the
    scene's interior view, by file name) or "ex,ey,ez/tx,ty,tz" (eye/target)."""
    text = text.strip()
    if text == "outside":
        return None
    if text == "inside":
        stem = os.path.splitext(os.path.basename(str(scene or "")))[0]
        if stem not in INSIDE_VIEWPOINTS:
            raise HitscanError(f"camera: no inside viewpoint known for {scene!r}; known for "
                               f"{', '.join(sorted(INSIDE_VIEWPOINTS))}; give eye/target as "
                               "ex,ey,ez/tx,ty,tz instead")
        return INSIDE_VIEWPOINTS[stem]
    try:
        eye, target = (tuple(float(c) for c in part.split(",")) for part in text.split("/"))
        if len(eye) != 3 or len(target) != 3:
            raise ValueError
    except ValueError:
        raise HitscanError(f"camera: {text!r}; expected inside, outside or ex,ey,ez/tx,ty,tz"
                           ) from None
    return eye, target


def make_camera(bounds, width: int, height: int, viewpoint=None) -> Camera:
    """The default camera, or one at viewpoint = (eye, target) with the default field of view;
    a Camera passes through unchanged."""
    if isinstance(viewpoint, Camera):
        return viewpoint
    if viewpoint is None:
        return default_camera(bounds, width, height)
    eye, target = viewpoint
    return Camera(tuple(map(float, eye)), tuple(map(float, target)), int(width), int(height))
