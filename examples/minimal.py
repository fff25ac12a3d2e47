"""The smallest complete use of hitscan from Python: a unit quad, four rays, the three queries."""

import numpy as np

import hitscan

vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float32)
faces = np.array([[0, 1, 2], [0, 2, 3]])
scene = hitscan.build(vertices, faces)  # structure="bvh8" by default

origins = np.array([[0.25, 0.5, 1], [0.75, 0.5, 1], [2, 2, 1], [0.5, 0.5, -1]], dtype=np.float32)
directions = np.tile([0, 0, -1], (4, 1))

hits = scene.intersect(origins, directions)
print("t    ", hits.t)       # [1. 1. inf inf]
print("prim ", hits.prim)    # [1 0 -1 -1]
print("shadow", scene.occluded(origins, directions, tmax=0.5))  # nothing within half a unit
print("p sees q", scene.visible(origins, origins - [0, 0, 2]))  # the quad is in between for two
