"""hitscan: fast ray casting against triangle meshes.

    import hitscan
    mesh = hitscan.load("scene.ply")
    scene = hitscan.build(mesh)                 # 8-wide SIMD BVH (bvh8) by default
    hits = scene.intersect(origins, directions)          # hits.t, hits.prim, hits.u, hits.v
    every = scene.intersect_all(origins, directions)     # CSR: every.offsets, every.t, ...
    near = scene.closest_points(points)                  # near.point, near.distance, ...
    blocked = scene.occluded(origins, directions, tmax=dist)
    seen = scene.visible(p, q)
    forest = hitscan.build_instances([tree, rock], transforms, mesh_index)  # placed meshes
    F, stderr = hitscan.view_factors(mesh, groups)      # between groups of triangles
    b = hitscan.solve_radiosity(F, emission, reflectance).radiosity
    image = hitscan.render("cornell", mode="path", samples=64)   # (H, W, 3) uint8

The core (this module: Mesh, build, load, the queries, HitscanError) needs numpy alone. The
rest are subpackages, imported when first used: hitscan.render (camera, scene files,
integrators, renderer), hitscan.radiometry (view factors, radiosity), hitscan.bench (timing,
peers, tree quality, the cost model), hitscan.plot (figures), hitscan.cli (`hitscan ...`).
"""

from ._core import HitscanError, __version__
from .api import (Hits, Mesh, Scene, TraversalCounters, TreeBoxes, build, kernels, presets,
                  structure_availability, structures)
# hitscan.open reads a saved scene; left out of __all__ so that `from hitscan import *` does
# not hide the builtin open.
from .api import open_scene as open  # noqa: A001
from .io import load

# The rest is imported when first used, so that `import hitscan` loads the core alone (numpy
# and the extension): name -> the module that defines it (a subpackage: the name is it).
_LAZY = {"HitList": "surface", "ClosestPoints": "surface",
         "build_instances": "instances", "Instances": "instances", "InstanceHits": "instances",
         "render": "render", "radiometry": "radiometry", "bench": "bench",
         "distributed": "distributed",
         "camera": "render.camera", "cost_model": "bench.cost_model",
         "solve_radiosity": "radiometry.radiosity", "view_factors": "radiometry.viewfactor",
         "render_timed": "render.renderer", "save_linear": "render.renderer",
         "save_png": "render.renderer", "SceneDescription": "render.scene_file",
         "load_scene": "render.scene_file"}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'hitscan' has no attribute {name!r}")
    import importlib

    module = importlib.import_module(f".{_LAZY[name]}", __name__)
    value = module if _LAZY[name].rsplit(".", 1)[-1] == name else getattr(module, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["ClosestPoints", "HitList", "HitscanError", "Hits", "InstanceHits", "Instances",
           "Mesh", "Scene", "TraversalCounters", "bench", "build", "build_instances",
           "camera", "cost_model", "distributed", "kernels", "load", "load_scene", "presets", "radiometry",
           "render", "render_timed",
           "save_linear", "save_png", "SceneDescription", "solve_radiosity",
           "structure_availability", "structures", "TreeBoxes", "view_factors", "__version__"]
