"""Scene description files: the bundled scenes, transforms and normals, rect light geometry,
bare meshes as scenes, TOML against JSON, and every error naming its file, key and value."""

from __future__ import annotations

import json
import math
import os
import tomllib

import numpy as np
import pytest

import hitscan
from hitscan.render.scene_file import (BUNDLED_SCENES, DEFAULT_MATERIAL, Material, PointLight, RectLight,
                                load_scene, parse_scene)

trimesh = pytest.importorskip("trimesh")


def face_normals(desc, first=0, count=None):
    """Unit cross(v1 - v0, v2 - v0) of triangles first .. first + count of the scene mesh."""
    f = desc.mesh.faces[first:None if count is None else first + count]
    v = np.asarray(desc.mesh.vertices, np.float64)[f]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def object_range(desc, name):
    (first, count), = [(f, c) for n, f, c in desc.objects if n == name]
    return first, count


def world_vertices(desc, name):
    first, count = object_range(desc, name)
    return np.asarray(desc.mesh.vertices, np.float64)[desc.mesh.faces[first:first + count]]


def write_mesh(path, vertices, faces):
    trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), process=False).export(path)
    return path


def sorted_rows(a):
    a = np.round(np.asarray(a, np.float64).reshape(-1, 3), 9)
    return a[np.lexsort(a.T[::-1])]


# ---------------------------------------------------------------- bundled scenes


def test_bundled_scenes_ship_inside_the_package():
    package = os.path.dirname(hitscan.__file__)
    assert set(BUNDLED_SCENES) == {"cornell", "showcase"}
    for path in BUNDLED_SCENES.values():
        assert os.path.isfile(path)
        assert os.path.commonpath([package, path]) == package


def test_cornell_box():
    desc = load_scene("cornell")
    walls = ["floor", "ceiling", "back wall", "left wall", "right wall"]
    assert [n for n, _, _ in desc.objects] == walls + ["short box", "tall box", "ceiling light"]
    assert [c for _, _, c in desc.objects] == [2] * 5 + [12, 12, 2]
    assert desc.mesh.triangle_count == sum(c for _, _, c in desc.objects) == len(desc.material_ids)
    # objects are contiguous, in order
    assert [f for _, f, _ in desc.objects] == list(np.cumsum([0] + [c for _, _, c in
                                                                   desc.objects])[:-1])
    names = [m.name for m in desc.materials]
    expected = {"floor": "white", "ceiling": "white", "back wall": "white", "left wall": "red",
                "right wall": "green", "short box": "white", "tall box": "white"}
    for obj, mat in expected.items():
        first, count = object_range(desc, obj)
        assert set(desc.material_ids[first:first + count]) == {names.index(mat)}
    # the walls face into the box
    centre = (desc.mesh.bounds[0] + desc.mesh.bounds[1]) / 2
    for wall in walls:
        first, count = object_range(desc, wall)
        v = world_vertices(desc, wall)
        inward = centre - v.mean(axis=1)
        assert np.all(np.sum(face_normals(desc, first, count) * inward, axis=1) > 0), wall
    # one rect light under the ceiling, emitting down, with its own emissive material
    light, = desc.lights
    assert isinstance(light, RectLight) and not light.two_sided
    np.testing.assert_allclose(light.normal, [0, -1, 0])
    np.testing.assert_allclose(light.radiance, 15 * np.array([1, 0.85, 0.6]))
    first, count = object_range(desc, "ceiling light")
    assert set(desc.material_ids[first:first + count]) == {light.material_id}
    lamp = desc.materials[light.material_id]
    assert lamp.kind == "emissive"
    np.testing.assert_array_equal(lamp.emission, light.radiance)
    np.testing.assert_allclose(face_normals(desc, first, count), [[0, -1, 0]] * 2, atol=1e-7)
    assert light.corner[1] < desc.mesh.bounds[1][1]
    cam = desc.camera
    assert (cam.eye, cam.target, cam.fov_y, cam.width, cam.height) == \
        ((278, 273, -800), (278, 273, 0), 39.3, 512, 512)
    assert desc.path == BUNDLED_SCENES["cornell"]


def test_showcase():
    desc = load_scene("showcase")
    bunny = hitscan.load("bunny")
    sphere = trimesh.creation.icosphere(subdivisions=4)
    counts = dict((n, c) for n, _, c in desc.objects)
    assert counts == {"bunny": bunny.triangle_count, "floor": 2, "backdrop": 2,
                      "mirror sphere": len(sphere.faces), "glass sphere": len(sphere.faces),
                      "area light": 2}
    kinds = {n: desc.materials[desc.material_ids[f]].kind for n, f, _ in desc.objects}
    assert kinds == {"bunny": "diffuse", "floor": "diffuse", "backdrop": "diffuse",
                     "mirror sphere": "mirror", "glass sphere": "glass", "area light": "emissive"}
    assert desc.materials[desc.material_ids[0]].smooth
    assert [type(light) for light in desc.lights] == [RectLight, PointLight]
    # the bunny stands on the floor (y = 0) and everything is in front of the camera
    feet = world_vertices(desc, "bunny")[..., 1].min()
    assert -0.01 < feet <= 0.0
    forward, _, _ = desc.camera.basis()
    for name in ("bunny", "mirror sphere", "glass sphere"):
        centre = world_vertices(desc, name).reshape(-1, 3).mean(axis=0)
        assert np.dot(centre - desc.camera.eye, forward) > 0, name
    # used vertices have unit normals
    used = np.unique(desc.mesh.faces)
    np.testing.assert_allclose(np.linalg.norm(desc.vertex_normals[used], axis=1), 1, atol=1e-9)


# ---------------------------------------------------------------- transforms and normals


TRIANGLE = [[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]


def one_object(tmp_path, transform: str) -> np.ndarray:
    write_mesh(tmp_path / "tri.ply", TRIANGLE, [[0, 1, 2]])
    desc = parse_scene(f'[[objects]]\nmesh = "tri.ply"\n{transform}\n', base_dir=tmp_path)
    return np.asarray(desc.mesh.vertices, np.float64)[desc.mesh.faces[0]]


def test_scale_then_rotate_then_translate(tmp_path):
    got = one_object(tmp_path, 'scale = [2, 3, 4]\nrotate = [{axis = [0, 0, 1], degrees = 90}]\n'
                               'translate = [10, 20, 30]')
    # scaled: (2,0,0), (0,3,0), (0,0,4); a quarter turn about z maps (x, y) to (-y, x)
    np.testing.assert_allclose(got, [[10, 22, 30], [7, 20, 30], [10, 20, 34]], atol=1e-12)


def test_rotations_apply_in_list_order(tmp_path):
    got = one_object(tmp_path, 'rotate = [{axis = [1, 0, 0], degrees = 90}, '
                               '{axis = [0, 0, 1], degrees = 90}]')
    # (0,1,0) -x-> (0,0,1) -z-> (0,0,1); (1,0,0) -x-> (1,0,0) -z-> (0,1,0)
    np.testing.assert_allclose(got[1], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(got[0], [0, 1, 0], atol=1e-12)
    reverse = one_object(tmp_path, 'rotate = [{axis = [0, 0, 1], degrees = 90}, '
                                   '{axis = [1, 0, 0], degrees = 90}]')
    np.testing.assert_allclose(reverse[1], [-1, 0, 0], atol=1e-12)


def test_uniform_scale_and_unnormalised_axis(tmp_path):
    got = one_object(tmp_path, 'scale = 0.5\nrotate = [{axis = [0, 0, 7], degrees = 180}]')
    np.testing.assert_allclose(got, -0.5 * np.array(TRIANGLE) * [1, 1, -1], atol=1e-12)


def test_matrix_equals_scale_rotate_translate(tmp_path):
    a = math.radians(30)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = rz @ np.diag([2.0, 1.0, 0.5])
    m[:3, 3] = [1, -2, 3]
    rows = ", ".join("[" + ", ".join(repr(float(x)) for x in r) + "]" for r in m)
    via_matrix = one_object(tmp_path, f"matrix = [{rows}]")
    via_trs = one_object(tmp_path, 'scale = [2, 1, 0.5]\nrotate = [{axis = [0, 0, 1], '
                                   'degrees = 30}]\ntranslate = [1, -2, 3]')
    np.testing.assert_allclose(via_matrix, via_trs, atol=1e-12)
    np.testing.assert_allclose(via_matrix, np.array(TRIANGLE) @ m[:3, :3].T + m[:3, 3],
                               atol=1e-12)


def test_normals_under_non_uniform_scale():
    desc = parse_scene('[[objects]]\nshape = "sphere"\ncenter = [0, 0, 0]\nradius = 1\n'
                       'subdivisions = 2\nscale = [2, 1, 0.5]\ntranslate = [1, 1, 1]\n')
    p = np.asarray(desc.mesh.vertices, np.float64) - 1
    # the ellipsoid (x/2)^2 + y^2 + (2z)^2 = 1 has normal along its gradient (x/4, y, 4z)
    grad = p * [1 / 4, 1, 4]
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    np.testing.assert_allclose(desc.vertex_normals, grad, atol=1e-6)
    # and the triangles still face outwards
    centres = p[desc.mesh.faces].mean(axis=1)
    assert np.all(np.sum(face_normals(desc) * centres, axis=1) > 0)


def test_mesh_normals_are_transformed(tmp_path):
    box = trimesh.creation.box(extents=(1, 1, 1))
    write_mesh(tmp_path / "box.ply", box.vertices, box.faces)
    desc = parse_scene('[[objects]]\nmesh = "box.ply"\nscale = [3, 1, 1]\n', base_dir=tmp_path)
    expected = box.vertex_normals * [1 / 3, 1, 1]
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(desc.vertex_normals, expected, atol=1e-6)


def test_mirroring_keeps_triangles_facing_outwards():
    desc = parse_scene('[[objects]]\nshape = "box"\nmin = [1, 2, 3]\nmax = [2, 4, 7]\n'
                       'scale = [-1, 1, 1]\n')
    v = np.asarray(desc.mesh.vertices, np.float64)
    centre = (desc.mesh.bounds[0] + desc.mesh.bounds[1]) / 2
    np.testing.assert_allclose(centre, [-1.5, 3, 5])
    outwards = v[desc.mesh.faces].mean(axis=1) - centre
    n = face_normals(desc)
    assert np.all(np.sum(n * outwards, axis=1) > 0)
    # flat vertex normals agree with the triangles they belong to
    np.testing.assert_allclose(desc.vertex_normals[desc.mesh.faces[:, 0]], n, atol=1e-7)


def test_shapes():
    desc = parse_scene('[[objects]]\nshape = "box"\nmin = [0, 0, 0]\nmax = [1, 2, 3]\n'
                       '[[objects]]\nshape = "quad"\ncorner = [0, 0, 5]\nedge_u = [0, 2, 0]\n'
                       'edge_v = [1, 0, 0]\n'
                       '[[objects]]\nshape = "sphere"\ncenter = [5, 0, 0]\nradius = 2\n'
                       'subdivisions = 1\n')
    assert [(n, c) for n, _, c in desc.objects] == [("box", 12), ("quad", 2), ("sphere", 80)]
    box = world_vertices(desc, "box").reshape(-1, 3)
    assert sorted_rows(np.unique(box, axis=0)).tolist() == \
        sorted_rows([[x, y, z] for x in (0, 1) for y in (0, 2) for z in (0, 3)]).tolist()
    first, count = object_range(desc, "box")
    outwards = world_vertices(desc, "box").mean(axis=1) - [0.5, 1, 1.5]
    assert np.all(np.sum(face_normals(desc, first, count) * outwards, axis=1) > 0)
    # quad: (c, c+u, c+u+v), (c, c+u+v, c+v), normal cross(u, v) = -z
    np.testing.assert_allclose(world_vertices(desc, "quad"),
                               [[[0, 0, 5], [0, 2, 5], [1, 2, 5]],
                                [[0, 0, 5], [1, 2, 5], [1, 0, 5]]])
    first, count = object_range(desc, "quad")
    np.testing.assert_allclose(face_normals(desc, first, count), [[0, 0, -1]] * 2)
    first, count = object_range(desc, "sphere")
    sphere_v = world_vertices(desc, "sphere").reshape(-1, 3)
    np.testing.assert_allclose(np.linalg.norm(sphere_v - [5, 0, 0], axis=1), 2, rtol=1e-6)
    used = np.unique(desc.mesh.faces[first:first + count])
    p = np.asarray(desc.mesh.vertices, np.float64)[used]
    np.testing.assert_allclose(desc.vertex_normals[used], (p - [5, 0, 0]) / 2, atol=1e-6)


# ---------------------------------------------------------------- lights and materials


def test_rect_light_triangles():
    text = ('[[lights]]\ntype = "rect"\ncorner = [1, 2, 3]\nedge_u = [0, 0, 2]\n'
            'edge_v = [3, 0, 0]\nintensity = 4\ncolor = [1, 0.5, 0.25]\n{extra}\n')
    one = parse_scene(text.format(extra=""))
    u, v = np.array([0, 0, 2.0]), np.array([3.0, 0, 0])
    n = np.cross(u, v) / np.linalg.norm(np.cross(u, v))
    assert one.mesh.triangle_count == 2
    np.testing.assert_allclose(face_normals(one), [n, n])
    np.testing.assert_allclose(one.vertex_normals, [n] * 4)
    light, = one.lights
    np.testing.assert_allclose(light.normal, n)
    assert light.area == pytest.approx(6)
    np.testing.assert_allclose(light.radiance, [4, 2, 1])
    corners = sorted_rows(np.asarray(one.mesh.vertices)[one.mesh.faces])
    assert sorted_rows(np.unique(corners, axis=0)).tolist() == sorted_rows(
        [[1, 2, 3], [1, 2, 5], [4, 2, 3], [4, 2, 5]]).tolist()
    assert one.objects == [("lights[0]", 0, 2)]
    assert one.materials[light.material_id].kind == "emissive"
    assert set(one.material_ids) == {light.material_id}

    two = parse_scene(text.format(extra="two_sided = true\nname = \"panel\""))
    assert two.mesh.triangle_count == 4 and two.lights[0].two_sided
    np.testing.assert_allclose(face_normals(two), [n, n, -n, -n])
    np.testing.assert_allclose(two.vertex_normals[two.mesh.faces[:, 0]], [n, n, -n, -n])
    assert two.objects == [("panel", 0, 4)]
    assert set(two.material_ids) == {two.lights[0].material_id}


def test_point_light_and_emissive_material():
    desc = parse_scene('[materials.lamp]\ntype = "emissive"\ncolor = [2, 1, 0]\nintensity = 3\n'
                       '[[objects]]\nshape = "quad"\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\n'
                       'edge_v = [0, 1, 0]\nmaterial = "lamp"\n'
                       '[[lights]]\ntype = "point"\nposition = [0, 5, 0]\nintensity = 7\n')
    lamp = desc.materials[desc.material_ids[0]]
    np.testing.assert_allclose(lamp.emission, [6, 3, 0])
    light, = desc.lights
    np.testing.assert_allclose(light.intensity, [7, 7, 7])
    np.testing.assert_allclose(light.position, [0, 5, 0])


def test_material_defaults_and_default_override():
    desc = parse_scene('[materials.m]\ntype = "mirror"\n[materials.g]\ntype = "glass"\n'
                       'ior = 1.33\n[materials.d]\ntype = "diffuse"\n'
                       '[[objects]]\nshape = "quad"\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\n'
                       'edge_v = [0, 1, 0]\n')
    m = {x.name: x for x in desc.materials}
    assert desc.materials[0] == DEFAULT_MATERIAL
    np.testing.assert_array_equal(DEFAULT_MATERIAL.color, [0.85, 0.80, 0.72])
    np.testing.assert_array_equal(m["m"].color, [1, 1, 1])
    np.testing.assert_array_equal(m["d"].color, [0.8, 0.8, 0.8])
    assert m["g"].ior == 1.33 and m["g"].kind == "glass"
    assert all(not np.any(x.emission) for x in desc.materials)
    assert set(desc.material_ids) == {0}
    redefined = parse_scene('[materials.default]\ntype = "mirror"\n[[objects]]\nshape = "quad"\n'
                            'corner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\n')
    assert redefined.materials[0].kind == "mirror" and len(redefined.materials) == 1


def test_material_records_compare_by_value():
    assert Material("a", "glass", ior=1.4) == Material("a", "glass", (1, 1, 1), 1.4)
    assert Material("a", "glass", ior=1.4) != Material("a", "glass", ior=1.5)
    assert len({Material("a", "mirror"), Material("a", "mirror")}) == 1
    with pytest.raises(hitscan.HitscanError, match="kind = 'gold'"):
        Material("a", "gold")
    with pytest.raises(hitscan.HitscanError, match="only emissive"):
        Material("a", "diffuse", emission=(1, 1, 1))


# ---------------------------------------------------------------- meshes as scenes


def test_bare_mesh_file_is_a_scene(tmp_path):
    box = trimesh.creation.box(extents=(1, 2, 3))
    path = write_mesh(tmp_path / "box.ply", box.vertices, box.faces)
    for source in (path, str(path), hitscan.load(path), box):
        desc = load_scene(source)
        assert desc.mesh.triangle_count == 12
        assert desc.materials == [DEFAULT_MATERIAL]
        assert desc.material_ids.dtype == np.int32 and not np.any(desc.material_ids)
        assert desc.lights == [] and desc.camera is None
        assert [c for _, _, c in desc.objects] == [12]
        np.testing.assert_allclose(desc.vertex_normals, box.vertex_normals, atol=1e-6)
    assert load_scene(path).objects[0][0] == "box"


def test_bunny_is_a_scene():
    desc = load_scene("bunny")
    bunny = hitscan.load("bunny")
    assert desc.mesh.triangle_count == bunny.triangle_count
    np.testing.assert_array_equal(desc.mesh.faces, bunny.faces)
    assert desc.objects == [("bunny", 0, bunny.triangle_count)]
    assert desc.lights == [] and desc.camera is None


# ---------------------------------------------------------------- JSON


def assert_same_scene(a, b):
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
    np.testing.assert_array_equal(a.material_ids, b.material_ids)
    np.testing.assert_array_equal(a.vertex_normals, b.vertex_normals)
    assert a.materials == b.materials and a.lights == b.lights
    assert a.camera == b.camera and a.objects == b.objects


@pytest.mark.parametrize("scene", ["cornell", "showcase"])
def test_json_equals_toml(tmp_path, scene):
    with open(BUNDLED_SCENES[scene], "rb") as fh:
        doc = tomllib.load(fh)
    from_toml = load_scene(scene)
    path = tmp_path / f"{scene}.json"
    path.write_text(json.dumps(doc, indent=2))
    assert_same_scene(load_scene(path), from_toml)
    assert_same_scene(parse_scene(json.dumps(doc), fmt="json"), from_toml)
    assert load_scene(path).path == str(path)


def test_mesh_paths_are_relative_to_the_scene_file(tmp_path):
    (tmp_path / "meshes").mkdir()
    write_mesh(tmp_path / "meshes" / "tri.ply", TRIANGLE, [[0, 1, 2]])
    (tmp_path / "s.toml").write_text('[[objects]]\nmesh = "meshes/tri.ply"\nname = "t"\n')
    cwd = os.getcwd()
    try:
        os.chdir(os.path.dirname(hitscan.__file__))
        desc = load_scene(tmp_path / "s.toml")
    finally:
        os.chdir(cwd)
    assert desc.objects == [("t", 0, 1)]


# ---------------------------------------------------------------- errors

QUAD = '[[objects]]\nshape = "quad"\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\n'
SPHERE = '[[objects]]\nshape = "sphere"\ncenter = [0, 0, 0]\nradius = 1\n'
RECT = ('[[lights]]\ntype = "rect"\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\n'
        'intensity = 1\n')
POINT = '[[lights]]\ntype = "point"\nposition = [0, 0, 0]\nintensity = 1\n'

ERRORS = [
    # (scene text, the message's key = value part, what it says)
    ('[materials.white]\ntype = "diffuse"\n[materials.red]\ntype = "diffuse"\n' + QUAD +
     'material = "gold"\n', 'objects[0].material = "gold"', "no such material; defined: "
     "default, white, red"),
    (QUAD + 'materal = "white"\n', 'objects[0]: unknown key "materal"',
     'did you mean "material"? expected one of name, mesh, shape, material'),
    (QUAD + 'smooth = true\n', 'objects[0]: unknown key "smooth"', "material property"),
    ('render = 1\n' + QUAD, 'unknown key "render"', "expected one of camera, materials, objects"),
    (QUAD + POINT.replace("intensity = 1", 'intensity = "high"'),
     'lights[0].intensity = "high"', "expected a number"),
    (QUAD + POINT.replace("intensity = 1", "intensity = -2"), "lights[0].intensity = -2",
     "expected a number >= 0"),
    (QUAD + POINT.replace("intensity = 1", "intensity = nan"), "lights[0].intensity = NaN",
     "expected a finite number"),
    (QUAD + POINT.replace("[0, 0, 0]", "[0, 1]"), "lights[0].position = [0, 1]",
     "expected 3 numbers, got 2"),
    (QUAD + POINT.replace("[0, 0, 0]", "[0, inf, 1]"), "lights[0].position = [0, Infinity, 1]",
     "expected finite numbers"),
    (QUAD + POINT.replace("[0, 0, 0]", '"up"'), 'lights[0].position = "up"',
     "expected a list of 3 numbers"),
    (QUAD + POINT.replace("position = [0, 0, 0]\n", ""), "lights[0]", 'missing key "position"'),
    (SPHERE.replace("radius = 1", "radius = -1"), "objects[0].radius = -1",
     "expected a number > 0"),
    (SPHERE + "subdivisions = 9\n", "objects[0].subdivisions = 9",
     "expected an integer from 0 to 7"),
    ('[materials.g]\ntype = "glass"\nior = 0\n' + QUAD, "materials.g.ior = 0",
     "expected a number > 0"),
    ('[materials.g]\ntype = "glass"\nior = -1.5\n' + QUAD, "materials.g.ior = -1.5",
     "expected a number > 0"),
    ('[materials.g]\ntype = "diffuse"\nior = 1.5\n' + QUAD, 'materials.g: unknown key "ior"',
     "expected one of type, color, smooth"),
    ('[materials.g]\ntype = "diffuse"\ncolor = [255, 0, 0]\n' + QUAD,
     "materials.g.color = [255, 0, 0]", "expected every component in [0, 1]"),
    ('[materials.g]\ntype = "gold"\n' + QUAD, 'materials.g.type = "gold"',
     "unknown material type; expected one of diffuse, mirror, glass, emissive"),
    ('[materials.g]\ncolor = [1, 1, 1]\n' + QUAD, "materials.g", 'missing key "type"'),
    ('[materials.g]\ntype = "emissive"\n' + QUAD, "materials.g", 'missing key "intensity"'),
    (QUAD.replace("edge_u = [1, 0, 0]", "edge_u = [0, 0, 0]"), "objects[0].edge_u = [0, 0, 0]",
     "expected a nonzero vector"),
    (QUAD.replace("edge_v = [0, 1, 0]", "edge_v = [2, 0, 0]"), "objects[0].edge_v = [2, 0, 0]",
     "parallel to edge_u"),
    (QUAD + RECT.replace("edge_v = [0, 1, 0]", "edge_v = [0, 0, 0]"),
     "lights[0].edge_v = [0, 0, 0]", "expected a nonzero vector"),
    (QUAD + "matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [1, 1, 0, 0], [0, 0, 0, 1]]\n",
     "objects[0].matrix", "singular"),
    (QUAD + "matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]\n", "objects[0].matrix =",
     "expected 4 rows of 4 numbers"),
    (QUAD + "matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]\n",
     "objects[0].matrix[3] = [0, 0, 1, 1]", "affine transforms only"),
    (QUAD + "matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\nscale = 2\n",
     "objects[0]", "both matrix and scale given"),
    (QUAD + "scale = [1, 0, 1]\n", "objects[0].scale = [1, 0, 1]", "expected nonzero factors"),
    (QUAD + "scale = 0\n", "objects[0].scale = 0", "expected nonzero factors"),
    (QUAD + 'rotate = [{axis = [0, 0, 0], degrees = 3}]\n', "objects[0].rotate[0].axis",
     "expected a nonzero vector"),
    (QUAD + 'rotate = {axis = [0, 0, 1], degrees = 3}\n', "objects[0].rotate",
     "expected a list of {axis, degrees} tables"),
    (QUAD + 'rotate = [{axis = [0, 0, 1]}]\n', "objects[0].rotate[0]", 'missing key "degrees"'),
    ('[[objects]]\nshape = "cone"\n', 'objects[0].shape = "cone"',
     "unknown shape; expected one of sphere, quad, box"),
    ('[[objects]]\nshape = "box"\nmin = [0, 0, 0]\nmax = [1, 0, 1]\n', "objects[0].max = [1, 0, 1]",
     "expected every component > min"),
    (QUAD + POINT.replace('"point"', '"spot"'), 'lights[0].type = "spot"',
     "unknown light type; expected one of point, rect"),
    (QUAD + RECT + "two_sided = 1\n", "lights[0].two_sided = 1", "expected true or false"),
    ('[[objects]]\nmesh = "bunny"\nshape = "sphere"\n', "objects[0]",
     "both mesh and shape given"),
    ('[[objects]]\nmaterial = "default"\n', "objects[0]", "neither mesh nor shape given"),
    ('[[objects]]\nmesh = "nowhere/none.ply"\n', 'objects[0].mesh = "nowhere/none.ply"',
     "no such file"),
    ('[camera]\neye = [0, 0, 0]\ntarget = [0, 0, 0]\n' + QUAD, "camera.target = [0, 0, 0]",
     "same point as eye"),
    ('[camera]\neye = [0, 0, 1]\ntarget = [0, 0, 0]\nfov = 180\n' + QUAD, "camera.fov = 180",
     "expected 0 < fov < 180"),
    ('[camera]\neye = [0, 0, 1]\ntarget = [0, 0, 0]\nsize = [640]\n' + QUAD,
     "camera.size = [640]", "expected [width, height]"),
    ('[camera]\neye = [0, 0, 1]\n' + QUAD, "camera", 'missing key "target"'),
    ('objects = {mesh = "bunny"}\n', 'objects = {"mesh": "bunny"}', "expected a list of tables"),
    ('[camera]\neye = [0, 0, 1]\ntarget = [0, 0, 0]\n' + POINT, "", "the scene has no triangles"),
    ("", "", "the scene has no triangles"),
]


@pytest.mark.parametrize("text, key, what", ERRORS, ids=[f"{i}:{e[2][:24]}" for i, e in
                                                          enumerate(ERRORS)])
def test_errors_name_file_key_and_value(tmp_path, text, key, what):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(hitscan.HitscanError) as err:
        load_scene(path)
    msg = str(err.value)
    assert isinstance(err.value, ValueError)
    assert msg.startswith("bad.toml: "), msg
    assert key in msg and what in msg, msg
    # the same mistake in JSON reads the same, less the TOML line
    with pytest.raises(hitscan.HitscanError) as err:
        parse_scene(json.dumps(tomllib.loads(text)), fmt="json", name="bad.json",
                    base_dir=tmp_path)
    assert str(err.value).startswith("bad.json: ")
    assert key in str(err.value) and what in str(err.value)


def test_semantic_errors_name_the_toml_line():
    text = ('[materials.white]\ntype = "diffuse"\n' + QUAD + QUAD + 'material = "gold"\n' + QUAD)
    lines = text.splitlines()
    gold = lines.index('material = "gold"') + 1
    with pytest.raises(hitscan.HitscanError, match=rf"^s.toml: line {gold}: objects\[1\]"
                                                   r'\.material = "gold"'):
        parse_scene(text, name="s.toml")
    typo = text.replace('material = "gold"', 'materal = "white"')
    with pytest.raises(hitscan.HitscanError, match=rf"^s.toml: line {gold}: objects\[1\]: "
                                                   'unknown key "materal"'):
        parse_scene(typo, name="s.toml")
    bad_color = text.replace('type = "diffuse"', 'type = "diffuse"\ncolor = [1, 2]')
    with pytest.raises(hitscan.HitscanError, match=r"^s.toml: line 3: materials\.white\.color"):
        parse_scene(bad_color, name="s.toml")
    # a missing key points at its table's header: the third [[objects]]
    fine = text.replace('"gold"', '"white"').splitlines()
    third = [i for i, line in enumerate(fine) if line == "[[objects]]"][2] + 1
    no_corner = "\n".join(fine[:third] + [x for x in fine[third:] if x != "corner = [0, 0, 0]"])
    with pytest.raises(hitscan.HitscanError, match=rf"^s.toml: line {third}: objects\[2\]: "
                                                   'missing key "corner"'):
        parse_scene(no_corner, name="s.toml")


@pytest.mark.parametrize("text, line, column", [
    ('[camera]\neye = [0, 0, 1\ntarget = [0, 0, 0]\n', 3, 1),
    ('[[objects]]\nmesh = "bunny"\nscale == 2\n', 3, 8),
    ('[[objects]]\nmesh = "bunny\n', 2, 14),
])
def test_toml_syntax_errors_name_line_and_column(tmp_path, text, line, column):
    with pytest.raises(tomllib.TOMLDecodeError, match=rf"line {line}, column {column}"):
        tomllib.loads(text)   # the positions below are tomllib's own
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(hitscan.HitscanError,
                       match=rf"^broken.toml: line {line}, column {column}: \S"):
        load_scene(path)


def test_json_syntax_errors_name_line_and_column(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n  "objects": [\n    {"mesh": "bunny",}\n  ]\n}\n')
    with pytest.raises(hitscan.HitscanError, match=r"^broken.json: line 3, column 22: "):
        load_scene(path)


def test_unreadable_mesh_file(tmp_path):
    (tmp_path / "junk.ply").write_bytes(b"ply\nformat nonsense\n\x00\x01")
    (tmp_path / "s.toml").write_text('[[objects]]\nmesh = "junk.ply"\n')
    with pytest.raises(hitscan.HitscanError,
                       match=r'^s.toml: line 2: objects\[0\].mesh = "junk.ply": cannot read'):
        load_scene(tmp_path / "s.toml")


def test_missing_scene_file_and_bad_sources(tmp_path):
    with pytest.raises(hitscan.HitscanError, match="no_such.toml"):
        load_scene(tmp_path / "no_such.toml")
    with pytest.raises(hitscan.HitscanError, match="no such file"):
        load_scene(tmp_path / "no_such.ply")
    with pytest.raises(hitscan.HitscanError, match="source is a int"):
        load_scene(3)
    with pytest.raises(hitscan.HitscanError, match=r"^s.json: the document = \[1, 2\]: "
                                                   "expected a table"):
        parse_scene("[1, 2]", fmt="json", name="s.json")
    with pytest.raises(hitscan.HitscanError, match="fmt = 'yaml'"):
        parse_scene("", fmt="yaml")


def test_the_documented_example_loads(tmp_path):
    doc = (os.path.join(os.path.dirname(__file__), "..", "..", "docs", "scene_format.md"))
    if not os.path.isfile(doc):
        pytest.skip("docs/scene_format.md not next to the tests")
    text = open(doc, encoding="utf-8").read()
    example = text.split("```toml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "meshes").mkdir()
    box = trimesh.creation.box(extents=(1, 1, 1))
    write_mesh(tmp_path / "meshes" / "statue.obj", box.vertices, box.faces)
    desc = parse_scene(example, base_dir=tmp_path, name="example.toml")
    assert [n for n, _, _ in desc.objects] == ["bunny", "statue", "floor", "sphere", "box",
                                               "tilted panel", "sky panel"]
    assert [type(x) for x in desc.lights] == [PointLight, RectLight]
    assert (desc.camera.width, desc.camera.height) == (640, 480)
