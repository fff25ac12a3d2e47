"""hitscan.distributed on a LocalCluster of two worker processes (one thread each): every
query and view factors bitwise equal to the single-process answers, a worker killed mid-run
costing nothing, and objects that cannot travel refused with a clear error."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import hitscan

distributed = pytest.importorskip("distributed")
da = pytest.importorskip("dask.array")
hd = pytest.importorskip("hitscan.distributed")
trimesh = pytest.importorskip("trimesh")


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as c:
            yield c


@pytest.fixture(scope="module")
def scene():
    return hitscan.build(trimesh.creation.icosphere(subdivisions=5), structure="bvh8")


def rays(n, seed=0):
    rng = np.random.default_rng(seed)
    o = rng.uniform(-1.5, 1.5, (n, 3)).astype(np.float32)
    d = rng.normal(size=(n, 3)).astype(np.float32)
    return o, d


def test_queries_equal_the_single_process_answers(client, scene):
    o, d = rays(50_000)
    tmax = np.random.default_rng(1).uniform(0.5, 3, len(o)).astype(np.float32)
    with hd.distribute(scene, client, chunk=7_000) as remote:
        assert remote.shipped.nbytes > 0 and not remote.shipped.rebuilt
        got = remote.intersect(o, d, tmax=tmax)
        assert isinstance(got.t, da.Array) and got.t.numblocks == (8,)
        got = got.compute()
        want = scene.intersect(o, d, tmax=tmax)
        for f in ("t", "prim", "u", "v"):
            np.testing.assert_array_equal(getattr(got, f), getattr(want, f))
        np.testing.assert_array_equal(got.points(), want.points())
        # Dask arrays in, with their own chunks; scalars and arrays of intervals.
        od, dd = da.from_array(o, chunks=(5_000, 3)), da.from_array(d, chunks=(9_000, 3))
        np.testing.assert_array_equal(remote.occluded(od, dd, 0.0, tmax).compute(),
                                      scene.occluded(o, d, 0.0, tmax))
        q = o + d
        np.testing.assert_array_equal(remote.visible(o, q).compute(), scene.visible(o, q))
        near = remote.closest_points(o[:20_000], 0.5).compute()
        ref = scene.closest_points(o[:20_000], 0.5)
        for f in ("point", "prim", "u", "v", "distance"):
            np.testing.assert_array_equal(getattr(near, f), getattr(ref, f))
        every = remote.intersect_all(o, d, max_hits=3)
        ref = scene.intersect_all(o, d, max_hits=3)
        np.testing.assert_array_equal(every.counts.compute(), ref.counts)
        every = every.compute()
        for f in ("offsets", "t", "prim", "u", "v"):
            np.testing.assert_array_equal(getattr(every, f), getattr(ref, f))
        exclude = np.where(want.hit, want.prim, -1)
        np.testing.assert_array_equal(
            remote.intersect(o, d, exclude_prim=exclude).compute().prim,
            scene.intersect(o, d, exclude_prim=exclude).prim)
    with pytest.raises(hitscan.HitscanError, match="released"):
        remote.intersect(o, d)


@pytest.mark.parametrize("kwargs", [{}, {"two_sided": True}, {"method": "area"},
                                    {"target_stderr": 0.02}])
def test_view_factors_on_the_cluster_are_the_single_machine_ones(client, kwargs):
    cube = trimesh.creation.box(extents=(2, 2, 2)).subdivide().subdivide()
    box = hitscan.Mesh(cube.vertices, cube.faces[:, ::-1])  # faces inwards: an enclosure
    groups = np.arange(box.triangle_count) // 16
    samples = 1 << 9 if kwargs.get("method") == "area" else 1 << 13
    here = hitscan.view_factors(box, groups, samples=samples, seed=4, **kwargs)
    there = hitscan.view_factors(box, groups, samples=samples, seed=4, client=client, **kwargs)
    np.testing.assert_array_equal(here.F, there.F)
    np.testing.assert_array_equal(here.stderr, there.stderr)
    np.testing.assert_array_equal(here.row_sums, there.row_sums)
    assert here.samples == there.samples
    # The enclosure's rows sum to 1: the blocks really ran.
    if not kwargs:
        np.testing.assert_allclose(there.row_sums, 1.0, atol=0.05)


def test_a_worker_killed_mid_run_loses_and_duplicates_nothing(client, scene):
    o, d = rays(400_000, seed=3)
    want = scene.intersect(o, d)
    remote = hd.distribute(scene, client, chunk=2_000)  # 200 chunks
    before = set(client.scheduler_info()["workers"])
    future = client.compute(remote.intersect(o, d).records)
    # Kill one worker's process outright once work is under way; its nanny starts another.
    deadline = time.time() + 30
    while not any(s == "finished" for s in _task_states(client)) and time.time() < deadline:
        time.sleep(0.01)
    victim = sorted(before)[0]
    os.kill(client.run(os.getpid, workers=[victim])[victim], signal.SIGKILL)
    got = future.result(timeout=120)
    np.testing.assert_array_equal(got["t"], want.t)
    np.testing.assert_array_equal(got["prim"], want.prim)
    client.wait_for_workers(2, timeout=60)
    assert victim not in client.scheduler_info()["workers"]
    remote.close()


def _task_states(client):
    return client.run_on_scheduler(
        lambda dask_scheduler: [t.state for t in dask_scheduler.tasks.values()])


def test_what_cannot_travel_is_refused_clearly(client, scene, monkeypatch):
    with pytest.raises(hitscan.HitscanError, match="expected a hitscan.Scene"):
        hd.distribute(scene.mesh, client)
    with pytest.raises(hitscan.HitscanError, match="cannot be shipped.*lock"):
        hd.ship(client, threading.Lock())
    # A scene whose saved format cannot be written travels as its mesh and is rebuilt there.
    def refuse(self):
        raise hitscan.HitscanError("this scene cannot be saved")
    monkeypatch.setattr(hitscan.Scene, "__reduce__", refuse)
    o, d = rays(5_000)
    with hd.distribute(scene, client) as remote:
        assert remote.shipped.rebuilt
        np.testing.assert_array_equal(remote.intersect(o, d).compute().t,
                                      scene.intersect(o, d).t)


def test_each_query_gets_its_share_of_the_cores(client):
    threads = client.submit(hd.task_threads, pure=False).result()
    cores = len(os.sched_getaffinity(0))
    assert threads == max(1, cores // 2)  # two one-thread workers on this machine
    assert hd.task_threads() == 0          # outside a worker: all cores


def test_the_command_line_runs_on_a_cluster(tmp_path, capsys):
    from hitscan.cli import main
    cube = trimesh.creation.box(extents=(2, 2, 2)).subdivide()
    path = tmp_path / "box.ply"
    trimesh.Trimesh(cube.vertices, cube.faces[:, ::-1]).export(path)
    groups = tmp_path / "groups.csv"
    groups.write_text("group\n" + "\n".join(str(i // 8) for i in range(len(cube.faces))) + "\n")
    common = ["viewfactor", str(path), "--groups", str(groups), "--samples", "4096",
              "--seed", "2", "--no-progress"]
    assert main(common + ["-o", str(tmp_path / "here.csv")]) == 0
    assert main(common + ["-o", str(tmp_path / "there.csv"), "--scheduler", "local:2"]) == 0
    assert "on the cluster at local:2" in capsys.readouterr().out
    assert (np.loadtxt(tmp_path / "here.csv", delimiter=",")
            == np.loadtxt(tmp_path / "there.csv", delimiter=",")).all()
    js = tmp_path / "bench.json"
    assert main(["bench", str(path), "--structures", "bvh8", "--size", "64x48", "--repeat", "1",
                 "--threads", "1", "--kinds", "primary,shadow", "--scheduler", "local:2",
                 "--chunk", "1024", "--json", str(js), "--no-progress"]) == 0
    import json
    cluster = json.loads(js.read_text())["cluster"]
    assert cluster["workers"] == 2 and [r["kind"] for r in cluster["rows"]] == ["primary",
                                                                                  "shadow"]
    assert all(r["cluster_mrays"] > 0 for r in cluster["rows"])
    assert main(["bench", str(path), "--scheduler", "local:0"]) == 2
    import dask
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["viewfactor", str(path), "--groups", str(groups), "-o",
                     str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err


def test_the_scaling_benchmark_fits_an_overhead_per_chunk():
    from hitscan.bench.distributed import format_distributed, plan, run_distributed_bench
    sphere = trimesh.creation.icosphere(subdivisions=3)
    result = run_distributed_bench(hitscan.Mesh(sphere.vertices, sphere.faces), rays=20_000,
                                   workers=(1,), chunks=(2_000, 10_000), repeat=1)
    c = result["clusters"][0]
    assert [r["chunks"] for r in c["rows"]] == [10, 2]
    assert c["per_chunk_seconds"] > 0 and c["shipped_bytes"] > 0
    p = plan(result)
    assert p["chunk"] >= 1 << 16 and 0 < p["efficiency"] <= 1.0
    assert "plan for 1e+09 rays on 32 nodes" in format_distributed(result)


def test_instanced_scenes_travel_too(client, scene):
    rng = np.random.default_rng(5)
    transforms = np.zeros((6, 3, 4))
    transforms[:, :, :3] = np.eye(3) * rng.uniform(0.5, 1.5, (6, 1, 1))
    transforms[:, :, 3] = rng.uniform(-3, 3, (6, 3))
    forest = hitscan.build_instances(scene, transforms)
    o, d = rays(20_000, seed=6)
    o *= 2
    with hd.distribute(forest, client, chunk=3_000) as remote:
        got = remote.intersect(o, d).compute()
        want = forest.intersect(o, d)
        assert isinstance(got, hitscan.InstanceHits) and want.hit.mean() > 0.1
        for f in ("t", "prim", "instance", "u", "v"):
            np.testing.assert_array_equal(getattr(got, f), getattr(want, f))
        np.testing.assert_array_equal(got.points(), want.points())
        np.testing.assert_array_equal(remote.occluded(o, d, tmax=2.0).compute(),
                                      forest.occluded(o, d, tmax=2.0))
        np.testing.assert_array_equal(remote.visible(o, o + d).compute(), forest.visible(o, o + d))
        with pytest.raises(hitscan.HitscanError, match="not for instanced"):
            remote.closest_points(o)
        with pytest.raises(hitscan.HitscanError, match="names no instance"):
            remote.intersect(o, d, exclude_prim=np.zeros(len(o), int))
