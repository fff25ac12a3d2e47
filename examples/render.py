"""Rendering from Python: a bundled scene through hitscan.render, then the same idea by hand
(ambient occlusion from camera rays, first hits and cosine-distributed occlusion rays), to
show the helpers a renderer of your own is made of. Writes two PNGs to the working folder."""

import dataclasses

import numpy as np

import hitscan
from hitscan.render.rays import face_normals
from hitscan.sampling import cosine_directions, stratified_2d

# 1. The renderer: a scene file or a bundled name in, an (H, W, 3) uint8 image out.
res = hitscan.render_timed("cornell", 160, 120, mode="path", samples=8)
hitscan.save_png(res.image, "cornell_path.png")
print(f"path: {res.rays:,} rays in {res.seconds:.2f} s")

# 2. By hand: the scene file's camera at another size, its rays in 4x4 tiles (packets).
desc = hitscan.load_scene("cornell")
scene = hitscan.build(desc.mesh)
cam = dataclasses.replace(desc.camera, width=160, height=120)
origins, directions, pixel = cam.tiled_rays(4)       # image.flat[pixel] = values
hits = scene.intersect(origins, directions)
hit = np.flatnonzero(hits.prim >= 0)
points = origins[hit] + hits.t[hit, None] * directions[hit]
normals = face_normals(desc.mesh, hits.prim[hit])
normals[np.sum(normals * directions[hit], axis=1) > 0] *= -1   # face the camera
# 16 stratified cosine-weighted directions per point; occluders count within 100 units.
u1, u2 = stratified_2d(np.random.default_rng(0), len(hit), 16)
rays = cosine_directions(np.repeat(normals, 16, axis=0), u1.ravel(), u2.ravel())
starts = np.repeat(points + 1e-3 * normals, 16, axis=0)
blocked = scene.occluded(starts, rays, tmax=100.0).reshape(-1, 16)
ao = np.ones(cam.width * cam.height)
ao[pixel[hit]] = 1 - blocked.mean(axis=1)
hitscan.save_png(np.repeat((255 * ao.reshape(120, 160, 1)).astype(np.uint8), 3, axis=2),
                 "cornell_ao.png")
print(f"ambient occlusion: {len(hit):,} points, mean {ao[pixel[hit]].mean():.2f}")
