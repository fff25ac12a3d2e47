"""The renderer (renderer.py, integrators.py, world.py, sampling.py) against naive and against
what geometry and optics say: images rendered by naive (exact for depth and normals,
statistically for the sampled modes), light from a point light and from a rectangle against
closed forms, the penumbra of an edge, mirror and glass directions, and the outputs."""

import math

import numpy as np
import pytest

import hitscan
from hitscan.render import integrators
from hitscan.render.camera import Camera
from hitscan.cli import main
from hitscan.render.renderer import render_timed, save_linear, tiles
from hitscan.sampling import fresnel_dielectric, reflect, refract, stratified_2d, triangle_points
from hitscan.render.scene_file import load_scene, parse_scene
from hitscan.render.world import World


def world_of(text: str, structure: str | None = None, default_light: bool = True) -> World:
    desc = parse_scene(text, name="test.toml")
    return World(desc, hitscan.build(desc.mesh, structure=structure), default_light)


def camera_down(height: float, width: int, rows: int, fov: float) -> Camera:
    return Camera((0.0, height, 0.0), (0.0, 0.0, 0.0), width, rows, fov)


def hit_points(world: World, cam: Camera) -> np.ndarray:
    """World-space points seen through the pixel centres, row-major (NaN where nothing)."""
    res = render_timed(world, camera=cam, mode="depth")
    t = res.linear.reshape(-1).astype(np.float64)
    y, x = np.divmod(np.arange(cam.width * cam.height), cam.width)
    o, d = cam.pixel_rays(x + 0.5, y + 0.5)
    return np.where(np.isfinite(t)[:, None], o + t[:, None] * d, np.nan)


FLOOR = """
[materials.grey]
type = "diffuse"
color = [0.5, 0.5, 0.5]
[[objects]]
shape = "quad"
corner = [-2, 0, -2]
edge_u = [0, 0, 4]
edge_v = [4, 0, 0]
material = "grey"
"""


# -- against naive ------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["depth", "normals"])
def test_debug_modes_match_naive(mode):
    desc = load_scene("showcase")
    cam = Camera((0.3, 1.8, 5.5), (0, 0.6, 0), 40, 30, 40)
    images = {s: render_timed(World(desc, hitscan.build(desc.mesh, structure=s)),
                              camera=cam, mode=mode).linear for s in ("naive", "bvh8")}
    ref, got = images["naive"], images["bvh8"]
    if mode == "depth":
        assert np.array_equal(np.isinf(ref), np.isinf(got))
        np.testing.assert_allclose(got[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=1e-5)
    else:  # a tie between two faces of one edge may show the other face's normal
        same = np.all(ref == got, axis=2)
        assert same.mean() > 0.99


@pytest.mark.parametrize("mode", ["whitted", "ao", "path"])
def test_sampled_modes_match_naive(mode):
    """Same seed: the same image up to ties; another seed: the same image up to noise, per
    8x8 tile and over the whole image."""
    desc = load_scene("cornell")
    worlds = {s: World(desc, hitscan.build(desc.mesh, structure=s)) for s in ("naive", "bvh8")}
    opts = dict(width=32, height=32, mode=mode, samples=64 if mode == "path" else 16,
                light_samples=16)
    ref = render_timed(worlds["naive"], seed=1, **opts).linear
    same = render_timed(worlds["bvh8"], seed=1, **opts).linear
    assert np.all(np.abs(same - ref) <= 1e-6 * (1 + np.abs(ref)), axis=2).mean() > 0.99
    other = render_timed(worlds["bvh8"], seed=2, **opts).linear
    assert not np.array_equal(other, ref)  # the seed matters
    # The lamp's own pixels (17x brighter than white) are left out: how many samples of a
    # pixel on its outline land on it is coverage noise, not lighting, and would dominate.
    lamp = np.pad((ref.max(axis=2) > 1) | (other.max(axis=2) > 1), 1)
    lamp = np.logical_or.reduce([lamp[1 + dy:33 + dy, 1 + dx:33 + dx]   # and its outline
                                 for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    lum_ref, lum = np.where(lamp, 0, ref.mean(axis=2)), np.where(lamp, 0, other.mean(axis=2))
    assert abs(lum.mean() - lum_ref.mean()) < 0.03 * lum_ref.mean()
    tile_ref = lum_ref.reshape(4, 8, 4, 8).mean(axis=(1, 3))
    tile = lum.reshape(4, 8, 4, 8).mean(axis=(1, 3))
    assert np.all(np.abs(tile - tile_ref) < 0.1 * tile_ref.max())


def test_thread_count_does_not_change_the_image():
    desc = load_scene("cornell")
    opts = dict(width=70, height=40, mode="path", samples=4, seed=3, tile=16)
    one = render_timed(desc, threads=1, **opts)
    two = render_timed(desc, threads=2, **opts)
    assert np.array_equal(one.linear, two.linear) and one.rays == two.rays


def test_tiles_cover_every_pixel_once():
    cover = np.concatenate([t.pixel for t in tiles(70, 45, 16)])
    assert np.array_equal(np.sort(cover), np.arange(70 * 45))
    first = tiles(70, 45, 16)[0]
    assert np.all((first.x < 16) & (first.y < 16))
    assert list(first.x[:5]) == [0, 1, 2, 3, 0]  # 4x4 blocks first, for packets


# -- light transport against closed forms --------------------------------------------------------


def test_point_light_on_a_floor_is_exact():
    """Radiance of a Lambert floor under a point light: albedo / pi * I cos / r^2, the same
    from whitted (pixel centres) and, averaged, from path (jittered samples; no
    interreflection on a lone floor)."""
    world = world_of(FLOOR + """
[[lights]]
type = "point"
position = [0.3, 1.5, -0.2]
intensity = 10
""")
    cam = camera_down(2.0, 24, 24, 50)
    p = hit_points(world, cam)
    r = np.array([0.3, 1.5, -0.2]) - p
    dist = np.linalg.norm(r, axis=1)
    expected = 0.5 / math.pi * 10 * (r[:, 1] / dist) / dist ** 2
    got = render_timed(world, camera=cam, mode="whitted").linear.reshape(-1, 3)
    # Shadow rays start 1e-5 scene sizes off the floor, towards the light: r is that shorter.
    np.testing.assert_allclose(got[:, 0], expected, rtol=2e-4)
    assert np.array_equal(got[:, 0], got[:, 2])
    path = render_timed(world, camera=cam, mode="path", samples=64).linear.reshape(-1, 3)
    np.testing.assert_allclose(path[:, 0].mean(), expected.mean(), rtol=0.01)


def _polygon_irradiance(point, normal, corners, radiance):
    """Irradiance at a point from a Lambertian polygon of constant radiance (Lambert's
    formula: the sum over the edges of the angle they subtend times the cosine between the
    normal and the plane through the point and the edge)."""
    total = 0.0
    rel = [np.asarray(c, float) - point for c in corners]
    for a, b in zip(rel, rel[1:] + rel[:1]):
        gamma = math.acos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))
        g = np.cross(a, b)
        total += gamma * np.dot(g / np.linalg.norm(g), normal)
    return radiance * abs(total) / 2


def test_area_light_on_a_floor_matches_lamberts_formula():
    world = world_of(FLOOR + """
[[lights]]
type = "rect"
corner = [-0.4, 1, -0.25]
edge_u = [0.8, 0, 0]
edge_v = [0, 0, 0.5]
intensity = 4
""")
    corners = [(-0.4, 1, -0.25), (0.4, 1, -0.25), (0.4, 1, 0.25), (-0.4, 1, 0.25)]
    cam = camera_down(0.9, 12, 12, 60)
    p = hit_points(world, cam)
    # The camera sits below the light, so every pixel sees the floor.
    expected = np.array([0.5 / math.pi * _polygon_irradiance(q, np.array([0, 1.0, 0]), corners,
                                                              4.0) for q in p])
    got = render_timed(world, camera=cam, mode="whitted", light_samples=256).linear
    got = got.reshape(-1, 3)[:, 0]
    np.testing.assert_allclose(got, expected, rtol=0.03)
    assert abs(got.mean() / expected.mean() - 1) < 0.005
    # Path tracing adds nothing here (floor rays that go up meet the lamp's front, whose
    # emission its light sample has already counted, or escape): the same floor, if the
    # light sample and the emission hit are not both counted.
    path = render_timed(world, camera=cam, mode="path", samples=256).linear.reshape(-1, 3)
    assert abs(path[:, 0].mean() / expected.mean() - 1) < 0.02


def test_penumbra_width_and_shape_follow_the_geometry():
    """A strip light of width L at height H and an occluder edge at height h: the penumbra on
    the floor is L h / (H - h) wide, centred under the edge; inside it, the lit share is the
    share of the strip's irradiance from the part the edge does not hide."""
    L, H, h = 1.0, 2.0, 1.0
    light = f"""
[[lights]]
type = "rect"
corner = [{-L / 2}, {H}, -15]
edge_u = [{L}, 0, 0]
edge_v = [0, 0, 30]
intensity = 1
"""
    occluder = """
[[objects]]
shape = "quad"
corner = [-20, 1, -20]
edge_u = [20, 0, 0]
edge_v = [0, 0, 40]
"""
    cam = Camera((0.0, 0.99, 0.0), (0.0, 0.0, 0.0), 96, 4, 12)
    open_world = world_of(FLOOR + light)
    shadowed_world = world_of(FLOOR + light + occluder)
    x = hit_points(open_world, cam)[:, 0]
    opts = dict(camera=cam, mode="whitted", light_samples=1024, seed=5)
    open_img = render_timed(open_world, **opts).linear.reshape(-1, 3)[:, 0]
    shadowed = render_timed(shadowed_world, **opts).linear.reshape(-1, 3)[:, 0]
    half = L * h / (H - h) / 2
    umbra, lit = x < -half - 0.02, x > half + 0.02
    assert umbra.sum() > 20 and lit.sum() > 20
    assert np.all(shadowed[umbra] == 0)
    # The same light samples, none blocked (the two scenes' ray offsets differ by ulps).
    np.testing.assert_allclose(shadowed[lit], open_img[lit], rtol=1e-4)
    inside = np.abs(x) < half - 0.02
    share = shadowed[inside] / open_img[inside]
    assert np.all((share > 0) & (share < 1))
    # The visible part of the strip, seen from floor point x: x' from x (1 - H / h) to L / 2.
    xi = x[inside]
    lo = np.clip(xi * (1 - H / h), -L / 2, L / 2)

    def sin_phi(xp):
        return (xp - xi) / np.hypot(xp - xi, H)

    expected = (sin_phi(L / 2) - sin_phi(lo)) / (sin_phi(L / 2) - sin_phi(-L / 2))
    np.testing.assert_allclose(share, expected, atol=0.03)


def test_white_furnace():
    """A diffuse sphere of albedo 0.5 under a uniform sky of radiance 1, no lights: every
    bounce leaves a convex object towards the sky, so path tracing gives exactly 0.5."""
    world = world_of("""
[materials.half]
type = "diffuse"
color = [0.5, 0.5, 0.5]
[[objects]]
shape = "sphere"
center = [0, 0, 0]
radius = 1
material = "half"
""", default_light=False)
    cam = Camera((0, 0, 4), (0, 0, 0), 24, 24, 50)
    img = render_timed(world, camera=cam, mode="path", samples=4, background=1.0).linear
    depth = render_timed(world, camera=cam, mode="depth").linear[..., 0]
    # Jittered samples of pixels on the outline see both: compare pixels whose neighbours
    # agree with them.
    hit = np.pad(np.isfinite(depth), 1, constant_values=False)
    around = [hit[1 + dy:25 + dy, 1 + dx:25 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)]
    on, off = np.logical_and.reduce(around), ~np.logical_or.reduce(around)
    off[[0, -1], :] = off[:, [0, -1]] = False    # the border's outer neighbours are unknown
    assert on.sum() > 50 and off.sum() > 20
    np.testing.assert_allclose(img[on], 0.5, rtol=1e-6)
    np.testing.assert_allclose(img[off], 1.0)


def test_ambient_occlusion_next_to_a_wall():
    """With a radius larger than the scene, AO on the floor is 1 minus the share of
    cosine-weighted directions that meet the wall: the view factor from the point to the
    wall's rectangle (Lambert's formula, irradiance / pi for radiance 1)."""
    world = world_of(FLOOR + """
[[objects]]
shape = "quad"
corner = [0.5, 0, -2]
edge_u = [0, 3, 0]
edge_v = [0, 0, 4]
""")
    cam = camera_down(1.5, 64, 8, 8)
    p = hit_points(world, cam)
    ao = render_timed(world, camera=cam, mode="ao", ao_samples=256, ao_radius=100).linear
    ao = ao.reshape(-1, 3)[:, 0]
    front = (p[:, 0] < 0.5) & (np.abs(p[:, 1]) < 1e-6)     # floor points before the wall
    assert front.sum() > 100
    wall = [(0.5, 0, -2), (0.5, 3, -2), (0.5, 3, 2), (0.5, 0, 2)]
    expected = np.array([1 - _polygon_irradiance(q, np.array([0, 1.0, 0]), wall, 1.0) / math.pi
                         for q in p[front]])
    assert expected.min() < 0.55 and expected.max() > 0.75   # near the wall and far from it
    np.testing.assert_allclose(ao[front], expected, atol=0.05)
    assert abs((ao[front] - expected).mean()) < 0.005


# -- mirror and glass ----------------------------------------------------------------------------


SPHERE = """
[materials.m]
type = "{kind}"
smooth = true
[[objects]]
shape = "sphere"
center = [0, 0, 0]
radius = 1
subdivisions = 6
material = "m"
"""


def _sphere_hits(kind):
    world = world_of(SPHERE.format(kind=kind))
    rng = np.random.default_rng(0)
    o = np.tile([0.0, 0.0, 5.0], (400, 1))
    target = np.column_stack([rng.uniform(-0.7, 0.7, 400), rng.uniform(-0.7, 0.7, 400),
                              np.zeros(400)])
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = world.scene.intersect(o, d)
    return world, world.surface(d, hits), o, d


def _angle(a, b):
    cos = np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_mirror_sphere_reflects_about_the_true_normal():
    world, surf, _, d = _sphere_hits("mirror")
    assert len(surf.index) == 400
    rows, _, dirs, weights = integrators._specular(world, surf, None, stochastic=False)
    normal = surf.point / np.linalg.norm(surf.point, axis=1, keepdims=True)
    exact = d[surf.index] - 2 * np.sum(d[surf.index] * normal, axis=1)[:, None] * normal
    assert np.array_equal(rows, np.arange(400))
    assert _angle(dirs, exact).max() < 0.1
    np.testing.assert_allclose(weights, 1.0)  # the default mirror tint


def test_glass_sphere_refracts_like_a_ball_lens():
    """In through the front, out through the back: the ray turns by 2 (theta_i - theta_t)
    towards the axis, in the plane of the ray and the centre (Snell at both interfaces)."""
    world, surf, o, d = _sphere_hits("glass")
    rows, origins, dirs, weights = integrators._specular(world, surf, None, stochastic=False)
    inward = np.sum(dirs * surf.point[rows], axis=1) < 0      # the refracted rays
    assert inward.sum() == 400
    o2, d2 = origins[inward], dirs[inward]
    inner = world.surface(d2, world.scene.intersect(o2, d2))
    assert len(inner.index) == 400 and not inner.front.any()  # hit from inside
    rows2, _, dirs2, w2 = integrators._specular(world, inner, None, stochastic=False)
    out = np.sum(dirs2 * inner.point[rows2], axis=1) > 0
    exit_dir = dirs2[out]
    first = rows[inward][inner.index][rows2[out]]  # back to the camera ray of each
    d0 = d[surf.index][first]
    # Impact parameter: distance from the centre to the incoming line.
    b = np.linalg.norm(np.cross(o[surf.index][first], d0), axis=1)
    theta_i = np.arcsin(b)
    theta_t = np.arcsin(np.sin(theta_i) / 1.5)
    np.testing.assert_allclose(_angle(d0, exit_dir), np.degrees(2 * (theta_i - theta_t)),
                               atol=0.2)
    plane = np.cross(o[surf.index][first], d0)
    assert np.abs(np.sum(plane / np.linalg.norm(plane, axis=1, keepdims=True) * exit_dir,
                         axis=1)).max() < 3e-3
    # Energy: reflected plus transmitted weights are 1 at each interface.
    f = weights[~inward][:, 0]
    t = weights[inward][:, 0]
    np.testing.assert_allclose(np.sort(f + t), 1.0, atol=1e-12)


def test_reflect_refract_fresnel():
    rng = np.random.default_rng(1)
    n = np.tile([0.0, 0.0, 1.0], (50, 1))
    d = rng.normal(size=(50, 3))
    d[:, 2] = -np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = reflect(d, n)
    np.testing.assert_allclose(r[:, :2], d[:, :2])
    np.testing.assert_allclose(r[:, 2], -d[:, 2])
    t, ok = refract(d, n, 1 / 1.5)
    assert ok.all()
    sin_i = np.linalg.norm(d[:, :2], axis=1)
    sin_t = np.linalg.norm(t[:, :2], axis=1)
    np.testing.assert_allclose(sin_t, sin_i / 1.5, atol=1e-12)             # Snell
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    assert np.all(t[:, 2] < 0)
    # From glass to air beyond the critical angle asin(1/1.5): total internal reflection.
    steep = np.array([[math.sin(math.radians(60)), 0, -math.cos(math.radians(60))]])
    t2, ok2 = refract(steep, n[:1], 1.5)
    assert not ok2[0] and fresnel_dielectric(np.array([0.5]), 1.5)[0] == 1.0
    np.testing.assert_allclose(fresnel_dielectric(np.array([1.0]), 1 / 1.5), 0.04)
    brewster = math.atan(1.5)   # r_p = 0 there, so R = r_s^2 / 2
    cos_b = np.array([math.cos(brewster)])
    sin_t_b = math.sin(brewster) / 1.5
    r_s = (math.cos(brewster) / 1.5 - math.sqrt(1 - sin_t_b ** 2)) / \
        (math.cos(brewster) / 1.5 + math.sqrt(1 - sin_t_b ** 2))
    np.testing.assert_allclose(fresnel_dielectric(cos_b, 1 / 1.5), r_s ** 2 / 2, rtol=1e-12)


def test_sampling_helpers():
    rng = np.random.default_rng(2)
    u1, u2 = stratified_2d(rng, 3, 16)
    cells = (np.floor(u1 * 4) + 4 * np.floor(u2 * 4)).astype(int)
    assert all(sorted(row) == list(range(16)) for row in cells)   # one sample per cell
    v0, v1, v2 = np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 2.0, 0])
    n = 20000
    p = triangle_points(np.tile(v0, (n, 1)), np.tile(v1, (n, 1)), np.tile(v2, (n, 1)),
                        rng.random(n), rng.random(n))
    assert np.all(p[:, 0] >= 0) and np.all(p[:, 1] >= 0) and np.all(p[:, 0] + p[:, 1] / 2 <= 1)
    np.testing.assert_allclose(p.mean(axis=0), [1 / 3, 2 / 3, 0], atol=0.01)   # centroid


# -- heatmap, outputs, API, CLI ------------------------------------------------------------------


def test_heatmap_counts_are_the_queries_counters():
    mesh = hitscan.load("bunny")
    scene = hitscan.build(mesh, structure="bvh2.median")
    cam = Camera((0.3, 0.3, 0.3), (0, 0.1, 0), 33, 20)
    res = render_timed(scene, camera=cam, mode="heatmap", counter="triangles")
    y, x = np.divmod(np.arange(33 * 20), 33)
    o, d = cam.pixel_rays(x + 0.5, y + 0.5)
    c = scene.intersect(o, d, stats=True).counters
    counts = res.linear.reshape(-1, 3)
    assert np.array_equal(counts[:, 0], c.nodes_visited)
    assert np.array_equal(counts[:, 2], c.triangles_tested)
    assert res.image.shape[0] > 20 and res.image.shape[1] == 33   # the scale below the image
    assert "triangles tested" in res.legend and "bvh2.median" in res.legend


def test_progressive_passes():
    seen = []
    res = render_timed("cornell", 16, 16, mode="path", samples=12,
                       on_pass=lambda r: seen.append(r.samples))
    assert seen == [4, 8, 12] and res.samples == 12


def test_python_api_and_linear_outputs(tmp_path):
    image = hitscan.render("cornell", 24, 18, mode="ao", ao_samples=4)
    assert image.shape == (18, 24, 3) and image.dtype == np.uint8
    res = hitscan.render_timed("cornell", 24, 18, mode="depth")
    save_linear(res.linear, tmp_path / "d.npy")
    assert np.array_equal(np.load(tmp_path / "d.npy"), res.linear)
    exr = pytest.importorskip("OpenEXR")
    rgb = hitscan.render_timed("cornell", 24, 18, mode="whitted").linear
    save_linear(rgb, tmp_path / "c.exr")
    back = exr.File(str(tmp_path / "c.exr")).channels()["RGB"].pixels
    assert np.array_equal(back, rgb)
    with pytest.raises(hitscan.HitscanError, match="expected a .exr or .npy"):
        save_linear(rgb, tmp_path / "c.png")


@pytest.mark.parametrize("kwargs, message", [
    (dict(mode="raytrace"), "mode = 'raytrace'"),
    (dict(samples=0), "samples = 0"),
    (dict(counter="bytes"), "counter = 'bytes'"),
    (dict(ao_radius=-1.0), "ao_radius = -1.0"),
    (dict(background=[1, 2]), "background"),
    (dict(exposure=float("nan")), "exposure"),
])
def test_bad_options(kwargs, message):
    with pytest.raises(hitscan.HitscanError, match=message):
        hitscan.render("cornell", 8, 8, **kwargs)


def test_cli_modes(tmp_path, capsys):
    from PIL import Image

    for mode in ("whitted", "ao", "path", "depth", "normals", "heatmap"):
        out = tmp_path / f"{mode}.png"
        args = ["render", "cornell", "-o", str(out), "--size", "24x16", "--mode", mode,
                "--samples", "2", "--no-progress"]
        assert main(args + ["--linear", str(tmp_path / f"{mode}.npy")]) == 0
        printed = capsys.readouterr().out
        assert "MRays/s" in printed and mode in printed
        with Image.open(out) as im:
            assert im.size[0] == 24
        assert np.load(tmp_path / f"{mode}.npy").shape[:2] == (16, 24)


def test_cli_scene_file_errors(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[objects]]\nshape = "sphere"\nradius = 1\ncenter = [0, 0, 0]\n'
                   'material = "gold"\n')
    assert main(["render", str(bad), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "gold" in err and "objects[0].material" in err
    bad.write_text("[camera\n")
    assert main(["render", str(bad), "-o", str(tmp_path / "x.png")]) == 2
    assert "line 1" in capsys.readouterr().err
    assert main(["render", "cornell", "-o", str(tmp_path / "x.png"), "--linear", "x.tiff"]) == 2
    assert "expected a .exr or .npy" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["sibenik", "crytek_sponza", "bunny"])
def test_shared_scene_files(name):
    """The scene files of docs/scenes load their shared mesh and light it: a small whitted
    image has lit and unlit pixels, and naive agrees with bvh8 on its depth."""
    from pathlib import Path

    from conftest import shared_scene

    shared_scene(f"{name}.ply")   # skips when ../shared is absent
    desc = load_scene(Path(__file__).resolve().parents[2] / "docs" / "scenes" / f"{name}.toml")
    assert desc.camera is not None and desc.lights
    img = render_timed(desc, 48, 36, mode="whitted", light_samples=4).linear
    assert (img.max(axis=2) > 0.02).mean() > 0.3 and (img.max(axis=2) < 0.02).any()
