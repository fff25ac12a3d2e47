"""bvh2.sbvh and bvh2.optimized from Python: against naive on slivers (where spatial splits
cut the most), alone and as the source of wide trees; their options and errors; the
NAME+SOURCE structure specs of stats and bench."""

from __future__ import annotations

import numpy as np
import pytest

import hitscan
from conftest import random_rays
from hitscan.bench.stats import collect, parse_structure
from test_api import assert_hits_match


@pytest.fixture(scope="module")
def slivers():
    """Long thin triangles in random orientations: large, overlapping boxes."""
    rng = np.random.default_rng(3)
    n = 800
    a = rng.uniform(0, 1, (n, 3))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    b = a + 0.6 * d
    c = a + 1e-3 * rng.normal(size=(n, 3))
    v = np.stack([a, b, c], axis=1).reshape(-1, 3).astype(np.float32)
    return hitscan.Mesh(v, np.arange(3 * n, dtype=np.int32).reshape(-1, 3))


@pytest.mark.parametrize("kwargs", [
    {"structure": "bvh2.sbvh"},
    {"structure": "bvh2.sbvh", "spatial_alpha": 0.0, "reference_budget": 4.0, "spatial_bins": 8},
    {"structure": "bvh2.optimized"},
    {"structure": "bvh2.optimized", "optimize_from": "bvh2.sbvh", "optimize_iterations": 3},
    {"structure": "bvh2.optimized", "optimize_from": "bvh2.median"},
    {"structure": "bvh8", "collapse_from": "bvh2.sbvh", "spatial_alpha": 0.0},
    {"structure": "bvh4", "collapse_from": "bvh2.optimized", "optimize_from": "bvh2.sbvh"},
])
def test_better_trees_match_naive(slivers, kwargs):
    o, d = random_rays(np.random.default_rng(9), 3000)
    naive = hitscan.build(slivers, structure="naive")
    scene = hitscan.build(slivers, **kwargs)
    assert_hits_match(naive.intersect(o, d), scene.intersect(o, d))
    np.testing.assert_array_equal(scene.occluded(o, d), naive.occluded(o, d))
    for k, v in kwargs.items():
        assert scene.options[k] == pytest.approx(v) if isinstance(v, float) else scene.options[k] == v


def test_spatial_splits_add_references_within_the_budget(slivers):
    binned = hitscan.build(slivers, structure="bvh2.binned").stats()
    for budget in (1.0, 1.2, 2.0):
        st = hitscan.build(slivers, structure="bvh2.sbvh", spatial_alpha=0.0,
                           reference_budget=budget).stats()
        assert 1.0 <= st["references_per_triangle"] <= budget
        if budget == 1.0:  # no room: the binned SAH tree, but for bvh2.binned's exact sweep
            # of nodes of up to 6 references, which the SBVH's object splits do not take (the
            # C++ test_spatial_split compares it with sweep_threshold = 0: the same tree)
            assert st["references_per_triangle"] == 1.0
            assert abs(st["sah_cost"] - binned["sah_cost"]) <= 0.01 * binned["sah_cost"]
        else:
            assert st["references_per_triangle"] > 1.0
            assert st["sah_cost"] < binned["sah_cost"]
            assert st["epo"] < binned["epo"]
    assert binned["references_per_triangle"] == 1.0


def test_optimisation_lowers_the_sah_of_a_median_tree(slivers):
    # Leaves of one triangle: with leaves of four the fixed leaves limit the gain (4% here).
    median = hitscan.build(slivers, structure="bvh2.median", max_leaf_size=1).stats()
    opt = hitscan.build(slivers, structure="bvh2.optimized", optimize_from="bvh2.median",
                        max_leaf_size=1).stats()
    assert opt["sah_cost"] < 0.9 * median["sah_cost"]
    assert opt["leaves"] == median["leaves"]  # leaves are kept, inner nodes rearranged


@pytest.mark.parametrize("kwargs, words", [
    ({"spatial_alpha": 1.5}, ["spatial_alpha = 1.5", "0 <= spatial_alpha <= 1"]),
    ({"spatial_alpha": float("nan")}, ["spatial_alpha = nan"]),
    ({"spatial_bins": 1}, ["spatial_bins = 1", "2 <= spatial_bins <= 4096"]),
    ({"reference_budget": 0.5}, ["reference_budget = 0.5", "1 <= reference_budget <= 16"]),
    ({"optimize_from": "bvh2.optimized"}, ["optimize_from = 'bvh2.optimized'", "bvh2.sbvh"]),
    ({"optimize_from": "bvh8"}, ["optimize_from = 'bvh8'"]),
    ({"optimize_seconds": -1.0}, ["optimize_seconds = -1"]),
    ({"optimize_iterations": -2}, ["optimize_iterations = -2"]),
    ({"spatial_bins": "many"}, ["spatial_bins = 'many'"]),
])
def test_bad_options_are_clear_errors(slivers, kwargs, words):
    with pytest.raises(hitscan.HitscanError) as err:
        hitscan.build(slivers, structure="bvh2.sbvh", **kwargs)
    for w in words:
        assert w in str(err.value)


def test_structure_specs():
    assert parse_structure("bvh8") == ("bvh8", {})
    assert parse_structure("bvh8+bvh2.sbvh") == ("bvh8", {"collapse_from": "bvh2.sbvh"})
    assert parse_structure("bvh4+bvh2.optimized+bvh2.median") == (
        "bvh4", {"collapse_from": "bvh2.optimized", "optimize_from": "bvh2.median"})
    assert parse_structure("bvh2.optimized+bvh2.sbvh") == (
        "bvh2.optimized", {"optimize_from": "bvh2.sbvh"})
    with pytest.raises(hitscan.HitscanError, match="bvh2.binned is not made from"):
        parse_structure("bvh2.binned+bvh2.sbvh")
    with pytest.raises(hitscan.HitscanError, match="'bvh2.fancy' is not registered"):
        parse_structure("bvh8+bvh2.fancy")


def test_stats_collects_specs(slivers):
    rows = collect(slivers, ["bvh8", "bvh8+bvh2.sbvh"])["structures"]
    assert [r["structure"] for r in rows] == ["bvh8", "bvh8+bvh2.sbvh"]
    assert rows[1]["options"]["collapse_from"] == "bvh2.sbvh"
    assert rows[0]["references_per_triangle"] == 1.0 < rows[1]["references_per_triangle"]
