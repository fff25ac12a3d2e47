"""The `hitscan` command, run both in-process (main([...])) and as `python -m hitscan`."""

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import hitscan
from hitscan.cli import main

COMMANDS = ["info", "render", "stats", "bench"]


def run(args, cwd):
    """`python -m hitscan args` in cwd (away from the source tree: the installed package)."""
    return subprocess.run([sys.executable, "-m", "hitscan", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def assert_one_line_error(err: str):
    assert err.startswith("hitscan: error: "), err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


@pytest.mark.parametrize("command", [[], *([c] for c in COMMANDS)])
def test_help(command, capsys):
    assert main([*command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: hitscan")
    for c in command or COMMANDS:
        assert c in out


@pytest.mark.parametrize("command", COMMANDS)
def test_help_subprocess(command, tmp_path):
    p = run([command, "--help"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert f"usage: hitscan {command}" in p.stdout


def test_info_default_scene(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "69,451" in out and "35,947" in out and "degenerate  0" in out


def test_info_subprocess(tmp_path):
    p = run(["info", "bunny"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "triangles   69,451" in p.stdout


def read_png(path):
    with Image.open(path) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB"))


def test_render_writes_png(tmp_path, capsys):
    out = tmp_path / "out.png"
    assert main(["render", "-o", str(out), "--size", "64x48", "--threads", "1"]) == 0
    assert "MRays/s" in capsys.readouterr().out
    img = read_png(out)
    assert img.shape == (48, 64, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10  # shaded, not one flat colour


def test_render_naive_matches_bvh(tmp_path, capsys):
    """The same rays through every structure give the same picture; without --structure,
    render uses the library's default."""
    for s in hitscan.structures():
        assert main(["render", "-o", str(tmp_path / f"{s}.png"), "--size", "40x30",
                     "--structure", s]) == 0
    capsys.readouterr()
    assert main(["render", "-o", str(tmp_path / "default.png"), "--size", "40x30"]) == 0
    default = hitscan.build(np.eye(3), [[0, 1, 2]]).structure
    assert f", {default}, " in capsys.readouterr().out
    ref = read_png(tmp_path / "naive.png")
    for s in [*hitscan.structures(), "default"]:
        assert np.array_equal(ref, read_png(tmp_path / f"{s}.png")), s


def test_render_subprocess(tmp_path):
    p = run(["render", "bunny", "-o", "r.png", "--size", "64x48"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "MRays/s" in p.stdout
    assert read_png(tmp_path / "r.png").shape == (48, 64, 3)


def test_render_eye_target(tmp_path):
    out = tmp_path / "e.png"
    assert main(["render", "-o", str(out), "--size", "32x24",
                 "--camera=0,0.1,0.4/0,0.1,0"]) == 0
    assert read_png(out).shape == (24, 32, 3)


BAD = [
    (["info", "no/such/scene.ply"], "no such file"),
    (["bench", "--structures", "naive,nope"], "unknown structure 'nope'"),
    (["bench", "--kinds", "primary,sideways"], "unknown ray kind 'sideways'"),
    (["render", "--structure", "nope"], "unknown structure 'nope'"),
    (["stats", "--structures", "bvh2.median,nope"], "unknown structure 'nope'"),
    (["stats", "--structure", "nope"], "unknown structure 'nope'"),
    (["stats", "--structures", ","], "at least one name"),
    (["stats", "--bin-count", "1"], "bin_count = 1"),
    (["stats", "--bin-count", "x"], "--bin-count"),
    (["stats", "--max-leaf-size", "0"], "--max-leaf-size"),
    (["stats", "--max-leaf-size", "70000"], "max_leaf_size = 70000"),
    (["stats", "--min-leaf-size", "9"], "min_leaf_size = 9"),
    (["stats", "--traversal-cost", "-1"], "--traversal-cost"),
    (["stats", "--traversal-cost", "nan"], "--traversal-cost"),
    (["stats", "--intersection-cost", "0"], "--intersection-cost"),
    (["stats", "--preset", "x"], "--preset"),
    (["stats", "no/such/scene.ply"], "no such file"),
    (["bench", "--bin-count", "5000"], "bin_count = 5000"),
    (["bench", "--preset", "slow"], "--preset"),
    (["render", "--size", "64"], "WIDTHxHEIGHT"),
    (["bench", "--repeat", "0"], "--repeat"),
    (["bench", "--threads", "1,x"], "--threads"),
    (["bench", "--camera", "inside"], "no inside viewpoint"),
    (["bench", "--camera=1,2/3,4,5"], "ex,ey,ez/tx,ty,tz"),
    (["frobnicate"], "invalid choice"),
    ([], "required"),
]


@pytest.mark.parametrize("args,message", BAD)
def test_errors(args, message, capsys):
    assert main(args) == 2
    captured = capsys.readouterr()
    assert_one_line_error(captured.err)
    assert message in captured.err


def test_unreadable_file(tmp_path, capsys):
    bad = tmp_path / "garbage.ply"
    bad.write_bytes(b"this is not a mesh")
    assert main(["info", str(bad)]) == 2
    assert_one_line_error(capsys.readouterr().err)


@pytest.mark.parametrize("args", [["info", "no/such/scene.ply"],
                                  ["bench", "--structures", "nope"],
                                  ["stats", "--bin-count", "0"]])
def test_errors_subprocess(args, tmp_path):
    p = run(args, tmp_path)
    assert p.returncode == 2
    assert_one_line_error(p.stderr)


def stats_rows(out):
    """The table rows of `hitscan stats` output, by structure name."""
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("structure "))
    rows = {}
    for line in lines[start + 1:]:
        if not line.strip() or line.startswith("wrote "):
            break
        rows[line.split()[0]] = line
    return rows


def test_stats_default_structures(capsys):
    assert main(["stats"]) == 0
    out = capsys.readouterr().out
    # every structure, the kd-tree too, is built and reported with the options' constants
    assert "69,451 triangles" in out and "traversal cost 1, intersection cost 1" in out
    header = next(line for line in out.splitlines() if line.startswith("structure "))
    for column in ("build s", "nodes", "leaves", "depth max/avg", "B/tri", "SAH cost", "EPO",
                   "pred nodes/ray", "pred tris/ray", "leaf sizes"):
        assert column in header
    rows = stats_rows(out)
    assert list(rows) == [s for s in hitscan.structures() if s != "naive"]
    assert {"bvh2.median", "bvh2.sweep", "bvh2.binned"} <= set(rows)
    assert " 2:" in rows["bvh2.binned"] and " 4:" in rows["bvh2.binned"]


def test_stats_options_and_json(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["stats", "bunny", "--structures", "naive,bvh2.binned", "--structure",
                 "bvh2.median", "--bin-count", "4", "--max-leaf-size", "8", "--traversal-cost",
                 "2", "--intersection-cost", "0.5", "--threads", "1", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "traversal cost 2, intersection cost 0.5" in text and f"wrote {out}" in text
    assert list(stats_rows(text)) == ["bvh2.median", "naive", "bvh2.binned"]
    r = json.loads(out.read_text())
    assert r["triangles"] == 69451 and r["scene"] == "bunny"
    assert r["build_options"] == {"bin_count": 4, "max_leaf_size": 8, "traversal_cost": 2.0,
                                  "intersection_cost": 0.5}
    rows = {row["structure"]: row for row in r["structures"]}
    assert list(rows) == ["bvh2.median", "naive", "bvh2.binned"]
    for name, row in rows.items():
        assert row["traversal_cost"] == 2.0 and row["intersection_cost"] == 0.5, name
        assert row["options"]["bin_count"] == 4 and row["options"]["max_leaf_size"] == 8
        for key in ("build_seconds", "nodes", "leaves", "depth", "average_leaf_depth",
                    "bytes_per_triangle", "sah_cost", "epo", "predicted_nodes_per_ray",
                    "predicted_triangles_per_ray", "leaf_size_histogram"):
            assert row[key] is not None, (name, key)
    assert rows["naive"]["nodes"] == 0 and rows["naive"]["leaf_size_histogram"] == []
    for name in ("bvh2.median", "bvh2.binned"):
        hist = rows[name]["leaf_size_histogram"]
        assert sum(hist) == rows[name]["leaves"] and len(hist) <= 9
        assert sum(k * n for k, n in enumerate(hist)) == 69451


def test_stats_preset_fast(capsys):
    assert main(["stats", "--preset", "fast", "--structures", "bvh2.binned"]) == 0
    out = capsys.readouterr().out
    assert "preset fast" in out
    hist = stats_rows(out)["bvh2.binned"].split("  ")[-1].split()
    assert max(int(h.split(":")[0]) for h in hist) <= 8  # fast: leaves up to 8 triangles


def test_stats_subprocess(tmp_path):
    p = run(["stats", "bunny", "--structures", "bvh2.binned", "--json", "s.json"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "SAH cost" in p.stdout
    assert json.loads((tmp_path / "s.json").read_text())["structures"][0]["epo"] > 0


def test_wide_tree_options(tmp_path, capsys):
    out = tmp_path / "w.json"
    kernel = hitscan.kernels()[0]
    assert main(["stats", "bunny", "--structures", "bvh8,bvh4", "--kernel", kernel,
                 "--packets", "off", "--collapse-from", "bvh2.median", "--threads", "1",
                 "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["build_options"] == {"kernel": kernel, "packets": False,
                                  "collapse_from": "bvh2.median"}
    for row in r["structures"]:
        assert row["kernel"] == kernel and row["options"]["packets"] is False
    capsys.readouterr()


@pytest.mark.parametrize("args, words", [
    (["--kernel", "avx3"], ["kernel = 'avx3'"]),
    (["--packets", "maybe"], ["--packets", "on or off"]),
    (["--collapse-from", "octree"], ["collapse_from = 'octree'"]),
])
def test_wide_tree_option_errors(tmp_path, args, words):
    r = run(["stats", "bunny", "--structures", "bvh8", *args], tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    if "--packets" not in args:  # argparse's own errors come with the usage line
        assert_one_line_error(r.stderr)
    for w in words:
        assert w in r.stderr
