"""The core needs numpy alone: with trimesh, pillow, matplotlib, tqdm and dask made unimportable,
`import hitscan` works and queries a mesh, and each feature that needs one of them raises a
ModuleNotFoundError naming the extra to install."""
from __future__ import annotations

import subprocess
import sys
import textwrap

BLOCKED_CHILD = textwrap.dedent("""
    import sys

    class Block:  # finds the optional packages, and refuses to load them
        BLOCKED = ("trimesh", "PIL", "matplotlib", "tqdm", "dask", "distributed")
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in self.BLOCKED:
                raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
            return None

    sys.meta_path.insert(0, Block())
    import numpy as np
    import hitscan

    heavy = [m for m in sys.modules if m.split(".")[0] in Block.BLOCKED]
    assert not heavy, heavy
    # Only the core was imported: no renderer, benchmark or cost model.
    loaded = sorted(m for m in sys.modules if m.startswith("hitscan."))
    assert set(loaded) <= {"hitscan._core", "hitscan._optional", "hitscan.api", "hitscan.io",
                           "hitscan.progress", "hitscan.surface"}, loaded
    scene = hitscan.build(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), [[0, 1, 2]])
    hits = scene.intersect([[0.2, 0.2, -1]], [[0, 0, 1]])
    assert hits.prim[0] == 0 and abs(hits.t[0] - 1) < 1e-6
    assert hitscan.solve_radiosity is not None  # numpy-only parts still import on demand

    def says(call, extra):
        try:
            call()
        except ModuleNotFoundError as e:
            assert f"hitscan[{extra}]" in str(e), str(e)
            return
        raise AssertionError("no error")

    says(lambda: hitscan.load("bunny"), "mesh")
    says(lambda: hitscan.build(np.eye(3), [[0, 1, 2]], progress=True), "bench")
    says(lambda: __import__("hitscan.plot"), "plot")
    says(lambda: hitscan.save_png(np.zeros((2, 2, 3), np.uint8), "x.png"), "render")
    says(lambda: hitscan.distributed.distribute(scene), "distributed")
    print("core ok")
""")


def test_the_core_needs_numpy_alone():
    out = subprocess.run([sys.executable, "-c", BLOCKED_CHILD], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "core ok" in out.stdout


def test_the_blocker_can_fail():
    """Without the blocker the same child must see the heavy modules importable: trimesh is
    installed here, so `load("bunny")` works and the child's check on it fails."""
    child = BLOCKED_CHILD.replace("sys.meta_path.insert(0, Block())", "")
    out = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode != 0 and "no error" in out.stderr


OLD_NAMES = {"camera": "render.camera", "rays": "render.rays", "renderer": "render.renderer",
             "scene_file": "render.scene_file", "world": "render.world",
             "integrators": "render.integrators", "viewfactor": "radiometry.viewfactor",
             "viewfactor_cases": "radiometry.viewfactor_cases",
             "radiosity": "radiometry.radiosity", "stats": "bench.stats",
             "cost_model": "bench.cost_model"}


def test_old_module_names_are_the_moved_modules_with_a_warning():
    """Each in a fresh interpreter, so that the first import (the one that warns) is its own."""
    code = textwrap.dedent("""
        import importlib, sys, warnings
        old, new = sys.argv[1], sys.argv[2]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            module = importlib.import_module("hitscan." + old)
        assert module is importlib.import_module("hitscan." + new), module
        assert any(issubclass(w.category, DeprecationWarning) and "hitscan." + new in
                   str(w.message) for w in caught), [str(w.message) for w in caught]
        print("ok")
    """)
    for old, new in OLD_NAMES.items():
        out = subprocess.run([sys.executable, "-c", code, old, new], capture_output=True,
                             text=True, timeout=120)
        assert out.returncode == 0 and "ok" in out.stdout, (old, out.stderr[-2000:])


def test_render_is_the_package_and_still_renders():
    import hitscan

    image = hitscan.render("cornell", 16, 12, mode="depth")
    assert image.shape == (12, 16, 3)
    assert hitscan.render.render is hitscan.render.renderer.render
