"""Ray queries over a Dask cluster against the same queries in-process: throughput, the cost
of shipping the scene, and the overhead per chunk.

On a LocalCluster of 1 and 2 worker processes (one Dask thread each, each query on its
worker's share of the cores), the benchmark's rays of one kind are traced at several chunk
sizes, from numpy arrays on the client: every chunk's rays travel to a worker and its hits
back, the worst case (rays made on the workers ship only the hits). Each time is the median
of `repeat` runs. A least-squares fit of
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


def cluster_speeds(scene, client, origins, directions, tmax, query: str = "intersect",
                   chunks=CHUNKS, repeat: int = 3) -> dict:
    """Seconds per run of the rays through client at each chunk size (numpy rays shipped from
    the client), with the scene's ship time and size."""
    from ..distributed import distribute

    start = time.perf_counter()
    remote = distribute(scene, client)
    client.run(lambda: None)  # the broadcast is done when every worker answers
    ship_seconds = time.perf_counter() - start
    kind = "shadow" if query == "occluded" else "closest"
    rows = []
    try:
        for chunk in chunks:
            remote.chunk = int(chunk)
            seconds = _median_seconds(lambda: _query(remote, kind, origins, directions,
                                                     tmax).compute(), repeat)
            rows.append({"chunk": int(chunk), "chunks": -(-len(origins) // int(chunk)),
                         "seconds": seconds, "mrays": len(origins) / seconds / 1e6})
    finally:
        remote.close()
    return {"ship_seconds": ship_seconds, "shipped_bytes": remote.shipped.nbytes,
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
    hit = rs.trace(scene)
    share = float((hit.hit if query == "intersect" else hit).mean())
    result = {"mesh": name, "triangles": mesh.triangle_count, "kind": kind, "query": query,
              "rays": len(o), "hit_share": share, "repeat": repeat, "cores": cores(),
              "local_seconds": {str(t): s for t, s in local.items()}, "clusters": [],
              "machine": _machine()}
    for w in workers:
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            c = cluster_speeds(scene, client, o, d, tmax, query, chunks, repeat)
            c["workers"] = w
            c.update(fit_overhead(c["rows"], len(o), w))
            result["clusters"].append(c)
    return result


def plan(result: dict, total_rays: float = 1e9, nodes: int = 32, cores_per_node: int = 32,
         overhead_share: float = 0.02) -> dict:
    """What a run of total_rays on nodes x cores_per_node needs, from the measured per-ray
    cost (scaled by cores, at this machine's per-core speed) and per-chunk overhead: the
    smallest chunk that keeps the overhead below overhead_share of a chunk's time, the bytes
    each chunk ships (rays in: origin, direction, tmax; hits out: t, prim, u, v), and the
    expected efficiency against the in-process rate on as many cores."""
    fitted = max(result["clusters"], key=lambda c: c["workers"])
    per_ray_core = fitted["per_ray_seconds"]          # one core's seconds per ray
    per_chunk = max(fitted["per_chunk_seconds"], 0.0)  # fixed seconds per chunk
    threads = cores_per_node  # one worker per node, one Dask thread: a chunk gets every core
    chunk = int(np.ceil(per_chunk * (1 - overhead_share) / overhead_share
                        / (per_ray_core / threads)))
    chunk = max(chunk, 1 << 16)
    in_bytes, out_bytes = 28, (16 if result["query"] == "intersect" else 1)
    chunk_seconds = chunk * per_ray_core / threads + per_chunk
    chunks = total_rays / chunk
    seconds = chunks * chunk_seconds / nodes
    ideal = total_rays * per_ray_core / (nodes * cores_per_node)
    return {"total_rays": total_rays, "nodes": nodes, "cores_per_node": cores_per_node,
            "chunk": chunk, "chunks": chunks, "bytes_in_per_chunk": chunk * in_bytes,
            "bytes_out_per_chunk": chunk * out_bytes, "chunk_seconds": chunk_seconds,
            "seconds": seconds, "efficiency": ideal / seconds,
            "network_mbytes_per_s_per_node": (in_bytes + out_bytes) * chunk / chunk_seconds / 1e6}


def format_distributed(result: dict) -> str:
    local = result["local_seconds"]
    n = result["rays"]
    lines = [f"{result['mesh']} ({result['triangles']:,} triangles), {n:,} {result['kind']} "
             f"rays ({result['query']}, {result['hit_share']:.0%} hit), median of "
             f"{result['repeat']}; in-process: " +
             ", ".join(f"{t} thread(s) {n / s / 1e6:.2f} Mrays/s" for t, s in local.items())]
    best_local = n / min(local.values()) / 1e6
    for c in result["clusters"]:
        lines.append(f"LocalCluster, {c['workers']} worker process(es) x 1 Dask thread: scene "
                     f"shipped in {c['ship_seconds'] * 1e3:.0f} ms "
                     f"({c['shipped_bytes'] / 2**20:.1f} MiB); fit: "
                     f"{c['per_ray_seconds'] * 1e9:.0f} ns per ray per worker, "
                     f"{c['per_chunk_seconds'] * 1e3:.2f} ms per chunk")
        lines.append(f"  {'chunk':>9}{'chunks':>8}{'Mrays/s':>10}{'vs in-process':>15}")
        for r in c["rows"]:
            lines.append(f"  {r['chunk']:>9,}{r['chunks']:>8}{r['mrays']:>10.2f}"
                         f"{r['mrays'] / best_local:>15.2f}")
    p = plan(result)
    lines.append(f"plan for {p['total_rays']:.0e} rays on {p['nodes']} nodes x "
                 f"{p['cores_per_node']} cores (one worker per node, --nthreads 1): chunks of "
                 f"{p['chunk']:,} rays ({p['bytes_in_per_chunk'] / 2**20:.1f} MiB in, "
                 f"{p['bytes_out_per_chunk'] / 2**20:.1f} MiB out), {p['chunks']:,.0f} chunks "
                 f"of {p['chunk_seconds'] * 1e3:.0f} ms, {p['seconds']:.1f} s, efficiency "
                 f"{p['efficiency']:.0%}, {p['network_mbytes_per_s_per_node']:.0f} MB/s per node")
    return "\n".join(lines)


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
