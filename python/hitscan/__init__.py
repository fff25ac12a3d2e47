"""hitscan: fast ray casting against triangle meshes.

    import hitscan
    mesh = hitscan.load("scene.ply")
    scene = hitscan.build(mesh)                 # 8-wide SIMD BVH (bvh8) by default
    hits = scene.intersect(origins, directions)          # hits.t, hits.prim, hits.u, hits.v
    blocked = scene.occluded(origins, directions, tmax=dist)
    seen = scene.visible(p, q)
    F, stderr = hitscan.view_factors(mesh, groups)      # between groups of triangles
    b = hitscan.solve_radiosity(F, emission, reflectance).radiosity
    image = hitscan.render("cornell", mode="path", samples=64)   # (H, W, 3) uint8
"""

from ._core import HitscanError, __version__
from . import camera, cost_model
from .api import (Hits, Mesh, Scene, TraversalCounters, TreeBoxes, build, kernels, presets,
                  structure_availability, structures)
from .io import load
from .radiosity import solve_radiosity
from .renderer import render, render_timed, save_linear, save_png
from .scene_file import SceneDescription, load_scene
from .viewfactor import view_factors

__all__ = ["HitscanError", "Hits", "Mesh", "Scene", "TraversalCounters", "build", "camera",
           "cost_model", "kernels", "load", "load_scene", "presets", "render", "render_timed",
           "save_linear", "save_png", "SceneDescription", "solve_radiosity",
           "structure_availability", "structures", "TreeBoxes", "view_factors", "__version__"]
