"""Hardening (issue 22): exit while a query runs elsewhere, Ctrl-C during queries and builds,
stats() without the GIL, the caller's arrays left alone, and the small edges of the API."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import hitscan

from conftest import random_soup


def run_python(code: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout)


def test_exit_while_a_daemon_thread_queries_does_not_abort():
    # Before: "terminate called without an active exception", SIGABRT (-6).
    result = run_python("""
        import threading, time, numpy as np, hitscan
        rng = np.random.default_rng(1)
        scene = hitscan.build(rng.random((3000, 3)), np.arange(3000).reshape(-1, 3))
        n = 4_000_000
        o = np.full((n, 3), 0.5, np.float32)
        d = rng.normal(size=(n, 3)).astype(np.float32)
        for query in (scene.intersect, scene.occluded):
            threading.Thread(target=query, args=(o, d), kwargs={"threads": 1},
                             daemon=True).start()
        time.sleep(0.3)
        print("exiting", flush=True)
    """)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "exiting" in result.stdout
    assert "terminate called" not in result.stderr


def test_exit_while_a_daemon_thread_builds_does_not_abort():
    result = run_python("""
        import threading, time, numpy as np, hitscan
        rng = np.random.default_rng(1)
        v = rng.random((600_000, 3))
        f = np.arange(600_000).reshape(-1, 3)
        threading.Thread(target=hitscan.build, args=(v, f), kwargs={"structure": "kdtree.sah"},
                         daemon=True).start()
        time.sleep(0.5)
    """)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "terminate called" not in result.stderr


# Ctrl-C: the child starts a long call on its main thread, says so, and reports how long the
# KeyboardInterrupt took after the signal, then checks that the scene still answers.
CTRL_C_CHILD = """
import sys, time, numpy as np, hitscan
rng = np.random.default_rng(2)
what = sys.argv[1]
if what == "build":
    # the default build (binned SAH, reinsertion, collapse): several seconds here
    centres = np.repeat(rng.random((1_000_000, 3)), 3, axis=0)  # 1M small triangles
    v, f = centres + rng.random((3_000_000, 3)) * 0.02, np.arange(3_000_000).reshape(-1, 3)
    call = lambda: hitscan.build(v, f)
elif what == "stats":
    # the first stats() of a binary tree computes EPO: about 4 s per million triangles
    centres = np.repeat(rng.random((1_000_000, 3)), 3, axis=0)
    v, f = centres + rng.random((3_000_000, 3)) * 0.02, np.arange(3_000_000).reshape(-1, 3)
    scene = hitscan.build(v, f, structure="bvh2.binned")
    o, d = np.full((1000, 3), 0.5), rng.normal(size=(1000, 3))
    call = scene.stats
else:
    scene = hitscan.build(rng.random((30_000, 3)), np.arange(30_000).reshape(-1, 3))
    n = 40_000_000
    o = np.full((n, 3), 0.5, np.float32)
    d = rng.normal(size=(n, 3)).astype(np.float32)
    call = {"intersect": lambda: scene.intersect(o, d),
            "occluded": lambda: scene.occluded(o, d)}[what]
print("ready", flush=True)
start = time.perf_counter()
try:
    call()
    print("finished", time.perf_counter() - start, flush=True)
except KeyboardInterrupt:
    print("interrupted", time.perf_counter() - start, flush=True)
if what != "build":
    hits = scene.intersect(o[:1000], d[:1000])
    assert (hits.prim >= -1).all()
    print("usable", flush=True)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process")
@pytest.mark.parametrize("what", ["intersect", "occluded", "build", "stats"])
def test_ctrl_c_interrupts_promptly_and_leaves_the_scene_usable(what):
    child = subprocess.Popen([sys.executable, "-c", CTRL_C_CHILD, what], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        time.sleep(0.5)  # well inside the call, which takes several seconds
        sent = time.perf_counter()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=60)
        waited = time.perf_counter() - sent
    finally:
        child.kill()
    assert child.returncode == 0, out + err[-2000:]
    assert out.startswith("interrupted"), out + err[-2000:]
    assert waited < 1.5, f"the child took {waited:.2f} s to stop and exit"
    if what != "build":
        assert "usable" in out


def test_stats_releases_the_gil():
    # The first stats() computes EPO, seconds on large trees: other threads must run meanwhile.
    rng = np.random.default_rng(3)
    v, f = random_soup(rng, 200_000, 0.05)
    scene = hitscan.build(v, f, structure="bvh2.binned")
    done = threading.Event()
    ticks = 0

    def stats():
        scene.stats()
        done.set()

    worker = threading.Thread(target=stats)
    start = time.perf_counter()
    worker.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    worker.join()
    took = time.perf_counter() - start
    if took < 0.2:
        pytest.skip(f"stats() took only {took:.3f} s here: too short to tell")
    # With the GIL held, the loop above would make no progress while stats() runs; without
    # it, it ticks about once a millisecond.
    assert ticks >= 10, (ticks, took)


def test_the_callers_arrays_stay_writeable_and_are_not_shared():
    rng = np.random.default_rng(4)
    v, f = random_soup(rng, 50)
    v = np.ascontiguousarray(v, np.float32)
    f = np.ascontiguousarray(f, np.int32)
    scene = hitscan.build(v, f)
    assert v.flags.writeable and f.flags.writeable
    before = scene.mesh.vertices.copy()
    v += 100.0  # the caller reuses its buffer
    f[:] = 0
    np.testing.assert_array_equal(scene.mesh.vertices, before)
    assert not scene.mesh.vertices.flags.writeable
    assert not np.may_share_memory(scene.mesh.vertices, v)


def test_a_build_beyond_the_memory_limit_names_what_it_needs():
    # An address-space limit stands in for a small machine: the build is refused before it
    # starts, with the figures, and succeeds once the memory is there. (The mesh reaches the
    # build shared, not copied: a copy failed with a bare std::bad_alloc before the check.)
    result = run_python("""
        import resource, numpy as np, hitscan
        n = 1_000_000
        rng = np.random.default_rng(0)
        v = (rng.random((n, 1, 3)) + 0.01 * rng.random((n, 3, 3))).reshape(-1, 3)
        f = np.arange(3 * n).reshape(n, 3)
        in_use = next(int(line.split()[1]) * 1024 for line in open("/proc/self/status")
                      if line.startswith("VmSize:"))
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        resource.setrlimit(resource.RLIMIT_AS, (in_use + (180 << 20), hard))
        try:
            hitscan.build(v, f, structure="bvh2.binned")
        except hitscan.HitscanError as e:
            print("refused:", e)
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
        print("built", hitscan.build(v, f, structure="bvh2.binned").stats()["triangles"])
    """)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "refused: build(): bvh2.binned over 1,000,000 triangles needs about 200 MiB;" in \
        result.stdout, result.stdout
    assert "MiB are available" in result.stdout
    assert "built 1000000" in result.stdout


@pytest.mark.parametrize("threads", [2**32, 2**64, -1])
def test_threads_out_of_range_names_threads(threads):
    v, f = random_soup(np.random.default_rng(5), 20)
    with pytest.raises(hitscan.HitscanError, match=r"threads = "):
        hitscan.build(v, f, threads=threads)
    scene = hitscan.build(v, f)
    with pytest.raises(hitscan.HitscanError, match=r"threads = "):
        scene.intersect(np.zeros((1, 3)), np.ones((1, 3)), threads=threads)


@pytest.mark.parametrize("faces", [np.array([[True, False, True]]),
                                   np.array([[0, 1, 2]], dtype=object),
                                   np.array([[0.0, 1.0, 2.0]])])
def test_faces_of_a_non_integer_dtype_are_told_to_be_integers(faces):
    v = np.eye(3)
    with pytest.raises(hitscan.HitscanError, match=r"faces has dtype .*expected an integer dtype"):
        hitscan.build(v, faces)


def test_float64_rays_beyond_float32_are_an_error_without_a_numpy_warning():
    v, f = random_soup(np.random.default_rng(6), 20)
    scene = hitscan.build(v, f)
    o = np.zeros((3, 3))
    o[2, 1] = 1e39
    with np.errstate(all="raise"):  # a leaked overflow warning would raise here instead
        with pytest.raises(hitscan.HitscanError, match=r"origins\[2, 1\] = 1e\+39 is beyond "
                                                       r"float32's range"):
            scene.intersect(o, np.ones((3, 3)))
        with pytest.raises(hitscan.HitscanError, match=r"tmax\[0\] = 1e\+40"):
            scene.intersect(np.zeros((1, 3)), np.ones((1, 3)), tmax=np.array([1e40]))


def test_load_accepts_bytes_and_pathlike_paths(tmp_path):
    pytest.importorskip("trimesh")
    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert hitscan.load(os.fsencode(str(path))).triangle_count == 1
    assert hitscan.load(path).triangle_count == 1
    with pytest.raises(hitscan.HitscanError, match="no such file"):
        hitscan.load(b"/nonexistent/\xff\xfe.ply")
    with pytest.raises(hitscan.HitscanError, match="expected a str, bytes or os.PathLike"):
        hitscan.load(12)


def test_shared_scenes_fail_instead_of_skipping_in_ci(monkeypatch, tmp_path):
    import conftest

    monkeypatch.setattr(conftest, "SHARED_SCENES", tmp_path)
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true"):
        conftest.shared_scene("bunny.ply")
    monkeypatch.setenv("CI", "false")
    with pytest.raises(pytest.skip.Exception):
        conftest.shared_scene("bunny.ply")


def test_build_progress_reports_each_stage_in_order_and_ends_at_one():
    v, f = random_soup(np.random.default_rng(3), 40000, 0.02)
    heard = []
    scene = hitscan.build(v, f, progress=lambda stage, done: heard.append((stage, done)),
                          optimize_iterations=3)
    assert scene.intersect([[0, 0, -5]], [[0, 0, 1]]).hit.shape == (1,)
    stages = [s for i, (s, _) in enumerate(heard) if i == 0 or heard[i - 1][0] != s]
    assert stages == ["bvh2.binned", "bvh2.optimized"]
    for stage in stages:
        shares = [d for s, d in heard if s == stage]
        assert shares[-1] == 1.0
        assert all(0.0 <= d <= 1.0 for d in shares)
        assert shares == sorted(shares)


def test_a_progress_callback_that_raises_stops_the_build_with_its_exception():
    v, f = random_soup(np.random.default_rng(4), 20000, 0.02)

    class Enough(Exception):
        pass

    def stop(stage, done):
        raise Enough(stage)

    with pytest.raises(Enough, match="bvh2.binned"):
        hitscan.build(v, f, progress=stop)
    with pytest.raises(hitscan.HitscanError, match="progress"):
        hitscan.build(v, f, progress="yes")
    assert hitscan.build(v, f, progress=True).structure == "bvh8"  # the bar, on stderr


def test_cli_stats_draws_build_bars_on_a_terminal_only(tmp_path):
    """Without a terminal (CI, pipes) stats prints its table and no bar."""
    out = subprocess.run([sys.executable, "-m", "hitscan", "stats", "bunny", "--structures",
                          "bvh2.binned"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "bvh2.binned" in out.stdout and "%|" not in out.stderr


def test_a_progress_callback_that_raises_at_the_very_end_is_not_dropped():
    """The last report (1 at the last stage's end) comes after the last check: the build is
    done, but its exception must still reach the caller."""
    v, f = random_soup(np.random.default_rng(5), 5000, 0.02)

    class AtTheEnd(Exception):
        pass

    def stop_at_the_end(stage, done):
        if stage == "bvh2.binned" and done == 1.0:
            raise AtTheEnd(stage)

    with pytest.raises(AtTheEnd):
        hitscan.build(v, f, structure="bvh2.binned", progress=stop_at_the_end)
