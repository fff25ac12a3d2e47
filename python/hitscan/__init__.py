"""hitscan: fast ray casting against triangle meshes.

    import hitscan
    mesh = hitscan.load("scene.ply")
    scene = hitscan.build(mesh)                 # 8-wide SIMD BVH (bvh8) by default
    hits = scene.intersect(origins, directions)          # hits.t, hits.prim, hits.u, hits.v
    blocked = scene.occluded(origins, directions, tmax=dist)
    seen = scene.visible(p, q)
"""

from ._core import HitscanError, __version__
from . import camera, cost_model
from .api import Hits, Mesh, Scene, TraversalCounters, build, kernels, presets, structures
from .io import load

__all__ = ["HitscanError", "Hits", "Mesh", "Scene", "TraversalCounters", "build", "camera",
           "cost_model", "kernels", "load", "presets", "structures", "__version__"]
