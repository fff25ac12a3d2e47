"""Scene.save / hitscan.open / pickling: the loaded scene answers as the saved one; bad files
are refused with their reason."""

import json
import pickle

import numpy as np
import pytest

import hitscan

trimesh = pytest.importorskip("trimesh")


def soup(n=400, seed=3):
    rng = np.random.default_rng(seed)
    v = (rng.random((n, 1, 3)) + (rng.random((n, 3, 3)) - 0.5) * 0.1).reshape(-1, 3)
    return v, np.arange(3 * n).reshape(n, 3)


def rays(n=500, seed=1):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    return rng.random((n, 3)), d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.mark.parametrize("structure", hitscan.structures())
def test_saved_scenes_answer_as_before(tmp_path, structure):
    v, f = soup()
    scene = hitscan.build(v, f, structure=structure, max_leaf_size=6)
    path = tmp_path / "scene.hsc"
    scene.save(path)
    loaded = hitscan.open(path)
    o, d = rays()
    a, b = scene.intersect(o, d), loaded.intersect(o, d)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.prim, b.prim)
    assert loaded.structure == structure
    assert loaded.options == scene.options
    np.testing.assert_array_equal(loaded.mesh.vertices, scene.mesh.vertices.astype(np.float32))
    np.testing.assert_array_equal(loaded.mesh.faces, scene.mesh.faces)
    assert loaded.stats()["nodes"] == scene.stats()["nodes"]
    again = pickle.loads(pickle.dumps(scene))
    np.testing.assert_array_equal(again.intersect(o, d).t, a.t)


def test_pickled_scenes_reach_worker_processes():
    from concurrent.futures import ProcessPoolExecutor
    v, f = soup()
    scene = hitscan.build(v, f)
    o, d = rays()
    with ProcessPoolExecutor(max_workers=1) as pool:
        t = pool.submit(_closest_t, scene, o, d).result()
    np.testing.assert_array_equal(t, scene.intersect(o, d).t)


def _closest_t(scene, o, d):
    return scene.intersect(o, d).t


def test_far_meshes_and_updates_survive(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2)
    v = np.asarray(sphere.vertices) + [5e5, -3e5, 2e5]
    scene = hitscan.build(v, sphere.faces)
    scene.update(v + [0.25, 0, 0], rebuild="never")
    loaded = hitscan.Scene.from_bytes(scene.to_bytes())
    np.testing.assert_array_equal(loaded.mesh.shift, scene.mesh.shift)
    assert loaded.stats()["refits"] == 1
    o = np.array([[5e5 + 0.25, -3e5, 2e5]])
    np.testing.assert_array_equal(loaded.intersect(o, [[1.0, 0, 0]]).points(),
                                  scene.intersect(o, [[1.0, 0, 0]]).points())
    # Opened for the mesh it was saved for, it loads; for another, it is refused.
    path = tmp_path / "far.hsc"
    base = hitscan.build(v, sphere.faces)
    base.save(path)
    hitscan.open(path, (v, sphere.faces))
    with pytest.raises(hitscan.HitscanError, match="another mesh"):
        hitscan.open(path, (v + 1.0, sphere.faces))


def test_bad_files_are_refused_with_their_reason(tmp_path):
    v, f = soup(200)
    good = hitscan.build(v, f).to_bytes()
    cases = {"empty": b"", "text": b"solid ascii\n" * 10, "truncated": good[:len(good) // 2],
             "extended": good + b"\0", "flipped": good[:-40] + bytes([good[-40] ^ 1]) + good[-39:]}
    reasons = {"empty": "not a saved hitscan scene", "text": "not a saved hitscan scene",
               "truncated": "truncated", "extended": "extended", "flipped": "checksum"}
    for name, data in cases.items():
        path = tmp_path / f"{name}.hsc"
        path.write_bytes(data)
        with pytest.raises(hitscan.HitscanError, match=reasons[name]):
            hitscan.open(path)
        with pytest.raises(hitscan.HitscanError, match=reasons[name]):
            hitscan.Scene.from_bytes(data)
    with pytest.raises(hitscan.HitscanError, match="cannot open"):
        hitscan.open(tmp_path / "missing.hsc")
    with pytest.raises(hitscan.HitscanError, match="cannot write"):
        hitscan.build(v, f).save(tmp_path / "no-such-dir" / "x.hsc")
    with pytest.raises(hitscan.HitscanError, match="expected bytes"):
        hitscan.Scene.from_bytes("not bytes")
    # A failed save leaves the earlier file whole.
    path = tmp_path / "kept.hsc"
    path.write_bytes(good)
    (tmp_path / "kept.hsc.tmp").mkdir()  # the temporary file cannot be written
    with pytest.raises(hitscan.HitscanError):
        hitscan.build(v, f).save(path)
    assert path.read_bytes() == good


def test_the_build_command_saves_what_open_reads(tmp_path):
    from hitscan.cli import main
    ply = tmp_path / "sphere.ply"
    trimesh.creation.icosphere(subdivisions=2).export(ply)
    out = tmp_path / "sphere.hsc"
    assert main(["build", str(ply), "-o", str(out), "--structure", "bvh2.binned",
                 "--max-leaf-size", "6"]) == 0
    scene = hitscan.open(out)
    assert scene.structure == "bvh2.binned" and scene.options["max_leaf_size"] == 6
    assert scene.mesh.triangle_count == 320
    assert main(["build", str(ply), "-o", str(out), "--structure", "nope"]) == 2
    assert main(["build", str(tmp_path / "missing.ply"), "-o", str(out)]) == 2


def test_stats_bench_render_and_info_take_a_saved_scene(tmp_path, capsys):
    from hitscan.cli import main
    ply = tmp_path / "sphere.ply"
    trimesh.creation.icosphere(subdivisions=3).export(ply)
    out = tmp_path / "sphere.hsc"
    assert main(["build", str(ply), "-o", str(out), "--structure", "bvh2.sweep"]) == 0
    capsys.readouterr()
    # stats and bench measure the saved tree as it was built, without building it again.
    assert main(["stats", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "bvh2.sweep (saved)" in text and "1,280 triangles" in text
    assert "bvh8" not in text  # nothing else unless asked for
    assert main(["stats", str(out), "--structures", "bvh8", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "bvh2.sweep (saved)" in text and "bvh8 " in text
    js = tmp_path / "bench.json"
    assert main(["bench", str(out), "--size", "32x24", "--repeat", "1", "--threads", "1",
                 "--kinds", "primary,shadow", "--json", str(js), "--no-progress"]) == 0
    result = json.loads(js.read_text())
    assert [r["structure"] for r in result["results"]] == ["bvh2.sweep (saved)"]
    assert result["agreement"]["bvh2.sweep (saved)"]["primary"]["prim"] == 1.0
    capsys.readouterr()
    # render opens it (the saved structure), or builds another one asked for.
    png = tmp_path / "r.png"
    assert main(["render", str(out), "-o", str(png), "--size", "40x30", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "bvh2.sweep" in text and "opened" in text and png.is_file()
    assert main(["render", str(out), "-o", str(png), "--size", "40x30", "--structure", "bvh4",
                 "--no-progress"]) == 0
    assert "bvh4" in capsys.readouterr().out
    assert main(["info", str(out)]) == 0
    assert "1,280" in capsys.readouterr().out
    # A corrupted saved file is refused with the reason, as hitscan.open refuses it.
    bad = tmp_path / "bad.hsc"
    bad.write_bytes(out.read_bytes()[:200])
    assert main(["stats", str(bad), "--no-progress"]) == 2
    assert "truncated" in capsys.readouterr().err


def test_meshes_pickle_with_their_normals_and_shift():
    rng = np.random.default_rng(3)
    v = rng.random((30, 3)) + 1e6  # far from the origin: a shift
    normals = rng.normal(size=(30, 3))
    mesh = hitscan.Mesh(v, np.arange(30).reshape(10, 3), vertex_normals=normals)
    copy = pickle.loads(pickle.dumps(mesh))
    np.testing.assert_array_equal(copy.vertices, mesh.vertices)
    np.testing.assert_array_equal(copy.faces, mesh.faces)
    np.testing.assert_array_equal(copy.vertex_normals, mesh.vertex_normals)
    np.testing.assert_array_equal(copy.shift, mesh.shift)
    assert not copy.vertices.flags.writeable
    scene, again = hitscan.build(mesh), hitscan.build(copy)
    o, d = v[::3] + 0.1, rng.normal(size=(10, 3))
    np.testing.assert_array_equal(scene.intersect(o, d).t, again.intersect(o, d).t)
