"""Scene.node_boxes() and the figures of `hitscan plot tree` and `hitscan plot bench`: the
PNGs they write, one panel per level / per scene and thread count, the boxes drawn against
node_boxes, and the one-line errors."""

import json

import numpy as np
import pytest
from PIL import Image

import hitscan
from hitscan.cli import main
from hitscan.plot import bench_figure, parse_levels, parse_slice, tree_figure

from conftest import random_soup

TREES = ["bvh2.binned", "bvh2.sbvh", "bvh4", "bvh8", "kdtree.sah", "octree"]


@pytest.fixture(scope="module")
def soup():
    verts, faces = random_soup(np.random.default_rng(7), n=400)
    return hitscan.Mesh(verts, faces)


@pytest.fixture(scope="module")
def bunny():
    return hitscan.build(hitscan.load("bunny"), structure="bvh2.binned")


def assert_one_line_error(err: str, *words):
    assert err.startswith("hitscan: error: "), err
    assert len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, err


def visible_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>"]


def drawn(ax, gid):
    """(K, 4) [x0, y0, x1, y1] of the rectangles of the collection with that gid."""
    arts = [c for c in ax.collections if c.get_gid() == gid]
    assert len(arts) <= 1
    if not arts:
        return np.zeros((0, 4))
    return np.array([[*p.vertices.min(0), *p.vertices.max(0)] for p in arts[0].get_paths()])


def projected(boxes, index, axes):
    u, v = axes
    return np.stack([boxes.lower[index, u], boxes.lower[index, v], boxes.upper[index, u],
                     boxes.upper[index, v]], 1)


# ---- Scene.node_boxes() ---------------------------------------------------------------------

@pytest.mark.parametrize("structure", TREES)
def test_node_boxes_shapes_dtypes_and_stats(soup, structure):
    scene = hitscan.build(soup, structure=structure)
    b = scene.node_boxes()
    s = scene.stats()
    k = s["nodes"]
    assert isinstance(b, hitscan.TreeBoxes) and len(b) == k
    assert b.lower.shape == b.upper.shape == (k, 3)
    assert b.lower.dtype == b.upper.dtype == np.float32
    assert b.depth.shape == b.leaf.shape == b.primitives.shape == (k,)
    assert b.depth.dtype == np.int32 and b.primitives.dtype == np.int32
    assert b.leaf.dtype == np.bool_
    assert b.depth[0] == 0 and int(b.depth.max()) + 1 == s["depth"]
    assert int(b.leaf.sum()) == s["leaves"]
    assert (b.primitives[~b.leaf] == 0).all()
    assert int(b.primitives.sum()) == round(s["references_per_triangle"] * s["triangles"])
    assert (b.lower <= b.upper).all()
    lo, hi = soup.bounds
    assert (b.lower[0] <= lo + 1e-6).all() and (b.upper[0] >= hi - 1e-6).all()
    assert len(b.at_depth(1)) == int((b.depth == 1).sum())


@pytest.mark.parametrize("structure", ["naive", "dacrt", "dacrt.sampled"])
def test_node_boxes_refused_without_a_tree(soup, structure):
    with pytest.raises(hitscan.HitscanError, match=f"'{structure}' stores no tree"):
        hitscan.build(soup, structure=structure).node_boxes()


# ---- plot tree ------------------------------------------------------------------------------

def test_tree_figure_draws_each_levels_boxes(bunny):
    boxes = bunny.node_boxes()
    fig = tree_figure(bunny, levels=[1, 3, 6])
    axes = visible_axes(fig)
    assert len(axes) == 4  # three levels and the leaves
    lo, hi = bunny.mesh.bounds
    view = int(np.argmin(hi - lo))
    plane = [a for a in range(3) if a != view]
    for ax, level in zip(axes, [1, 3, 6]):
        at = np.flatnonzero(boxes.depth == level)
        np.testing.assert_array_equal(drawn(ax, "level-boxes"), projected(boxes, at, plane))
        above = np.flatnonzero(boxes.leaf & (boxes.depth < level))
        np.testing.assert_array_equal(drawn(ax, "leaves-above"), projected(boxes, above, plane))
        assert f"{len(at)} boxes" in ax.get_title()
    assert len(drawn(axes[-1], "leaves")) == int(boxes.leaf.sum())


@pytest.mark.parametrize("structure", ["kdtree.sah", "octree", "bvh8"])
def test_tree_figure_slice(soup, structure):
    scene = hitscan.build(soup, structure=structure)
    boxes = scene.node_boxes()
    fig = tree_figure(scene, levels="1-2", slice="z=0.45", leaves=False)
    axes = visible_axes(fig)
    assert len(axes) == 2
    for ax, level in zip(axes, [1, 2]):
        cut = (boxes.lower[:, 2] <= 0.45) & (0.45 <= boxes.upper[:, 2])
        at = np.flatnonzero(cut & (boxes.depth == level))
        np.testing.assert_array_equal(drawn(ax, "level-boxes"), projected(boxes, at, [0, 1]))
        segments = [c for c in ax.collections if c.get_gid() == "mesh"][0].get_segments()
        assert len(segments) > 10  # the soup's cross-section
        assert all(abs(np.asarray(s)).max() < 2 for s in segments)


def test_plot_tree_writes_png(tmp_path, capsys):
    out = tmp_path / "tree.png"
    assert main(["plot", "tree", "bunny", "--structure", "bvh2.binned", "--levels", "1,2",
                 "--size", "480x240", "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.size == (480, 240)


def test_parsers():
    assert parse_levels("1,2,4,8") == [1, 2, 4, 8]
    assert parse_levels("0-3,6") == [0, 1, 2, 3, 6]
    assert parse_slice("y=-0.25") == (1, -0.25)
    for bad in ("", "1,x", "3-1", "-2"):
        with pytest.raises(ValueError):
            parse_levels(bad)
    for bad in ("z", "w=1", "z=abc", "z=nan"):
        with pytest.raises(ValueError):
            parse_slice(bad)


@pytest.mark.parametrize("args, words", [
    (["--structure", "naive"], ["naive", "stores no tree"]),
    (["--structure", "dacrt"], ["dacrt", "stores no tree"]),
    (["--levels", "1,x"], ["--levels"]),
    (["--levels", "60"], ["level 60", "0.."]),
    (["--slice", "w=0.3"], ["--slice"]),
    (["--slice", "z=99"], ["misses the root box"]),
    (["--axis", "q"], ["--axis"]),
])
def test_plot_tree_errors(args, words, tmp_path, capsys):
    out = tmp_path / "t.png"
    assert main(["plot", "tree", "bunny", *args, "-o", str(out)]) == 2
    assert_one_line_error(capsys.readouterr().err, *words)
    assert not out.exists()


# ---- plot bench -----------------------------------------------------------------------------

def bench_result(scene="tiny.ply", threads=(1, 2)):
    """A small result in the layout of hitscan bench --json (the fields the figure reads)."""
    rows = []
    for t in threads:
        for i, s in enumerate(["bvh2.binned", "bvh8"]):
            rows.append({"structure": s, "threads": t,
                         "mrays": {"primary": 10.0 * (i + 1) * t, "shadow": 12.0 * t,
                                   "diffuse": 3.0 * t, "random": 2.5 * t}})
    rows.append({"structure": "embree", "peer": "embreex", "mode": "serial loop", "threads": 1,
                 "mrays": {"primary": 25.0, "shadow": 30.0, "diffuse": 6.0, "random": 5.0}})
    return {"scene": scene, "triangles": 1000, "threads": list(threads),
            "kinds": ["primary", "shadow", "diffuse", "random"], "results": rows}


def test_bench_figure_one_panel_per_scene_and_thread_count(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(bench_result("a.ply")))
    b.write_text(json.dumps(bench_result("b.ply", threads=(1,))))
    fig = bench_figure([a, b])
    axes = visible_axes(fig)
    assert [ax.get_title() for ax in axes] == [
        "a.ply, 1,000 triangles, 1 thread", "a.ply, 1,000 triangles, 2 threads",
        "b.ply, 1,000 triangles, 1 thread"]
    # 1 thread: two structures and the peer, four kinds each; 2 threads: no peer.
    heights = lambda ax, s: [p.get_height() for c in ax.containers for p in c
                             if c.get_label() == s]
    assert heights(axes[0], "bvh8") == [20.0, 12.0, 3.0, 2.5]
    assert heights(axes[1], "bvh8") == [40.0, 24.0, 6.0, 5.0]
    assert heights(axes[0], "embree") == [25.0, 30.0, 6.0, 5.0]
    assert heights(axes[1], "embree") == []
    assert all(p.get_hatch() for c in axes[0].containers if c.get_label() == "embree"
               for p in c)
    assert bench_figure(bench_result()).axes  # dicts are accepted too


def test_plot_bench_writes_png(tmp_path, capsys):
    src, out = tmp_path / "b.json", tmp_path / "bench.png"
    src.write_text(json.dumps(bench_result()))
    assert main(["plot", "bench", str(src), "--size", "640x300", "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.size == (640, 300)


@pytest.mark.parametrize("content, words", [
    (None, ["cannot read it"]),
    ("{not json", ["not JSON"]),
    ('{"scene": "x", "results": []}', ["no bench results"]),
    ('[1, 2]', ["no bench results"]),
])
def test_plot_bench_errors(content, words, tmp_path, capsys):
    src = tmp_path / "b.json"
    if content is not None:
        src.write_text(content)
    assert main(["plot", "bench", str(src), "-o", str(tmp_path / "o.png")]) == 2
    assert_one_line_error(capsys.readouterr().err, "b.json", *words)


@pytest.mark.parametrize("figure", ["tree", "bench"])
def test_plot_help(figure, capsys):
    assert main(["plot", figure, "--help"]) == 0
    assert f"usage: hitscan plot {figure}" in capsys.readouterr().out
