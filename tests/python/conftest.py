"""Shared fixtures: seeded meshes and rays, and the shared benchmark scenes when present."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import hitscan

SHARED_SCENES = Path(__file__).resolve().parents[2].parent / "shared" / "scenes"
SCENE_FILES = ["bunny.ply", "sibenik.ply", "crytek_sponza.ply"]


def shared_scene(name: str) -> Path:
    """The path of a shared scene; skips when absent, but fails in CI (CI=true), where the
    scenes are always there and a skip would hide the tests that need them."""
    path = SHARED_SCENES / name
    if not path.is_file():
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but shared scene {name} is not at {SHARED_SCENES}")
        pytest.skip(f"shared scene {name} not present at {SHARED_SCENES}")
    return path


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def random_soup(rng, n=300, size=0.2):
    """n random triangles in the unit cube: heavy overlap."""
    centres = rng.random((n, 1, 3))
    verts = (centres + (rng.random((n, 3, 3)) - 0.5) * size).reshape(-1, 3)
    return verts, np.arange(3 * n).reshape(n, 3)


def closed_cube(k=4):
    """A closed axis-aligned cube [-1, 1]^3, each face a k x k grid of quads split in two,
    with shared (welded) vertices."""
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box(extents=(2, 2, 2))
    for _ in range(int(np.log2(k))):
        box = box.subdivide()
    return np.asarray(box.vertices), np.asarray(box.faces)


def random_rays(rng, n, lo=-0.2, hi=1.2):
    origins = lo + rng.random((n, 3)) * (hi - lo)
    directions = rng.normal(size=(n, 3))
    return origins, directions


@pytest.fixture(params=[s for s in hitscan.structures() if s != "naive"])
def structure(request):
    return request.param
