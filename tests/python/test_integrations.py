"""The drop-in adapters call by call against the libraries they stand in for: trimesh's own
ray intersectors (the pure-numpy one, and embreex's where installed) and Open3D's
RaycastingScene where open3d is installed, on random soups, a closed sphere and the bunny."""

from __future__ import annotations

import numpy as np
import pytest

import hitscan
from conftest import shared_scene

trimesh = pytest.importorskip("trimesh")
from hitscan.integrations.open3d import RaycastingScene  # noqa: E402
from hitscan.integrations.trimesh import RayMeshIntersector  # noqa: E402


def soup_mesh(seed=3, n=300):
    rng = np.random.default_rng(seed)
    centres = rng.random((n, 1, 3))
    v = (centres + (rng.random((n, 3, 3)) - 0.5) * 0.2).reshape(-1, 3)
    return trimesh.Trimesh(v, np.arange(3 * n).reshape(n, 3), process=False)


def rays_at(mesh, n, seed=4):
    """Rays from around the mesh's box towards random points inside it: most hit."""
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds
    centre, size = (lo + hi) / 2, (hi - lo).max()
    o = centre + rng.normal(size=(n, 3)) * size
    target = lo + rng.random((n, 3)) * (hi - lo)
    return o, target - o


def meshes():
    out = [("soup", soup_mesh()), ("sphere", trimesh.creation.icosphere(subdivisions=3))]
    return out


@pytest.fixture(params=["soup", "sphere", "bunny"])
def mesh(request):
    if request.param == "bunny":
        return trimesh.load(shared_scene("bunny.ply"), force="mesh")
    return dict(meshes())[request.param]


def close_mostly(a, b, tight, loose, share=0.99):
    """a and b within `loose` everywhere and within `tight` in `share` of the rows: Open3D
    computes in float32, hitscan's point queries in float64."""
    err = np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)).reshape(len(a), -1)
    assert err.max() <= loose, f"largest difference {err.max():.3g}"
    assert np.mean(err.max(axis=1) <= tight) >= share


def agree(a, b, share=0.999):
    """a and b equal in at least `share` of the entries (ties and edges may differ)."""
    assert a.shape == b.shape
    same = float(np.mean(a == b))
    assert same >= share, f"only {same:.4%} agree"


# ---- trimesh --------------------------------------------------------------------------

def trimesh_backends(mesh):
    yield "ray_triangle", trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
    if trimesh.ray.has_embree:
        yield "embree", trimesh.ray.ray_pyembree.RayMeshIntersector(mesh)


def affordable(mesh, name, n):
    """trimesh's pure-numpy intersector takes minutes for thousands of rays on the bunny."""
    return n if name != "ray_triangle" or len(mesh.faces) < 10000 else 300


def test_trimesh_first_and_any_hits(mesh):
    o, d = rays_at(mesh, 4000)
    ours = RayMeshIntersector(mesh)
    first = ours.intersects_first(o, d)
    assert first.dtype == np.int64 and (first >= 0).mean() > 0.3
    tri, ray = ours.intersects_id(o, d, multiple_hits=False)
    np.testing.assert_array_equal(tri, first[ray])
    for name, theirs in trimesh_backends(mesh):
        n = affordable(mesh, name, len(o))
        agree(first[:n], theirs.intersects_first(o[:n], d[:n]))
        agree(ours.intersects_any(o[:n], d[:n]), theirs.intersects_any(o[:n], d[:n]))


def test_trimesh_multiple_hits(mesh):
    o, d = rays_at(mesh, affordable(mesh, "ray_triangle", 2000))
    ours = RayMeshIntersector(mesh)
    tri, ray, loc = ours.intersects_id(o, d, multiple_hits=True, return_locations=True)
    pairs = set(zip(ray.tolist(), tri.tolist()))
    theirs = trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
    t_tri, t_ray, t_loc = theirs.intersects_id(o, d, multiple_hits=True, return_locations=True)
    t_pairs = set(zip(t_ray.tolist(), t_tri.tolist()))
    assert len(pairs ^ t_pairs) <= 0.002 * len(pairs)
    # Locations: the same points (each of ours on its triangle, theirs on its plane).
    order = np.lexsort((tri, ray))
    t_order = np.lexsort((t_tri, t_ray))
    if len(pairs ^ t_pairs) == 0:
        np.testing.assert_allclose(loc[order], t_loc[t_order], atol=1e-5 * mesh.scale)
    locations, index_ray, index_tri = ours.intersects_location(o, d)
    np.testing.assert_array_equal(index_ray, ray)
    np.testing.assert_array_equal(index_tri, tri)
    # max_hits keeps the nearest.
    tri2, ray2 = ours.intersects_id(o, d, max_hits=2)
    assert np.bincount(ray2, minlength=len(o)).max() <= 2
    assert set(zip(ray2.tolist(), tri2.tolist())) <= pairs


def test_trimesh_contains_and_drop_in():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    rng = np.random.default_rng(8)
    p = rng.uniform(-1.5, 1.5, (3000, 3))
    r = np.linalg.norm(p, axis=1)
    sure = np.abs(r - 1) > 0.02
    expected = sphere.contains(p)  # trimesh's own intersector
    sphere.ray = RayMeshIntersector(sphere)
    got = sphere.contains(p)         # trimesh asks our intersector
    np.testing.assert_array_equal(got[sure], expected[sure])
    np.testing.assert_array_equal(got[sure], r[sure] < 1)
    # The scene follows the mesh when it changes.
    o, d = np.array([[0.0, 0.0, 5.0]]), np.array([[0.0, 0.0, -1.0]])
    z0 = sphere.ray.intersects_location(o, d, multiple_hits=False)[0][0, 2]
    sphere.apply_translation([0, 0, 1])
    z1 = sphere.ray.intersects_location(o, d, multiple_hits=False)[0][0, 2]
    assert z1 == pytest.approx(z0 + 1, abs=1e-5)
    # A soup has no parity: the winding number answers.
    soup = RayMeshIntersector(soup_mesh())
    np.testing.assert_array_equal(soup.contains_points(p), soup.scene.contains(p, method="winding"))


# ---- Open3D ---------------------------------------------------------------------------

def o3d_scene(o3d, mesh):
    s = o3d.t.geometry.RaycastingScene()
    s.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                    o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    return s


def test_open3d_rays(mesh):
    o3d = pytest.importorskip("open3d")
    o, d = rays_at(mesh, 4000)
    rays = np.concatenate([o, d], axis=1).astype(np.float32)
    theirs = o3d_scene(o3d, mesh)
    ours = RaycastingScene()
    assert ours.add_triangles(mesh.vertices, mesh.faces) == 0
    a = ours.cast_rays(rays)
    b = {k: v.numpy() for k, v in theirs.cast_rays(o3d.core.Tensor(rays)).items()}
    agree(a["primitive_ids"], b["primitive_ids"])
    agree(a["geometry_ids"], b["geometry_ids"])
    same = a["primitive_ids"] == b["primitive_ids"]
    hit = same & (a["primitive_ids"] != ours.INVALID_ID)
    np.testing.assert_allclose(a["t_hit"][hit], b["t_hit"][hit], rtol=1e-5)
    close_mostly(a["primitive_uvs"][hit], b["primitive_uvs"][hit], 1e-4, 1e-2)
    np.testing.assert_allclose(a["primitive_normals"][hit], b["primitive_normals"][hit],
                               atol=1e-4)
    assert np.isinf(a["t_hit"][~hit & same]).all()
    agree(ours.count_intersections(rays),
          theirs.count_intersections(o3d.core.Tensor(rays)).numpy().astype(np.int32))
    la = ours.list_intersections(rays)
    lb = {k: v.numpy() for k, v in theirs.list_intersections(o3d.core.Tensor(rays)).items()}
    agree(np.diff(la["ray_splits"].astype(np.int64)), np.diff(lb["ray_splits"].astype(np.int64)))
    # Shaped batches keep their shape.
    assert ours.cast_rays(rays[:12].reshape(3, 4, 6))["t_hit"].shape == (3, 4)


def test_open3d_two_geometries():
    o3d = pytest.importorskip("open3d")
    first, second = soup_mesh(1, 100), soup_mesh(2, 150)
    second.apply_translation([2, 0, 0])
    ours, theirs = RaycastingScene(), o3d.t.geometry.RaycastingScene()
    for m in (first, second):
        ours.add_triangles(m.vertices, m.faces)
        theirs.add_triangles(o3d.core.Tensor(np.asarray(m.vertices, np.float32)),
                             o3d.core.Tensor(np.asarray(m.faces, np.uint32)))
    both = trimesh.util.concatenate([first, second])
    o, d = rays_at(both, 3000)
    rays = np.concatenate([o, d], axis=1).astype(np.float32)
    a = ours.cast_rays(rays)
    b = {k: v.numpy() for k, v in theirs.cast_rays(o3d.core.Tensor(rays)).items()}
    agree(a["geometry_ids"], b["geometry_ids"])
    agree(a["primitive_ids"], b["primitive_ids"])
    assert set(np.unique(a["geometry_ids"])) == {0, 1, ours.INVALID_ID}


def test_open3d_points(mesh):
    o3d = pytest.importorskip("open3d")
    rng = np.random.default_rng(6)
    lo, hi = mesh.bounds
    p = (lo + (rng.random((3000, 3)) * 1.4 - 0.2) * (hi - lo)).astype(np.float32)
    theirs = o3d_scene(o3d, mesh)
    ours = RaycastingScene()
    ours.add_triangles(mesh.vertices, mesh.faces)
    a = ours.compute_closest_points(p)
    b = {k: v.numpy() for k, v in theirs.compute_closest_points(o3d.core.Tensor(p)).items()}
    close_mostly(a["points"], b["points"], 1e-5 * mesh.scale, 1e-3 * mesh.scale)
    np.testing.assert_allclose(ours.compute_distance(p),
                               theirs.compute_distance(o3d.core.Tensor(p)).numpy(),
                               rtol=1e-4, atol=1e-6 * mesh.scale)
    if not ours.scene.topology()["closed"]:
        # Open3D's side comes from ray votes, ours from the winding number: the distances agree.
        np.testing.assert_allclose(np.abs(ours.compute_signed_distance(p)),
                                   ours.compute_distance(p), rtol=0, atol=0)
        return
    sd_a = ours.compute_signed_distance(p)
    sd_b = theirs.compute_signed_distance(o3d.core.Tensor(p), nsamples=5).numpy()
    sure = np.abs(sd_b) > 1e-3 * mesh.scale
    np.testing.assert_array_equal(np.sign(sd_a[sure]), np.sign(sd_b[sure]))
    np.testing.assert_allclose(np.abs(sd_a), np.abs(sd_b), rtol=1e-4, atol=1e-6 * mesh.scale)
    occ_b = theirs.compute_occupancy(o3d.core.Tensor(p), nsamples=5).numpy()
    np.testing.assert_array_equal(ours.compute_occupancy(p)[sure], occ_b[sure])


# ---- libigl ---------------------------------------------------------------------------

def test_winding_numbers_agree_with_libigl(mesh):
    """Against Barill et al.'s own fast winding numbers: two approximations of one sum, each
    within its error (< 1e-2) of the exact one."""
    igl = pytest.importorskip("igl")
    rng = np.random.default_rng(8)
    lo, hi = mesh.bounds
    p = lo + (rng.random((3000, 3)) * 1.4 - 0.2) * (hi - lo)
    scene = hitscan.build(mesh)
    ours = scene.winding_number(p)
    theirs = igl.fast_winding_number(np.asarray(mesh.vertices, np.float64),
                                     np.asarray(mesh.faces, np.int64), p)
    assert np.abs(ours - theirs).max() < 2e-2
    # Closed meshes: 1 inside, 0 outside, by both.
    if scene.topology()["closed"]:
        inside = np.abs(theirs - 1) < 0.1
        assert (np.abs(ours[inside] - 1) < 2e-2).all()
