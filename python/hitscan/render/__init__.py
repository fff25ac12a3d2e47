"""hitscan.render: images from the core's queries. `camera` (viewpoints, framing and inside
cameras), `rays` (the rays a camera casts: primary, shadow, diffuse, random; the benchmark
uses them too), `scene_file` (TOML/JSON scenes: meshes, materials, lights), `world` and
`integrators` (whitted, ao, path, depth, normals, counters), `renderer` (tiles over all
cores, PNG and EXR output). Needs the [render] extra for images (pillow, matplotlib, tqdm).

    image = hitscan.render.render("cornell", mode="path", samples=64)   # (H, W, 3) uint8
"""
from __future__ import annotations

import sys
import types

from .camera import Camera, make_camera
from .renderer import render, render_timed, save_linear, save_png
from .scene_file import SceneDescription, load_scene

__all__ = ["Camera", "SceneDescription", "load_scene", "make_camera", "render", "render_timed",
           "save_linear", "save_png"]


class _CallableModule(types.ModuleType):
    """`hitscan.render` was the render() function before it was this package: calling the
    package still renders, so that code written then keeps working."""

    def __call__(self, *args, **kwargs):
        return render(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
