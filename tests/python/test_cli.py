"""The `hitscan` command, run both in-process (main([...])) and as `python -m hitscan`."""

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from hitscan.cli import main

COMMANDS = ["info", "render", "bench"]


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


def test_render_naive_matches_bvh(tmp_path):
    """The same rays through two structures give the same picture."""
    for s in ("naive", "bvh2.median"):
        assert main(["render", "-o", str(tmp_path / f"{s}.png"), "--size", "40x30",
                     "--structure", s]) == 0
    assert np.array_equal(read_png(tmp_path / "naive.png"), read_png(tmp_path / "bvh2.median.png"))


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
                                  ["bench", "--structures", "nope"]])
def test_errors_subprocess(args, tmp_path):
    p = run(args, tmp_path)
    assert p.returncode == 2
    assert_one_line_error(p.stderr)
