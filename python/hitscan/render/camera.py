"""Pinhole camera: primary rays as numpy arrays (see docs/benchmarks.md for the default view).

Viewpoints by name (resolve_viewpoint): "outside" is the benchmark's default view from outside
the bounding box (most of its rays miss small objects); "inside" the known interior view of
sibenik and crytek_sponza; "framing" moves the camera along the default direction until the
object fills the frame (a rule for any mesh); "auto" is inside where one is known, else framing.

    cam = default_camera(mesh.bounds, 1024, 768)
    origins, directions = cam.rays()        # (W*H, 3) float32, row-major, top row first
    origins, directions, pixel = cam.tiled_rays(4)   # the same in 4x4 pixel tiles
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .._core import HitscanError

#: World up axis: the benchmark scenes are Y-up.
UP = (0.0, 1.0, 0.0)

#: Camera positions inside the interior scenes (docs/benchmarks.md), keyed by file stem:
#: eye, target. Almost every primary ray hits from there and secondary rays stay inside.
INSIDE_VIEWPOINTS = {
    "sibenik": ((-17.0, -11.0, 0.0), (10.0, -9.0, 0.0)),
    "crytek_sponza": ((-110.0, 20.0, -4.0), (100.0, 35.0, 0.0)),
}


#: Viewpoints known by name; "auto" resolves to "inside" or "framing".
NAMED_VIEWPOINTS = ("auto", "framing", "inside", "outside")

#: Direction from the target to the eye of the default and the framing camera.
VIEW_DIRECTION = (1.0, 1.0, 1.2)

#: The framing camera moves in until this share of a probe image's rays hits the mesh ...
FRAMING_HIT_SHARE = 0.95
#: ... in steps of this factor on the distance, from where the bounding sphere just fits ...
FRAMING_STEP = 0.95
#: ... and never nearer than this fraction of the bounding sphere's radius to the surface
#: ahead (the eye moves along its own central ray, so it cannot pass through the mesh).
FRAMING_MIN_GAP = 0.1
FRAMING_PROBE_ROWS = 48  # rows of the probe image (columns follow the aspect ratio)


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
    eye = centre + 1.5 * side * _unit(np.array(VIEW_DIRECTION))
    return Camera(tuple(eye), tuple(centre), int(width), int(height), fov_y)


def _probe_hits(scene, cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(hit mask, hit points) of a small image from cam's view, rows FRAMING_PROBE_ROWS."""
    rows = FRAMING_PROBE_ROWS
    cols = max(1, round(rows * cam.width / cam.height))
    probe = Camera(cam.eye, cam.target, cols, rows, cam.fov_y, cam.up)
    o, d = probe.rays()
    hits = scene.intersect(o, d)
    hit = hits.prim >= 0
    points = o[hit].astype(float) + hits.t[hit, None].astype(float) * d[hit].astype(float)
    return hit, points


def framing_camera(mesh, width: int, height: int, scene=None, fov_y: float = 60.0) -> Camera:
    """A camera from which the object fills the frame, for any mesh. It looks along the default
    camera's direction, first from where the bounding sphere (bounding-box centre, farthest
    vertex) just fits the narrower field of view; the target then moves, across the view, to
    the centroid of the hit points of a probe image (the silhouette's middle); then the eye
    moves in along its central ray (FRAMING_STEP per probe) until FRAMING_HIT_SHARE of the
    probe's rays hit, stopping FRAMING_MIN_GAP radii short of the surface that ray meets.
    scene: a built hitscan.Scene of mesh for the probes (None builds the default structure)."""
    if scene is None:
        from ..api import build

        scene = build(mesh)
    lo, hi = (np.asarray(b, float) for b in mesh.bounds)
    centre = (lo + hi) / 2
    v = np.asarray(mesh.vertices, float)
    radius = float(np.sqrt(np.max(np.sum((v - centre) ** 2, axis=1)))) if len(v) else 0.0
    radius = max(radius, 1e-30)
    back = _unit(np.array(VIEW_DIRECTION))
    half_v = np.radians(fov_y) / 2
    half = min(half_v, np.arctan(np.tan(half_v) * width / height))  # the narrower half-angle
    distance = radius / np.sin(half)

    def at(target, dist):
        eye = target + dist * back
        return Camera(tuple(map(float, eye)), tuple(map(float, target)), int(width), int(height),
                      fov_y)

    cam = at(centre, distance)
    hit, points = _probe_hits(scene, cam)
    if not hit.any():
        return cam
    offset = points.mean(axis=0) - centre
    target = centre + offset - np.dot(offset, back) * back
    cam = at(target, distance)
    forward = -back[None, :].astype(np.float32)
    for _ in range(200):
        hit, _ = _probe_hits(scene, cam)
        if hit.mean() >= FRAMING_HIT_SHARE:
            break
        ahead = float(scene.intersect(np.array([cam.eye], np.float32), forward).t[0])
        step = distance * (1 - FRAMING_STEP)
        if ahead - step < FRAMING_MIN_GAP * radius:
            break
        distance *= FRAMING_STEP
        cam = at(target, distance)
    return cam


def resolve_viewpoint(mesh, viewpoint, scene_name=None, width: int = 1024, height: int = 768,
                      scene=None) -> tuple:
    """(what make_camera and make_rays take, the viewpoint's name) for viewpoint: None or
    "outside" (None: the default camera), "inside" (the interior view of scene_name), "framing"
    (framing_camera; scene: a built Scene of mesh for its probes), "auto" (inside where the
    scene's name has an interior view, else framing), (eye, target) or a Camera ("given")."""
    if viewpoint is None or viewpoint == "outside":
        return None, "outside"
    if isinstance(viewpoint, str):
        if viewpoint == "auto":
            viewpoint = "inside" if _stem(scene_name) in INSIDE_VIEWPOINTS else "framing"
        if viewpoint == "framing":
            cam = framing_camera(mesh, width, height, scene)
            return (cam.eye, cam.target), "framing"
        if viewpoint == "inside":
            return parse_viewpoint("inside", scene_name), "inside"
        return parse_viewpoint(viewpoint, scene_name), "given"
    return viewpoint, "given"


def _stem(scene_name) -> str:
    return os.path.splitext(os.path.basename(str(scene_name or "")))[0]


def parse_viewpoint(text: str, scene: str | None = None):
    """A viewpoint from the command line: "outside" (None: the default camera), "inside" (the
    scene's interior view, by file name), "auto" or "framing" (returned as they are: they need
    the mesh, see resolve_viewpoint) or "ex,ey,ez/tx,ty,tz" (eye/target)."""
    text = text.strip()
    if text == "outside":
        return None
    if text in ("auto", "framing"):
        return text
    if text == "inside":
        stem = _stem(scene)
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
        raise HitscanError(f"camera: {text!r}; expected auto, framing, inside, outside or "
                           "ex,ey,ez/tx,ty,tz") from None
    return eye, target


def make_camera(bounds, width: int, height: int, viewpoint=None) -> Camera:
    """The default camera, or one at viewpoint = (eye, target) with the default field of view;
    a Camera passes through unchanged."""
    if isinstance(viewpoint, Camera):
        return viewpoint
    if isinstance(viewpoint, str):
        raise HitscanError(f"make_camera(): viewpoint {viewpoint!r} needs the mesh; resolve it "
                           "with camera.resolve_viewpoint() first")
    if viewpoint is None:
        return default_camera(bounds, width, height)
    eye, target = viewpoint
    return Camera(tuple(map(float, eye)), tuple(map(float, target)), int(width), int(height))
