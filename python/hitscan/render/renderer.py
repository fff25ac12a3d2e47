"""Images of a scene through the public queries: `hitscan.render()` and `hitscan render`.

    image = hitscan.render("cornell", mode="path", samples=64)      # (H, W, 3) uint8
    res = render_timed(scene_or_file, mode="whitted", progress=True)
    res.image, res.linear, res.rays, res.seconds                     # also the linear values
    save_png(res.image, "out.png"); save_linear(res.linear, "out.exr")   # or .npy

Modes (integrators.py): whitted, ao, path, depth, normals, heatmap, and the two quick views
of earlier versions: shaded (Lambert shading and hard shadows from the benchmark light, the
benchmark's own rays) and radiosity (each patch's radiosity, flat per triangle).

The image is cut into tiles of TILE x TILE pixels (4x4 blocks inside, so that neighbouring
camera rays form packets); the tiles are spread over the threads, each tracing its batches
with one thread. Every tile draws its random numbers from (seed, pass, tile), so an image is
the same for any thread count. `path` renders in passes of samples and can report the image
after each (progressive).
"""

from __future__ import annotations

import dataclasses
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .._optional import require
from ..api import Hits
from .camera import Camera, make_camera, scene_frame
from .rays import SHADOW_TMAX, light_position, ray_set, surface_points

#: Rays per query call of the quick modes: keeps every thread busy and memory bounded.
BATCH = 1 << 18
#: Tile side in pixels: 4096 camera rays per batch and sample, enough to amortise numpy's
#: per-call cost (32 is 1.6x slower on the Cornell box).
TILE = 64
#: Image size when neither the call nor the scene's camera gives one.
DEFAULT_SIZE = (640, 480)

BACKGROUND = np.array([0.18, 0.20, 0.24])
ALBEDO = np.array([0.85, 0.80, 0.72])
AMBIENT = 0.15
MODES = ("whitted", "ao", "path", "depth", "normals", "heatmap", "shaded", "radiosity")
#: Radiosity images are exposed so that this percentile of the lit pixels is white.
EXPOSURE_PERCENTILE = 99.0
#: Triangles in no patch (no radiosity value) are drawn in this colour.
NO_PATCH = np.array([0.05, 0.05, 0.06])
#: Heatmaps are scaled so that this percentile of the pixels is the top of the colour map.
HEATMAP_PERCENTILE = 99.5
#: Path tracing reports (and --progressive writes) the image after this many passes at most.
MAX_PASSES = 16
PASS_SAMPLES = 4


@dataclass
class RenderResult:
    image: np.ndarray          # (H, W, 3) uint8, what the PNG shows
    rays: int                  # rays traced, all queries
    seconds: float             # wall time of the render (shaded/radiosity: of the queries)
    linear: np.ndarray | None = None   # (H, W, C) float32: radiance, AO, distance, normal or
                                       # counts (heatmap: nodes, boxes, triangles)
    mode: str = "shaded"
    samples: int = 1           # samples per pixel actually taken
    legend: str = ""           # what the colours mean (heatmap, depth)
    query_seconds: float = 0.0  # time inside the queries, summed over the threads (the rest
                                # is shading and sampling in numpy)


def _error(message: str):
    from .._core import HitscanError

    return HitscanError(f"render(): {message}")


# -- the scene ---------------------------------------------------------------------------------


def _world(scene, structure, threads):
    """A World from a built Scene (its mesh, default material), a SceneDescription, a World,
    or anything load_scene reads (file path, bundled name, Mesh, trimesh)."""
    from ..api import Scene, build
    from .scene_file import load_scene
    from .world import World

    if isinstance(scene, World):
        return scene
    if isinstance(scene, Scene):
        if structure is not None and structure != scene.structure:
            raise _error(f"structure = {structure!r} but the scene is built as "
                         f"{scene.structure!r}; pass the mesh or the scene file instead")
        return World(load_scene(scene.mesh), scene)
    desc = load_scene(scene)   # a SceneDescription passes through
    built = build(desc.mesh, structure=structure, threads=0 if threads is None else threads)
    return World(desc, built)


def _camera(world, width, height, camera) -> Camera:
    desc_cam = world.description.camera
    if camera is None and desc_cam is not None:
        w = desc_cam.width if width is None else width
        h = desc_cam.height if height is None else height
        return dataclasses.replace(desc_cam, width=int(w), height=int(h))
    w = DEFAULT_SIZE[0] if width is None else width
    h = DEFAULT_SIZE[1] if height is None else height
    return make_camera(world.description.mesh.bounds, w, h, camera)


# -- tiles ---------------------------------------------------------------------------------------


def tiles(width: int, height: int, size: int = TILE):
    """The image's tiles in row-major order, each listing its pixels in 4x4 blocks."""
    from .integrators import Tile

    out = []
    for y0 in range(0, height, size):
        for x0 in range(0, width, size):
            cam = Camera((0, 0, 1), (0, 0, 0), min(size, width - x0), min(size, height - y0))
            _, _, order = cam.tiled_rays(4)
            tw = cam.width
            x = x0 + order % tw
            y = y0 + order // tw
            out.append(Tile(x.astype(np.float64), y.astype(np.float64),
                            (y * width + x).astype(np.int64)))
    return out


def _passes(mode: str, samples: int) -> list[int]:
    """Samples per pass: path tracing is progressive, the other modes take one pass."""
    if mode != "path":
        return [samples]
    # Passes of at least PASS_SAMPLES samples: big batches amortise numpy's per-call cost.
    count = max(1, min(MAX_PASSES, samples // PASS_SAMPLES))
    base, extra = divmod(samples, count)
    return [base + (i < extra) for i in range(count)]


def render_timed(scene, width: int | None = None, height: int | None = None, camera=None, *,
                 mode: str = "whitted", samples: int | None = None, light_samples: int = 16,
                 ao_samples: int = 16, ao_radius: float | None = None,
                 max_depth: int | None = None, ambient: float | None = None, background=None,
                 exposure: float = 0.0, counter: str = "nodes", structure: str | None = None,
                 threads: int | None = None, seed: int = 0, tile: int = TILE,
                 progress: bool = False, on_pass=None, triangle_values=None) -> RenderResult:
    """render(), also returning the linear values, the rays traced and the wall time."""
    from .integrators import CHANNELS, COUNTERS, MODES as TILE_MODES, Settings, Tracer

    if mode not in MODES:
        raise _error(f"mode = {mode!r}; expected one of {', '.join(MODES)}")
    if counter not in COUNTERS:
        raise _error(f"counter = {counter!r}; expected one of {', '.join(COUNTERS)}")
    for name, value, low in (("samples", samples, 1), ("light_samples", light_samples, 0),
                             ("ao_samples", ao_samples, 1), ("max_depth", max_depth, 1),
                             ("tile", tile, 1), ("seed", seed, 0)):
        if value is not None and (not isinstance(value, (int, np.integer)) or value < low):
            raise _error(f"{name} = {value!r}; expected an integer >= {low}")
    for name, value, low in (("ao_radius", ao_radius, 0.0), ("ambient", ambient, 0.0),
                             ("exposure", exposure, -np.inf)):
        if value is not None and not (np.isfinite(float(value)) and float(value) >= low):
            raise _error(f"{name} = {value!r}; expected a finite number"
                         f"{' >= 0' if low == 0 else ''}")
    world = _world(scene, structure, threads)
    cam = _camera(world, width, height, camera)
    if mode in ("shaded", "radiosity"):
        return _quick(world.scene, cam, threads, mode, triangle_values)

    bare = not world.description.lights and not len(world.emitters)
    if background is None:
        background = BACKGROUND if bare else np.zeros(3)
    try:
        background = np.broadcast_to(np.asarray(background, np.float64), (3,)).copy()
    except (TypeError, ValueError):
        background = np.full(3, np.nan)
    if not np.all(np.isfinite(background)) or np.any(background < 0):
        raise _error(f"background = {background.tolist()}; expected a finite radiance >= 0 "
                     "(one value or three)")
    samples = samples or {"path": 16}.get(mode, 1)
    st = Settings(samples=1, light_samples=light_samples, ao_samples=ao_samples,
                  ao_radius=ao_radius or 0.0, max_depth=max_depth or 0,
                  ambient=(AMBIENT if bare else 0.0) if ambient is None else float(ambient),
                  background=background)
    kernel = TILE_MODES[mode]
    jobs = tiles(cam.width, cam.height, tile)
    channels = CHANNELS[mode]
    total = np.zeros((cam.width * cam.height, channels))
    workers = int(threads) if threads else (os.cpu_count() or 1)
    passes = _passes(mode, samples)
    rays, done, query_seconds = 0, 0, 0.0
    tqdm = require("tqdm", "render progress bars").tqdm
    import sys

    bar = tqdm(total=len(passes) * len(jobs), desc=f"render {mode}", unit="tile",
               file=sys.stderr, disable=not progress, leave=False)
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for k, n in enumerate(passes):
            pass_st = dataclasses.replace(st, samples=n)

            def run(i, pass_index=k, pass_st=pass_st):
                rng = np.random.default_rng([seed, pass_index, i])
                return kernel(world, cam, jobs[i], rng, pass_st, Tracer(world.scene))

            for i, res in enumerate(pool.map(run, range(len(jobs)))):
                total[jobs[i].pixel] += res.values * n
                rays += res.rays
                query_seconds += res.query_seconds
                bar.update()
            done += n
            if on_pass is not None:
                on_pass(_finish(total / done, cam, mode, counter, exposure, world, done,
                                rays, time.perf_counter() - start, query_seconds))
    bar.close()
    return _finish(total / done, cam, mode, counter, exposure, world, done, rays,
                   time.perf_counter() - start, query_seconds)


def _finish(values, cam, mode, counter, exposure, world, samples, rays, seconds,
            query_seconds) -> RenderResult:
    from .integrators import COUNTERS

    h, w = cam.height, cam.width
    linear = values.reshape(h, w, -1).astype(np.float32)
    legend = ""
    if mode in ("whitted", "path"):
        rgb = _display(values * 2.0 ** exposure)
    elif mode == "ao":
        rgb = _display(values)
    elif mode == "depth":
        d = values[:, 0]
        finite = np.isfinite(d)
        near, far = (d[finite].min(), d[finite].max()) if finite.any() else (0.0, 1.0)
        gray = np.zeros_like(d)
        gray[finite] = 1 - 0.85 * (d[finite] - near) / max(far - near, 1e-30)
        rgb = _display(np.repeat(gray[:, None], 3, axis=1))
        legend = f"distance {near:.4g} (white) to {far:.4g} (dark); black: no hit"
    elif mode == "normals":
        rgb = np.clip((values + 1) * 127.5 + 0.5, 0, 255).astype(np.uint8)
        rgb[~np.any(values != 0, axis=1)] = 0
    else:  # heatmap
        counts = values[:, COUNTERS.index(counter)]
        top = max(float(np.percentile(counts, HEATMAP_PERCENTILE)), 1.0)
        label = {"nodes": "nodes visited", "boxes": "boxes tested",
                 "triangles": "triangles tested"}[counter]
        legend = (f"{label} per ray, {world.scene.structure}: mean {counts.mean():.1f}, "
                  f"max {counts.max():.0f}")
        image = _with_scale(_colour_map(counts / top).reshape(h, w, 3), top, legend)
        return RenderResult(image, rays, seconds, linear, mode, samples, legend, query_seconds)
    return RenderResult(rgb.reshape(h, w, 3), rays, seconds, linear, mode, samples, legend,
                        query_seconds)


def _colour_map(x: np.ndarray) -> np.ndarray:
    """Values in [0, 1] (clipped) to uint8 colours of matplotlib's perceptually uniform
    "inferno" map."""
    colormaps = require("matplotlib", "colour maps of depth and counter images").colormaps

    return (colormaps["inferno"](np.clip(x, 0, 1))[..., :3] * 255 + 0.5).astype(np.uint8)


def _with_scale(image: np.ndarray, top: float, label: str) -> np.ndarray:
    """The image with its colour scale below: a gradient bar from 0 to top, ticks, a label."""
    require("PIL", "render images")
    from PIL import Image, ImageDraw

    h, w, _ = image.shape
    bar_h, pad = max(8, h // 40), 4
    strip_h = bar_h + 2 * pad + 24
    strip = np.full((strip_h, w, 3), 255, np.uint8)
    margin = min(30, w // 8)
    ramp = np.linspace(0, 1, max(w - 2 * margin, 1))
    strip[pad:pad + bar_h, margin:margin + len(ramp)] = _colour_map(ramp)[None]
    canvas = Image.fromarray(np.concatenate([image, strip], axis=0))
    draw = ImageDraw.Draw(canvas)
    y = h + pad + bar_h + 1
    draw.text((margin, y), "0", fill=(0, 0, 0))
    top_text = f"{top:.0f}+"
    draw.text((max(margin, w - margin - 6 * len(top_text)), y), top_text, fill=(0, 0, 0))
    while len(label) > 1 and draw.textlength(label) > w - 2 * margin:
        label = label[:-2] + "…" if not label.endswith("…") else label[:-2] + "…"
    draw.text((margin, y + 11), label, fill=(0, 0, 0))
    return np.asarray(canvas)


# -- the quick modes of earlier versions ---------------------------------------------------------


def _batched(query, rs, threads):
    """Run query over rs in BATCH-sized pieces and concatenate (Hits or bool arrays)."""
    parts = []
    for i in range(0, len(rs), BATCH):
        piece = rs.subset(slice(i, i + BATCH))
        parts.append(query(piece.origins, piece.directions, piece.tmin, piece.tmax,
                           threads=threads))
    return parts


def _quick(scene, cam, threads, mode, triangle_values) -> RenderResult:
    """shaded: the benchmark's primary and shadow rays, Lambert shading; radiosity: flat
    triangle_values per triangle."""
    mesh = scene.mesh
    o, d = cam.rays()
    primary = ray_set("primary", o, d, np.inf, "intersect")

    start = time.perf_counter()
    parts = _batched(scene.intersect, primary, threads)
    seconds = time.perf_counter() - start
    hits = Hits.concatenate(parts)
    if mode == "radiosity":
        rgb = _radiosity_colours(mesh, hits, triangle_values)
        return RenderResult(_display(rgb).reshape(cam.height, cam.width, 3), len(primary),
                            seconds, mode=mode)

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
                        len(primary) + len(shadow), seconds, mode=mode)


def _radiosity_colours(mesh, hits, triangle_values) -> np.ndarray:
    """Each pixel's patch radiosity (the ALBEDO tint, exposed by EXPOSURE_PERCENTILE)."""
    values = np.asarray(triangle_values, np.float64) if triangle_values is not None else None
    if values is None or values.shape != (mesh.triangle_count,):
        raise _error("mode='radiosity' needs triangle_values, one value per triangle "
                     f"({mesh.triangle_count},); got "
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
    """Linear colours in [0, 1] (clipped) to uint8 with the display gamma."""
    return np.clip(np.clip(rgb, 0, None) ** (1 / 2.2) * 255 + 0.5, 0, 255).astype(np.uint8)


def render(scene, width: int | None = None, height: int | None = None, camera=None,
           **options) -> np.ndarray:
    """(H, W, 3) uint8 image of scene: a scene file (TOML/JSON, see docs/scene_format.md), a
    mesh file, a bundled name ("bunny", "cornell", "showcase"), a Mesh, a SceneDescription or
    a built Scene (then rendered with its structure and the default material).

    width, height: the image size (default: the scene's camera, else 640x480); camera: a
    Camera or (eye, target) (default: the scene's camera, else the benchmark view).
    Options (render_timed): mode ("whitted" default, "ao", "path", "depth", "normals",
    "heatmap", "shaded", "radiosity"), samples (per pixel: 1, path 16), light_samples
    (whitted, per diffuse hit: 16), ao_samples (16), ao_radius (10% of the scene's largest side), max_depth
    (whitted 6, path 8), ambient (whitted: unshadowed light at diffuse hits; 0.15 for bare
    meshes), background (radiance of rays that miss: one value or RGB; a grey sky for bare
    meshes, else black), exposure (stops), counter (heatmap: "nodes", "boxes",
    "triangles"), structure, threads, seed, progress, on_pass (path: called with the
    RenderResult after each pass), triangle_values (radiosity).
    """
    return render_timed(scene, width, height, camera, **options).image


def save_png(image: np.ndarray, path) -> None:
    """Write an (H, W, 3) uint8 image as PNG."""
    require("PIL", "save_png()")
    from PIL import Image

    Image.fromarray(np.asarray(image, np.uint8), "RGB").save(path, format="PNG")


def save_linear(values: np.ndarray, path) -> None:
    """Write linear values (H, W, C) float32 as .npy, or as OpenEXR (.exr, 32-bit float, ZIP
    compressed; needs `pip install OpenEXR`): RGB for three channels, Y for one."""
    path = os.fspath(path)
    values = np.ascontiguousarray(values, np.float32)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".npy":
        np.save(path, values)
        return
    if ext != ".exr":
        raise _error(f"linear output {path!r}: expected a .exr or .npy file name")
    try:
        import OpenEXR
    except ImportError:
        raise _error("writing .exr needs the OpenEXR package (pip install OpenEXR); "
                     "or write .npy") from None
    channels = {"RGB": values} if values.shape[2] == 3 else {"Y": values[..., 0]}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, channels).write(path)
