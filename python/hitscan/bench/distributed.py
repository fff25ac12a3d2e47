"""Ray queries over a Dask cluster against the same queries in-process: throughput, the cost
of shipping the scene, and the overhead per chunk.

On a LocalCluster of 1 and 2 worker processes (one Dask thread each, each query on its
worker's share of the cores), rays are traced at several chunk sizes in two ways:
- shipped: the benchmark's rays of one kind, numpy arrays on the client; every chunk's rays
  travel to a worker (through the task graph) and its hits come back: the worst case;
- generated: random rays in the scene's box made on the workers (dask.array.random), each
  chunk's hits counted there and only the count returned: how a large run (view factors, a
  sensor sweep) goes, where rays are made and results reduced where they are traced. Its
  in-process baseline makes the same rays with numpy and counts the hits the same way.
Each time is the median of `repeat` runs. A least-squares fit of
    seconds = (per_ray * rays + per_chunk * chunks) / workers
over the chunk sizes gives the cost per ray on a worker and the fixed overhead per chunk
(scheduling, transfer set-up, the task's Python), from which plan() sizes a large run.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from . import _machine, _median_seconds, cores

CHUNKS = (4_096, 16_384, 65_536, 262_144)


def _query(remote, kind: str, o, d, tmax):
    if kind == "shadow":
        return remote.occluded(o, d, tmax=tmax)
    return remote.intersect(o, d, tmax=tmax).records


def _generated(da, lo, hi, n: int, chunk: int):
    """n random rays in the box lo..hi as dask arrays made on the workers (seeded)."""
    rng = da.random.default_rng(7)
    o = rng.uniform(lo, hi, size=(n, 3), chunks=(chunk, 3)).astype(np.float32)
    d = rng.normal(size=(n, 3), chunks=(chunk, 3)).astype(np.float32)
    return o, d


def generated_local_seconds(scene, n: int, chunk: int, repeat: int) -> float:
    """The in-process baseline of the generated mode: the same work with numpy, chunk by
    chunk (make the rays, trace them, count the hits)."""
    lo, hi = scene.mesh.bounds

    def run():
        rng = np.random.default_rng(7)
        total = 0
        for start in range(0, n, chunk):
            m = min(chunk, n - start)
            o = rng.uniform(lo, hi, size=(m, 3)).astype(np.float32)
            d = rng.normal(size=(m, 3)).astype(np.float32)
            total += int(scene.intersect(o, d).hit.sum())
        return total

    return _median_seconds(run, repeat)


def cluster_speeds(scene, client, origins, directions, tmax, query: str = "intersect",
                   chunks=CHUNKS, repeat: int = 3, mode: str = "shipped") -> dict:
    """Seconds per run of the rays through client at each chunk size, with the scene's ship
    time and size. mode "shipped": the given numpy rays, results back; "generated": as many
    random rays made on the workers, hit counts back (closest hits)."""
    from ..distributed import _dask, distribute

    start = time.perf_counter()
    remote = distribute(scene, client)
    client.run(lambda: None)  # the broadcast is done when every worker answers
    ship_seconds = time.perf_counter() - start
    kind = "shadow" if query == "occluded" else "closest"
    rows = []
    try:
        for chunk in chunks:
            remote.chunk = int(chunk)
            if mode == "generated":
                da = _dask()
                lo, hi = scene.mesh.bounds
                o, d = _generated(da, lo, hi, len(origins), int(chunk))
                count = (remote.intersect(o, d).prim >= 0).sum()
                seconds = _median_seconds(lambda: count.compute(), repeat)
            else:
                seconds = _median_seconds(lambda: _query(remote, kind, origins, directions,
                                                         tmax).compute(), repeat)
            rows.append({"chunk": int(chunk), "chunks": -(-len(origins) // int(chunk)),
                         "seconds": seconds, "mrays": len(origins) / seconds / 1e6})
    finally:
        remote.close()
    return {"mode": mode, "ship_seconds": ship_seconds, "shipped_bytes": remote.shipped.nbytes,
            "rows": rows}


def fit_overhead(rows: list[dict], rays: int, workers: int) -> dict:
    """per_ray and per_chunk seconds from seconds * workers = per_ray * rays + per_chunk *
    chunks (least squares over the chunk sizes)."""
    a = np.array([[rays, r["chunks"]] for r in rows], float)
    b = np.array([r["seconds"] * workers for r in rows])
    (per_ray, per_chunk), *_ = np.linalg.lstsq(a, b, rcond=None)
    return {"per_ray_seconds": float(per_ray), "per_chunk_seconds": float(per_chunk)}


def run_distributed_bench(mesh, rays: int = 1 << 21, workers=(1, 2), chunks=CHUNKS,
                          repeat: int = 3, name: str = "mesh", kind: str = "random") -> dict:
    """In-process and LocalCluster throughput of `kind` rays (render.rays.KINDS) on mesh."""
    from distributed import Client, LocalCluster

    from ..api import build
    from ..render.rays import make_rays

    scene = build(mesh)
    side = int(np.sqrt(rays * 4 / 3))
    rs = make_rays(mesh, scene, side, max(1, rays // side), [kind])[kind]
    o, d, tmax = rs.origins, rs.directions, rs.tmax
    query = rs.query
    local = {t: _median_seconds(lambda: rs.trace(scene, t), repeat) for t in (1, cores())}
    generated_local = {str(c): generated_local_seconds(scene, len(o), c, repeat) for c in chunks}
    hit = rs.trace(scene)
    share = float((hit.hit if query == "intersect" else hit).mean())
    result = {"mesh": name, "triangles": mesh.triangle_count, "kind": kind, "query": query,
              "rays": len(o), "hit_share": share, "repeat": repeat, "cores": cores(),
              "local_seconds": {str(t): s for t, s in local.items()},
              "generated_local_seconds": generated_local, "clusters": [],
              "machine": _machine()}
    for w in workers:
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster, Client(cluster) as client:
            for mode in ("shipped", "generated"):
                c = cluster_speeds(scene, client, o, d, tmax, query, chunks, repeat, mode)
                c["workers"] = w
                c.update(fit_overhead(c["rows"], len(o), w))
                result["clusters"].append(c)
    return result


def plan(result: dict, total_rays: float = 1e9, nodes: int = 32, cores_per_node: int = 32,
         overhead_share: float = 0.02, chunks_per_node: int = 4,
         max_chunk: int = 1 << 24) -> dict:
    """What a run of total_rays on nodes x cores_per_node needs (one worker per node with one
    Dask thread, each chunk on all its cores), from this machine's in-process cost per ray on
    one core and the per-chunk overhead fitted on the cluster with rays made on the workers.
    The chunk is the smallest that keeps the overhead below overhead_share of a chunk's time,
    but no larger than gives each node chunks_per_node chunks (fewer leave nodes idle at the
    end), nor than max_chunk (2^24 rays: some 750 MB of rays and hits in a worker's memory);
    the bytes per chunk are those it would ship if its rays came from the client (in:
    origin, direction, tmax; out: t, prim, u, v or a flag), which a large run avoids."""
    fitted = max((c for c in result["clusters"] if c.get("mode", "generated") == "generated"),
                 key=lambda c: c["workers"])
    per_ray_core = result["local_seconds"]["1"] / result["rays"]  # one core's seconds per ray
    per_chunk = max(fitted["per_chunk_seconds"], 0.0)
    per_ray_node = per_ray_core / cores_per_node
    for_overhead = per_chunk * (1 - overhead_share) / overhead_share / per_ray_node
    for_balance = total_rays / (nodes * chunks_per_node)
    chunk = int(max(1 << 16, min(for_overhead, for_balance, max_chunk)))
    in_bytes, out_bytes = 28, (16 if result["query"] == "intersect" else 1)
    chunk_seconds = chunk * per_ray_node + per_chunk
    chunks = int(np.ceil(total_rays / chunk))
    seconds = int(np.ceil(chunks / nodes)) * chunk_seconds
    ideal = total_rays * per_ray_core / (nodes * cores_per_node)
    return {"total_rays": total_rays, "nodes": nodes, "cores_per_node": cores_per_node,
            "per_ray_core_seconds": per_ray_core, "per_chunk_seconds": per_chunk,
            "chunk": chunk, "chunks": chunks, "bytes_in_per_chunk": chunk * in_bytes,
            "bytes_out_per_chunk": chunk * out_bytes, "chunk_seconds": chunk_seconds,
            "seconds": seconds, "ideal_seconds": ideal, "efficiency": ideal / seconds,
            "shipped_mbytes_per_s_per_node": (in_bytes + out_bytes) * chunk / chunk_seconds / 1e6}


def format_distributed(result: dict) -> str:
    local = result["local_seconds"]
    n = result["rays"]
    lines = [f"{result['mesh']} ({result['triangles']:,} triangles), {n:,} {result['kind']} "
             f"rays ({result['query']}, {result['hit_share']:.0%} hit), median of "
             f"{result['repeat']}; in-process: " +
             ", ".join(f"{t} thread(s) {n / s / 1e6:.2f} Mrays/s" for t, s in local.items())]
    best_local = n / min(local.values()) / 1e6
    generated_local = result.get("generated_local_seconds", {})
    for c in result["clusters"]:
        mode = c.get("mode", "shipped")
        how = ("rays shipped from the client, hits back" if mode == "shipped" else
               "rays made on the workers, hit counts back")
        lines.append(f"LocalCluster, {c['workers']} worker process(es) x 1 Dask thread, {how}: "
                     f"scene shipped in {c['ship_seconds'] * 1e3:.0f} ms "
                     f"({c['shipped_bytes'] / 2**20:.1f} MiB); fit: "
                     f"{c['per_ray_seconds'] * 1e9:.0f} ns per ray per worker, "
                     f"{c['per_chunk_seconds'] * 1e3:.2f} ms per chunk")
        lines.append(f"  {'chunk':>9}{'chunks':>8}{'Mrays/s':>10}{'vs in-process':>15}")
        for r in c["rows"]:
            base = best_local
            if mode == "generated" and str(r["chunk"]) in generated_local:
                base = n / generated_local[str(r["chunk"])] / 1e6
            lines.append(f"  {r['chunk']:>9,}{r['chunks']:>8}{r['mrays']:>10.2f}"
                         f"{r['mrays'] / base:>15.2f}")
    for total in (1e9, 1e10):
        lines.append(_plan_line(plan(result, total)))
    return "\n".join(lines)


def _plan_line(p: dict) -> str:
    return (f"plan for {p['total_rays']:.0e} rays on {p['nodes']} nodes x "
            f"{p['cores_per_node']} cores (one worker per node, --nthreads 1), at "
            f"{p['per_ray_core_seconds'] * 1e9:.0f} ns per ray per core (in-process, here) and "
            f"{p['per_chunk_seconds'] * 1e3:.1f} ms per chunk (the fit above, rays made on the "
            f"workers): chunks of {p['chunk']:,} rays, {p['chunks']:,} chunks of "
            f"{p['chunk_seconds'] * 1e3:.0f} ms, {p['seconds']:.2f} s against "
            f"{p['ideal_seconds']:.2f} s ideal (efficiency {p['efficiency']:.0%}); shipped "
            f"from a client instead, each chunk would carry "
            f"{p['bytes_in_per_chunk'] / 2**20:.0f} MiB in and "
            f"{p['bytes_out_per_chunk'] / 2**20:.0f} MiB out, "
            f"{p['shipped_mbytes_per_s_per_node']:.0f} MB/s per node")


def main(argv: Any = None) -> int:
    import argparse
    import json
    from pathlib import Path

    from ..io import load

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", help="a mesh file or a bundled scene name")
    parser.add_argument("--rays", type=int, default=1 << 21)
    parser.add_argument("--kind", default="random")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--chunks", default=",".join(map(str, CHUNKS)))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", type=Path, help="also write the result here")
    args = parser.parse_args(argv)
    result = run_distributed_bench(
        load(args.scene), args.rays, [int(w) for w in args.workers.split(",")],
        [int(c) for c in args.chunks.split(",")], args.repeat, Path(args.scene).stem,
        args.kind)
    print(format_distributed(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
