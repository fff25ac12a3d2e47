"""bvh4 and bvh8 from Python: every kernel this CPU runs, packets on and off, each binary tree
they collapse, against naive on camera rays (scanline and tiled order) and on random rays;
their options' errors; the tiled camera rays."""

from __future__ import annotations

import numpy as np
import pytest

import hitscan
from conftest import closed_cube, random_rays, random_soup
from hitscan.render.camera import default_camera
from test_api import assert_hits_match

WIDE = ("bvh4", "bvh8")


@pytest.fixture(scope="module")
def soup():
    v, f = random_soup(np.random.default_rng(7), n=1500)
    return hitscan.Mesh(v, f)


def camera_rays(mesh, tiled: bool):
    cam = default_camera(mesh.bounds, 48, 32)
    if tiled:
        o, d, _ = cam.tiled_rays(4)
        return o, d
    return cam.rays()


def test_kernels_lists_what_this_cpu_runs():
    kernels = hitscan.kernels()
    assert kernels[0] == "scalar"
    assert set(kernels) <= {"scalar", "sse4", "avx2", "avx512"}
    assert len(set(kernels)) == len(kernels)


@pytest.mark.parametrize("structure", WIDE)
@pytest.mark.parametrize("tiled", [False, True])
def test_every_kernel_with_and_without_packets_matches_naive(soup, structure, tiled):
    o, d = camera_rays(soup, tiled)
    ro, rd = random_rays(np.random.default_rng(8), 500)
    naive = hitscan.build(soup, structure="naive")
    for origins, directions in ((o, d), (ro, rd)):
        ref = naive.intersect(origins, directions)
        ref_occ = naive.occluded(origins, directions)
        for kernel in ["auto", *hitscan.kernels()]:
            for packets in (True, False):
                scene = hitscan.build(soup, structure=structure, kernel=kernel, packets=packets)
                assert_hits_match(ref, scene.intersect(origins, directions))
                np.testing.assert_array_equal(scene.occluded(origins, directions), ref_occ)


@pytest.mark.parametrize("structure", WIDE)
@pytest.mark.parametrize("collapse_from", ["bvh2.binned", "bvh2.sweep", "bvh2.median"])
def test_collapsed_from_each_binary_tree(structure, collapse_from):
    v, f = closed_cube(6)
    o, d = camera_rays(hitscan.Mesh(v, f), False)
    ref = hitscan.build(v, f, structure="naive").intersect(o, d)
    scene = hitscan.build(v, f, structure=structure, collapse_from=collapse_from)
    assert_hits_match(ref, scene.intersect(o, d))
    assert scene.options["collapse_from"] == collapse_from


def test_stats_of_a_wide_tree(soup):
    st = hitscan.build(soup, structure="bvh8").stats()
    assert st["kernel"] == hitscan.kernels()[-1]  # auto: the widest
    assert st["width"] == 8 and st["packets"] == 1.0
    assert st["epo"] is None  # defined for binary trees only
    assert 0 < st["block_fill"] <= 1
    assert st["nodes"] == st["wide_nodes"] + st["leaves"]
    assert hitscan.build(soup, structure="bvh2.binned").stats()["kernel"] is None


@pytest.mark.parametrize("kwargs, words", [
    ({"kernel": "avx9000"}, ["kernel = 'avx9000'", "auto, scalar, sse4, avx2, avx512"]),
    ({"kernel": 3}, ["kernel = 3", "string"]),
    ({"collapse_from": "bvh2.fancy"}, ["collapse_from = 'bvh2.fancy'", "bvh2.binned"]),
    ({"collapse_from": "naive"}, ["collapse_from = 'naive'"]),
    ({"packets": "yes"}, ["packets = 'yes'", "True or False"]),
    ({"packets": 1}, ["packets = 1"]),
])
def test_bad_wide_options_are_clear_errors(soup, kwargs, words):
    with pytest.raises(hitscan.HitscanError) as err:
        hitscan.build(soup, structure="bvh8", **kwargs)
    for w in words:
        assert w in str(err.value)


def test_a_kernel_this_cpu_lacks_is_an_error(soup):
    missing = [k for k in ("sse4", "avx2", "avx512") if k not in hitscan.kernels()]
    if not missing:
        pytest.skip("this CPU runs every kernel")
    with pytest.raises(hitscan.HitscanError, match="not supported by this CPU"):
        hitscan.build(soup, structure="bvh8", kernel=missing[0])


@pytest.mark.parametrize("size, tile", [((48, 32), 4), ((50, 33), 4), ((7, 5), 3), ((5, 5), 1)])
def test_tiled_rays_are_the_camera_rays_in_tiles(size, tile):
    cam = default_camera(((0, 0, 0), (1, 1, 1)), *size)
    o, d = cam.rays()
    to, td, pixel = cam.tiled_rays(tile)
    assert sorted(pixel.tolist()) == list(range(size[0] * size[1]))  # a permutation
    np.testing.assert_array_equal(td, d[pixel])
    np.testing.assert_array_equal(to, o[pixel])
    w = size[0]
    blocks = (pixel // w // tile) * 1000 + (pixel % w) // tile
    # each tile's pixels are contiguous in the new order
    changes = np.count_nonzero(np.diff(blocks)) + 1
    assert changes == len(np.unique(blocks))
    with pytest.raises(hitscan.HitscanError, match="tile = 0"):
        cam.tiled_rays(0)
