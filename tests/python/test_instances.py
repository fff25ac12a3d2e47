"""build_instances: two-level scenes checked against naive on the flattened scene (every
instance's triangles mapped to the world and built as one mesh)."""

import pickle

import numpy as np
import pytest

import hitscan
from conftest import closed_cube, random_soup


def rotation(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def affine(rng, k, spread=3.0, mirror=False):
    out = np.zeros((k, 3, 4))
    for i in range(k):
        m = rotation(rng) * rng.uniform(0.5, 2.0, 3)
        if mirror and i % 3 == 0:
            m[:, 0] = -m[:, 0]
        out[i, :, :3] = m
        out[i, :, 3] = rng.uniform(-spread, spread, 3)
    return out


def aimed_rays(mesh, n, rng):
    """Origins around the box; half the rays aimed near random triangles' centres."""
    lo, hi = mesh.bounds
    pad = (hi - lo) * 0.25
    o = lo - pad + rng.random((n, 3)) * (hi - lo + 2 * pad)
    d = rng.normal(size=(n, 3))
    f = rng.integers(0, mesh.triangle_count, n // 2)
    centres = mesh.vertices[mesh.faces[f]].mean(axis=1)
    d[: n // 2] = centres + rng.normal(scale=0.02, size=(n // 2, 3)) - o[: n // 2]
    return o, d


@pytest.fixture
def placed(rng):
    soup = hitscan.build(*random_soup(rng, 200))
    cube = hitscan.build(*closed_cube(3), structure="bvh2.binned")
    transforms = affine(rng, 30, mirror=True)
    index = np.arange(30) % 2
    return hitscan.build_instances([soup, cube], transforms, index)


def check_against_flattened(scene, o, d, tmin=0.0, tmax=np.inf, exclude=None, flat_exclude=None):
    flat, offsets = scene.flatten()
    naive = hitscan.build(flat, structure="naive")
    got = scene.intersect(o, d, tmin, tmax, exclude=exclude)
    want = naive.intersect(o, d, tmin, tmax, exclude_prim=flat_exclude)
    flat_prim = np.where(got.hit, offsets[np.maximum(got.instance, 0)] + got.prim, -1)
    same = flat_prim == want.prim
    assert same.mean() > 0.995, f"only {same.mean():.4f} of the rays agree with naive"
    both = same & got.hit
    np.testing.assert_allclose(got.t[both], want.t[both], rtol=1e-4, atol=1e-5)
    # Every reported hit lies where the ray is at t, on its instance's triangle.
    gap = np.abs(got.points() - (o + got.t[:, None] * d))[got.hit]
    assert gap.max() < 1e-4 * (1 + np.abs(o).max())
    assert (got.instance[~got.hit] == -1).all() and np.isinf(got.t[~got.hit]).all()
    np.testing.assert_array_equal(scene.occluded(o, d, tmin, tmax, exclude=exclude)[same],
                                  want.hit[same])
    return got, want, same


def test_answers_as_naive_on_the_flattened_scene(placed, rng):
    flat, _ = placed.flatten()
    o, d = aimed_rays(flat, 3000, rng)
    got, want, same = check_against_flattened(placed, o, d)
    assert got.hit.mean() > 0.3
    tmin, tmax = rng.uniform(0, 0.3, len(o)), rng.uniform(0.5, 3, len(o))
    check_against_flattened(placed, o, d, tmin, tmax)


def test_world_normals_match_the_flattened_triangles(placed, rng):
    flat, offsets = placed.flatten()
    o, d = aimed_rays(flat, 2000, rng)
    got = placed.intersect(o, d)
    flat_prim = np.where(got.hit, offsets[np.maximum(got.instance, 0)] + got.prim, -1)
    from hitscan.surface import surface_normals
    want = surface_normals(flat, flat_prim, got.u, got.v)
    np.testing.assert_allclose(got.normals()[got.hit], want[got.hit], atol=1e-6)
    assert np.isnan(got.normals()[~got.hit]).all()


def test_exclusion_skips_one_triangle_of_one_instance(placed, rng):
    flat, offsets = placed.flatten()
    o, d = aimed_rays(flat, 2000, rng)
    first = placed.intersect(o, d)
    p = first.points()[first.hit]
    prim, inst = first.prim[first.hit], first.instance[first.hit]
    d2 = rng.normal(size=p.shape)
    got, want, same = check_against_flattened(placed, p, d2, exclude=(prim, inst),
                                              flat_exclude=offsets[inst] + prim)
    # Not excluded, rays leaving a surface often report it at once.
    none = placed.intersect(p, d2)
    assert ((none.instance == inst) & (none.prim == prim)).any()
    assert not ((got.instance == inst) & (got.prim == prim)).any()


def test_visible_agrees_with_the_flattened_scene(placed, rng):
    flat, _ = placed.flatten()
    lo, hi = flat.bounds
    p = lo + rng.random((2000, 3)) * (hi - lo)
    q = lo + rng.random((2000, 3)) * (hi - lo)
    seen = placed.visible(p, q)
    np.testing.assert_array_equal(seen, hitscan.build(flat).visible(p, q))
    assert 0.05 < seen.mean() < 0.95


def test_meshes_far_from_the_origin_keep_their_precision(rng):
    v, f = random_soup(rng, 100)
    far = hitscan.build(v + 1e6, f)
    assert far.mesh.shift.any()
    transforms = affine(rng, 5, spread=1.0)
    transforms[:, :, 3] -= np.einsum("nij,j->ni", transforms[:, :, :3], np.full(3, 1e6 + 0.5))
    scene = hitscan.build_instances(far, transforms)
    flat, _ = scene.flatten()
    o, d = aimed_rays(flat, 2000, rng)
    got, want, same = check_against_flattened(scene, o, d)
    assert got.hit.mean() > 0.3


def test_set_transforms_refits_the_top_level(placed, rng):
    flat, _ = placed.flatten()
    o, d = aimed_rays(flat, 1500, rng)
    moved = placed.transforms.copy()
    moved[:, :, 3] += rng.uniform(-0.5, 0.5, (len(moved), 3))
    report = placed.set_transforms(moved, rebuild="never")
    assert report["refitted"] and not report["rebuilt"]
    assert placed.stats()["top_refits"] == 1
    np.testing.assert_array_equal(placed.transforms, moved)
    check_against_flattened(placed, o, d)
    # Flown apart: auto rebuilds the degraded top level.
    spread = moved.copy()
    spread[:, :, 3] = rng.uniform(-500, 500, (len(moved), 3))
    report = placed.set_transforms(spread, max_sah_growth=1.2)
    assert report["rebuilt"] and report["refit_sah_growth"] > 1.2
    assert placed.set_transforms(spread, rebuild="always")["refitted"] is False
    # 4x4 matrices are taken too.
    four = np.zeros((len(moved), 4, 4))
    four[:, :3], four[:, 3, 3] = moved, 1.0
    placed.set_transforms(four)
    check_against_flattened(placed, o, d)


def test_bad_input_is_refused_and_changes_nothing(placed, rng):
    o, d = aimed_rays(placed.flatten()[0], 300, rng)
    before = placed.intersect(o, d)
    bad = placed.transforms.copy()
    bad[3, 1, 2] = np.nan
    for transforms, match in ((bad, "finite"), (np.zeros_like(bad), "singular"),
                              (bad[:4], "expected 30"), (np.zeros((30, 3, 3)), "shape")):
        with pytest.raises(hitscan.HitscanError, match=match):
            placed.set_transforms(transforms)
    four = np.zeros((30, 4, 4))
    four[:, :3], four[:, 3] = placed.transforms, (0, 0, 1, 1)
    with pytest.raises(hitscan.HitscanError, match="last row"):
        placed.set_transforms(four)
    with pytest.raises(hitscan.HitscanError, match="rebuild"):
        placed.set_transforms(placed.transforms, rebuild="sometimes")
    after = placed.intersect(o, d)
    np.testing.assert_array_equal(before.prim, after.prim)
    np.testing.assert_array_equal(before.instance, after.instance)
    # Rays are checked as Scene checks them; invalid="miss" reports them as misses.
    o2 = o.copy()
    o2[5] = np.nan
    with pytest.raises(hitscan.HitscanError, match="origins"):
        placed.intersect(o2, d)
    miss = placed.intersect(o2, d, invalid="miss")
    assert miss.instance[5] == -1 and list(miss.invalid) == [5]
    with pytest.raises(hitscan.HitscanError, match="instance"):
        placed.intersect(o, d, exclude=(np.zeros(len(o), int), np.full(len(o), 99)))
    with pytest.raises(hitscan.HitscanError, match="pair"):
        placed.intersect(o, d, exclude=np.zeros(len(o), int))


def test_build_instances_arguments(rng):
    v, f = random_soup(rng, 50)
    one = hitscan.build(v, f)
    eye = np.eye(4)[:3][None].repeat(3, axis=0)
    assert len(hitscan.build_instances(one, eye)) == 3  # one mesh: every instance places it
    three = hitscan.build_instances([hitscan.Mesh(v, f)] * 3, eye,
                                    structure="bvh2.binned")
    np.testing.assert_array_equal(three.mesh_index, [0, 1, 2])
    assert three.meshes[0].structure == "bvh2.binned"
    with pytest.raises(hitscan.HitscanError, match="mesh_index is needed"):
        hitscan.build_instances([one, one], eye)
    with pytest.raises(hitscan.HitscanError, match=r"mesh_index\[1\] = 2"):
        hitscan.build_instances([one, one], eye, [0, 2, 1])
    with pytest.raises(hitscan.HitscanError, match="shape"):
        hitscan.build_instances(one, eye, [0, 0])
    with pytest.raises(hitscan.HitscanError, match="expected a hitscan.Mesh"):
        hitscan.build_instances([42], eye[:1])
    empty = hitscan.build_instances(one, np.zeros((0, 3, 4)))
    h = empty.intersect(rng.normal(size=(10, 3)), rng.normal(size=(10, 3)))
    assert not h.hit.any() and (h.instance == -1).all()


def test_a_mesh_updated_under_its_instances_is_refused_until_set_transforms(rng):
    v, f = random_soup(rng, 80)
    mesh = hitscan.build(v, f)
    scene = hitscan.build_instances(mesh, affine(rng, 4))
    o, d = aimed_rays(scene.flatten()[0], 500, rng)
    mesh.update(v * 1.5)
    with pytest.raises(hitscan.HitscanError, match="set_transforms"):
        scene.intersect(o, d)
    scene.set_transforms(scene.transforms)
    check_against_flattened(scene, o, d)


def test_pickles_with_its_meshes(placed, rng):
    o, d = aimed_rays(placed.flatten()[0], 500, rng)
    copy = pickle.loads(pickle.dumps(placed))
    a, b = placed.intersect(o, d), copy.intersect(o, d)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.instance, b.instance)


def test_thousands_of_instances_store_one_mesh(rng):
    v, f = closed_cube(6)
    cube = hitscan.build(v, f)
    grid = np.stack(np.meshgrid(*[np.arange(16) * 3.0] * 3, indexing="ij"), -1).reshape(-1, 3)
    transforms = np.zeros((len(grid), 3, 4))
    transforms[:, :, :3] = np.eye(3)
    transforms[:, :, 3] = grid
    scene = hitscan.build_instances(cube, transforms)
    s = scene.stats()
    assert s["instances"] == 4096 and s["triangles"] == 4096 * cube.mesh.triangle_count
    assert s["memory_bytes"] < 4096 * cube.stats()["memory_bytes"] / 20
    h = scene.intersect(np.array([[-5.0, 3.0 * y, 21.0] for y in range(16)]),
                        np.tile([1.0, 0.0, 0.0], (16, 1)))
    np.testing.assert_array_equal(h.instance, 16 * np.arange(16) + 7)
    np.testing.assert_allclose(h.t, 4.0, atol=1e-5)


def test_the_instancing_benchmark_compares_with_the_flattened_scene():
    trimesh = pytest.importorskip("trimesh")
    from hitscan.bench.instances import format_instances, run_instances_bench
    sphere = trimesh.creation.icosphere(subdivisions=3)
    result = run_instances_bench(hitscan.Mesh(sphere.vertices, sphere.faces), counts=(1, 9),
                                 image=24, repeat=1, name="sphere")
    one, nine = result["rows"]
    assert nine["triangles"] == 9 * 1280 + 2
    assert nine["memory_bytes"] < nine["flat_memory_bytes"] / 4
    assert nine["flat_agreement"] > 0.99 and nine["hit_share"] > 0.99
    for row in result["rows"]:
        for kind in ("camera", "diffuse", "shadow"):
            assert row[f"{kind}_mrays"] > 0 and row[f"flat_{kind}_mrays"] > 0
    text = format_instances(result)
    assert "sphere (1,280 triangles)" in text and len(text.splitlines()) == 6
