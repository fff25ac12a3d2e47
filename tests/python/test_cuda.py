"""cuda.bvh2 from Python: listed as unavailable with its reason where there is no CUDA build or
no device (then building it raises HitscanError naming what is missing), and on a device the
same answers as naive for intersect, occluded and visible on numpy arrays."""

from __future__ import annotations

import numpy as np
import pytest

import hitscan
from conftest import random_rays, random_soup


def cuda_reason():
    availability = hitscan.structure_availability()
    assert "cuda.bvh2" in availability
    return availability["cuda.bvh2"]


def test_availability_lists_every_structure_and_structures_only_the_usable():
    availability = hitscan.structure_availability()
    assert [n for n, why in availability.items() if why is None] == hitscan.structures()
    for name, why in availability.items():
        assert why is None or (isinstance(why, str) and why), name


def test_unavailable_cuda_raises_the_reason(rng):
    why = cuda_reason()
    if why is None:
        pytest.skip("a CUDA device is usable here")
    assert "cuda.bvh2" not in hitscan.structures()
    assert why.startswith(("hitscan was built without CUDA", "no CUDA device: cudaGetDeviceCount "))
    v, f = random_soup(rng, 10)
    with pytest.raises(hitscan.HitscanError) as e:
        hitscan.build(v, f, structure="cuda.bvh2")
    assert "cuda.bvh2" in str(e.value) and why in str(e.value)


def test_cuda_matches_naive_on_a_device(rng):
    if cuda_reason() is not None:
        pytest.skip(cuda_reason())
    v, f = random_soup(rng, 500)
    o, d = random_rays(rng, 5000)
    naive = hitscan.build(v, f, structure="naive")
    gpu = hitscan.build(v, f, structure="cuda.bvh2")
    expected, got = naive.intersect(o, d), gpu.intersect(o, d)
    np.testing.assert_array_equal(got.prim >= 0, expected.prim >= 0)
    hit = expected.prim >= 0
    np.testing.assert_allclose(got.t[hit], expected.t[hit], rtol=1e-4)
    np.testing.assert_array_equal(gpu.occluded(o, d), naive.occluded(o, d))
    p, q = o, o + d
    np.testing.assert_array_equal(gpu.visible(p, q), naive.visible(p, q))
