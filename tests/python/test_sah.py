"""The SAH builders and the quality figures through the Python API: every structure against
naive under non-default build options and each preset, the presets, bad options, stats()
and the traversal counters."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hitscan
from conftest import closed_cube, random_rays, random_soup
from test_api import assert_hits_match

BVHS = [s for s in hitscan.structures() if s != "naive"]
SAH = ["bvh2.sweep", "bvh2.binned"]

OPTIONS = [
    {"bin_count": 2}, {"bin_count": 4}, {"bin_count": 64},
    {"max_leaf_size": 1}, {"max_leaf_size": 16}, {"min_leaf_size": 4},
    {"max_leaf_size": 16, "min_leaf_size": 16},
    {"traversal_cost": 0.0}, {"traversal_cost": 10.0}, {"intersection_cost": 0.25},
    *({"preset": p} for p in ("fast", "balanced", "best")),
]


def option_id(o):
    return ",".join(f"{k}={v}" for k, v in o.items())


@pytest.fixture(scope="module")
def soup():
    rng = np.random.default_rng(77)
    v, f = random_soup(rng, 400)
    o, d = random_rays(rng, 2000)
    naive = hitscan.build(v, f, structure="naive")
    return v, f, o, d, naive.intersect(o, d), naive.occluded(o, d)


@pytest.fixture(scope="module")
def bunny():
    return hitscan.load("bunny")


@pytest.fixture(scope="module")
def bunny_stats(bunny):
    return {s: hitscan.build(bunny, structure=s).stats() for s in hitscan.structures()}


@pytest.mark.parametrize("options", OPTIONS, ids=option_id)
@pytest.mark.parametrize("structure", hitscan.structures())
def test_options_agree_with_naive(soup, structure, options):
    v, f, o, d, ref, ref_blocked = soup
    scene = hitscan.build(v, f, structure=structure, **options)
    assert scene.structure == structure
    assert_hits_match(ref, scene.intersect(o, d))
    np.testing.assert_array_equal(ref_blocked, scene.occluded(o, d))
    s = scene.stats()
    for k in ("traversal_cost", "intersection_cost"):
        assert s[k] == options.get(k, 1.0)
    # BVH leaves obey max_leaf_size; space subdivisions only aim at it (a cell cannot always
    # be cut small: coincident triangles, the depth limit, the kd-tree's SAH termination).
    if structure.startswith("bvh") and "max_leaf_size" in options:
        assert len(s["leaf_size_histogram"]) <= options["max_leaf_size"] + 1


@pytest.mark.parametrize("preset", ["fast", "balanced", "best"])
def test_presets_on_a_closed_mesh(preset):
    v, f = closed_cube(8)
    rng = np.random.default_rng(3)
    o, d = random_rays(rng, 2000, -1.5, 1.5)
    ref = hitscan.build(v, f, structure="naive").intersect(o, d)
    scene = hitscan.build(v, f, preset=preset)
    assert scene.structure == hitscan.presets()[preset]["structure"]
    assert_hits_match(ref, scene.intersect(o, d))


def test_presets_content():
    p = hitscan.presets()
    assert list(p) == ["fast", "balanced", "best"]
    keys = {"structure", "max_leaf_size", "min_leaf_size", "bin_count", "traversal_cost",
            "intersection_cost", "spatial_alpha", "spatial_bins", "reference_budget",
            "optimize_from", "optimize_iterations", "optimize_seconds", "collapse_from",
            "kernel", "packets", "gpu_speculative", "gpu_sort_rays", "gpu_persistent"}
    for name, options in p.items():
        assert set(options) == keys, name
        assert options["structure"] in hitscan.structures()
        assert 1 <= options["min_leaf_size"] <= options["max_leaf_size"]
        assert 2 <= options["bin_count"] <= 4096
        assert options["traversal_cost"] >= 0 and options["intersection_cost"] > 0
    assert p["balanced"]["structure"] == p["best"]["structure"] == "bvh8"
    assert p["balanced"]["collapse_from"] == p["best"]["collapse_from"] == "bvh2.optimized"
    assert p["balanced"]["optimize_from"] == "bvh2.binned"
    assert p["best"]["optimize_from"] == "bvh2.sbvh"
    assert p["fast"]["collapse_from"] == "bvh2.binned"
    assert p["fast"]["bin_count"] <= p["balanced"]["bin_count"]
    assert p["fast"]["max_leaf_size"] >= p["balanced"]["max_leaf_size"]
    p["fast"]["bin_count"] = 999  # a copy: the presets themselves do not change
    assert hitscan.presets()["fast"]["bin_count"] != 999


def test_default_build_is_the_balanced_preset():
    scene = hitscan.build(np.eye(3), [[0, 1, 2]])
    balanced = hitscan.presets()["balanced"]
    assert scene.structure == balanced["structure"]
    s = scene.stats()
    assert s["traversal_cost"] == balanced["traversal_cost"]
    assert s["intersection_cost"] == balanced["intersection_cost"]


def test_explicit_options_override_the_preset():
    v, f = random_soup(np.random.default_rng(5), 300)
    s = hitscan.build(v, f, preset="best", structure="bvh2.binned", traversal_cost=2.5,
                      max_leaf_size=2)
    assert s.structure == "bvh2.binned"
    st = s.stats()
    assert st["traversal_cost"] == 2.5 and len(st["leaf_size_histogram"]) <= 3


BAD = [
    ({"bin_count": 0}, "bin_count"), ({"bin_count": 1}, "bin_count"),
    ({"bin_count": -1}, "bin_count"), ({"bin_count": 5000}, "bin_count"),
    ({"bin_count": "x"}, "bin_count"), ({"bin_count": 2.5}, "bin_count"),
    ({"bin_count": True}, "bin_count"),
    ({"max_leaf_size": 0}, "max_leaf_size"), ({"max_leaf_size": 70000}, "max_leaf_size"),
    ({"min_leaf_size": 0}, "min_leaf_size"), ({"min_leaf_size": 5}, "min_leaf_size"),
    ({"min_leaf_size": 9, "max_leaf_size": 8}, "min_leaf_size"),
    ({"traversal_cost": -1}, "traversal_cost"), ({"traversal_cost": math.nan}, "traversal_cost"),
    ({"traversal_cost": math.inf}, "traversal_cost"), ({"traversal_cost": "x"}, "traversal_cost"),
    ({"intersection_cost": 0}, "intersection_cost"),
    ({"intersection_cost": -1}, "intersection_cost"),
    ({"intersection_cost": math.nan}, "intersection_cost"),
    ({"preset": "x"}, "preset"), ({"preset": None}, "preset"),
    ({"structure": "bvh2.nope"}, "structure"),
]


BAD_CASES = [(o, n, s) for s in (None, "naive", "bvh2.median", "bvh2.binned") for o, n in BAD
             if s is None or "structure" not in o]


@pytest.mark.parametrize("options,name,structure", BAD_CASES,
                         ids=[f"{s}-{option_id(o)}" for o, _, s in BAD_CASES])
def test_bad_options(options, name, structure):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    good = hitscan.build(v, [[0, 1, 2]], structure=structure)
    kwargs = {"structure": structure, **options} if structure else dict(options)
    with pytest.raises(hitscan.HitscanError, match=rf"\b{name}\b") as info:
        hitscan.build(v, [[0, 1, 2]], **kwargs)
    assert isinstance(info.value, ValueError)
    value = next(iter(options.values()))
    if not isinstance(value, float) or math.isfinite(value):
        assert repr(value) in str(info.value) or str(value) in str(info.value)
    # The failed build leaves the other scene and the library usable.
    assert good.intersect([[0.2, 0.2, 1]], [[0, 0, -1]]).prim[0] == 0
    assert hitscan.build(v, [[0, 1, 2]]).occluded([[0.2, 0.2, 1]], [[0, 0, -1]])[0]


def test_stats_fields(bunny_stats, bunny):
    n = bunny.triangle_count
    for name, s in bunny_stats.items():
        assert s["structure"] == name and s["triangles"] == n
        assert s["bytes_per_triangle"] == pytest.approx(s["memory_bytes"] / n)
        assert (s["traversal_cost"], s["intersection_cost"]) == (1.0, 1.0)
        if name.startswith("dacrt"):  # no stored tree: nothing to cost or predict
            assert s["nodes"] == s["leaves"] == 0 and s["leaf_size_histogram"] == []
            assert s["sah_cost"] is None and s["epo"] is None
            assert s["predicted_nodes_per_ray"] is None is s["predicted_triangles_per_ray"]
            continue
        assert s["sah_cost"] > 0
        binary = name == "naive" or name.startswith("bvh2")  # EPO: binary trees only
        assert s["epo"] >= 0 if binary else s["epo"] is None
        assert s["predicted_triangles_per_ray"] > 0
        if name == "naive":
            assert s["nodes"] == s["leaves"] == 0 and s["leaf_size_histogram"] == []
            assert s["sah_cost"] == n and s["predicted_triangles_per_ray"] == n
            continue
        hist = s["leaf_size_histogram"]
        assert sum(hist) == s["leaves"]
        refs = sum(k * c for k, c in enumerate(hist))
        assert refs == pytest.approx(s["references_per_triangle"] * n, abs=0.5)
        assert 1 <= s["average_leaf_depth"] <= s["depth"]
        assert s["predicted_nodes_per_ray"] >= 1  # the root is always entered
        if not (binary or "width" in s):
            # Space subdivisions (kd-tree, octree): a triangle in every cell it meets, leaves
            # sized by their own rules (the kd-tree's SAH may leave empty cells).
            assert refs >= n - bunny.degenerate_count and s["nodes"] >= s["leaves"]
            continue
        # BVHs: every triangle once, or more often under spatial splits.
        assert refs == n if s["references_per_triangle"] == 1 else n < refs <= 2 * n
        assert hist[0] == 0 and len(hist) <= 5  # default max_leaf_size 4
        if binary:
            assert s["nodes"] == 2 * s["leaves"] - 1
        else:  # wide: at most width children per wide node, at least 2 but for the root
            width, inner = int(s["width"]), s["wide_nodes"]
            assert s["nodes"] == inner + s["leaves"]
            assert inner - 1 + s["leaves"] <= width * inner
            assert inner - 1 + s["leaves"] >= 2 * inner - 1
        # The SAH cost in terms of its parts: inner nodes at C_t, triangles at C_i.
        inner = s["predicted_nodes_per_ray"]  # leaves included, so an upper bound
        assert s["sah_cost"] <= inner * s["traversal_cost"] + s["predicted_triangles_per_ray"]
        assert s["sah_cost"] >= s["predicted_triangles_per_ray"] * s["intersection_cost"]


def test_sah_quality_on_the_bunny(bunny_stats):
    median, sweep, binned = (bunny_stats[s] for s in ("bvh2.median", "bvh2.sweep",
                                                      "bvh2.binned"))
    assert sweep["sah_cost"] <= median["sah_cost"]
    assert binned["sah_cost"] <= 1.05 * sweep["sah_cost"]
    assert binned["sah_cost"] <= median["sah_cost"]
    assert sweep["epo"] <= median["epo"]


def test_stats_cached_and_costs_scale(bunny):
    scene = hitscan.build(bunny, structure="bvh2.sweep", traversal_cost=0.0)
    a = scene.stats()
    assert scene.stats() == a
    assert a["traversal_cost"] == 0.0
    # With free traversal the cost is the triangle tests alone.
    assert a["sah_cost"] == pytest.approx(a["predicted_triangles_per_ray"], rel=1e-9)


def test_traversal_cost_gives_bigger_leaves(soup):
    v, f = soup[:2]
    for s in SAH:
        cheap = hitscan.build(v, f, structure=s, traversal_cost=0.1, max_leaf_size=16).stats()
        dear = hitscan.build(v, f, structure=s, traversal_cost=10, max_leaf_size=16).stats()
        assert dear["leaves"] < cheap["leaves"] and dear["depth"] <= cheap["depth"], s


@pytest.mark.parametrize("structure", hitscan.structures())
def test_counters(soup, structure):
    v, f, o, d, ref, ref_blocked = soup
    scene = hitscan.build(v, f, structure=structure)
    plain = scene.intersect(o, d)
    assert plain.counters is None
    counted = scene.intersect(o, d, stats=True)
    for field in ("t", "prim", "u", "v"):
        np.testing.assert_array_equal(getattr(plain, field), getattr(counted, field))
    c = counted.counters
    assert isinstance(c, hitscan.TraversalCounters)
    for arr in c.arrays():
        assert arr.dtype == np.uint32 and arr.shape == (len(o),)
    blocked, oc = scene.occluded(o, d, stats=True)
    np.testing.assert_array_equal(blocked, scene.occluded(o, d))
    np.testing.assert_array_equal(blocked, ref_blocked)
    # Any hit does a prefix of the closest-hit work; not so per ray for dacrt, where the
    # rays that stop change how the others' cells are split, nor for the wide BVHs, whose
    # occlusion queries visit children unsorted: there it tests fewer triangles in all.
    if structure.startswith(("dacrt", "bvh4", "bvh8")):
        assert oc.triangles_tested.sum() < c.triangles_tested.sum()
    else:
        for field in ("nodes_visited", "boxes_tested", "triangles_tested"):
            assert np.all(getattr(oc, field) <= getattr(c, field)), field
    m = c.mean()
    assert set(m) == {"nodes_visited", "boxes_tested", "triangles_tested"}
    assert m["triangles_tested"] == pytest.approx(c.triangles_tested.mean())
    if structure == "naive":
        assert np.all(c.triangles_tested == len(f)) and not c.nodes_visited.any()
        assert np.all(oc.triangles_tested[~blocked] == len(f))
    else:
        assert np.all(c.boxes_tested >= 1)  # the root box, at least
        assert np.all(c.nodes_visited <= c.boxes_tested)
        assert np.all(c.triangles_tested[counted.hit] >= 1)
        assert m["triangles_tested"] < len(f) / 4
    # Threads do not change the counts.
    one = scene.intersect(o, d, threads=1, stats=True).counters
    for a, b in zip(one.arrays(), c.arrays()):
        np.testing.assert_array_equal(a, b)


def test_counters_empty_batch():
    scene = hitscan.build(np.eye(3), [[0, 1, 2]])
    hits = scene.intersect(np.zeros((0, 3)), np.zeros((0, 3)), stats=True)
    assert len(hits.counters.nodes_visited) == 0
    assert hits.counters.mean() == {"nodes_visited": 0.0, "boxes_tested": 0.0,
                                    "triangles_tested": 0.0}


def test_concatenate_keeps_counters(soup):
    v, f, o, d = soup[:4]
    scene = hitscan.build(v, f)
    whole = scene.intersect(o, d, stats=True)
    parts = [scene.intersect(o[i:i + 700], d[i:i + 700], stats=True)
             for i in range(0, len(o), 700)]
    joined = hitscan.Hits.concatenate(parts)
    assert len(joined) == len(o)
    for field in ("t", "prim", "u", "v"):
        np.testing.assert_array_equal(getattr(whole, field), getattr(joined, field))
    for a, b in zip(whole.counters.arrays(), joined.counters.arrays()):
        np.testing.assert_array_equal(a, b)
    # Without counters on every part, the result has none.
    mixed = hitscan.Hits.concatenate([parts[0], scene.intersect(o[:5], d[:5])])
    assert mixed.counters is None and len(mixed) == len(parts[0]) + 5
