"""The examples in examples/ run and print what their comments say."""

import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_minimal_py(capsys):
    runpy.run_path(str(EXAMPLES / "minimal.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "prim  [ 1  0 -1 -1]" in out
    assert "p sees q [False False  True  True]" in out


def test_render_py(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(EXAMPLES / "render.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "path:" in out and "ambient occlusion: 13,340 points" in out
    assert (tmp_path / "cornell_path.png").exists() and (tmp_path / "cornell_ao.png").exists()
