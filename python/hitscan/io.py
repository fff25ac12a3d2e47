"""Reading meshes from files through trimesh (PLY, OBJ, GLB/GLTF, STL, OFF, ...)."""

from __future__ import annotations

import os
from typing import Any

from ._core import HitscanError
from ._optional import require
from .api import Mesh

#: The Stanford Bunny shipped with the package (see data/CREDITS.md): the default scene.
DEFAULT_SCENE = os.path.join(os.path.dirname(__file__), "data", "bunny.ply")


def load(path: Any) -> Mesh:
    """Read a triangle mesh from a file. Multi-object files (OBJ, GLB scenes) are concatenated;
    vertices are not welded and degenerate faces are kept, so ids match the file's face order.
    "bunny" names the bundled default scene.
    """
    where = "load()"
    try:
        # bytes paths in the file system's encoding, undecodable bytes kept (surrogateescape)
        path = os.fsdecode(os.fspath(path))
    except TypeError:
        raise HitscanError(f"{where}: path is a {type(path).__name__}; expected a str, bytes or "
                           "os.PathLike file name") from None
    if path == "bunny":
        path = DEFAULT_SCENE
    if not os.path.isfile(path):
        raise HitscanError(f"{where}: cannot read {path!r}: no such file")
    trimesh = require("trimesh", "load() of mesh files")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:
        raise HitscanError(f"{where}: cannot read {path!r} as a mesh: {exc}") from None
    faces = getattr(mesh, "faces", None)
    if faces is None or len(faces) == 0:
        raise HitscanError(f"{where}: {path!r} contains no triangles; expected a triangle mesh")
    return Mesh(mesh.vertices, faces, _where=f"load({os.path.basename(path)!r})")
