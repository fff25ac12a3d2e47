"""Ray queries past one machine, on a Dask cluster (the `[distributed]` extra).

    from dask.distributed import Client
    import hitscan, hitscan.distributed

    client = Client("tcp://scheduler:8786")          # or a LocalCluster, or any deployment
    scene = hitscan.build(mesh)
    remote = hitscan.distributed.distribute(scene, client)   # shipped once to every worker
    hits = remote.intersect(origins, directions)     # dask arrays in, dask arrays out
    t = hits.t.compute()                             # or hits.compute() -> hitscan.Hits
    vf = hitscan.view_factors(scene, groups, client=client)  # the single-machine result

The scene travels once: pickled in the saved-scene format (the built tree, not a rebuild;
structures with no stored tree are rebuilt where they land), broadcast to every worker and
kept in its memory until released. Queries run chunk by chunk (`blockwise`) over dask
arrays of rays or points, in the caller's order; each chunk's query runs on as many threads
as its worker has cores per Dask thread (see task_threads). A lost worker's chunks are
recomputed by Dask, from the copies of the scene on the others.
"""

from __future__ import annotations

import os
import pickle

import numpy as np

from ._core import HitscanError
from ._optional import require

#: Rays (or points) per chunk when numpy arrays are given: large enough that the per-chunk
#: overhead (docs/results/distributed.txt) is a few per cent of the query's time.
DEFAULT_CHUNK = 1 << 18


def _dask():
    require("dask", "hitscan.distributed")
    require("distributed", "hitscan.distributed")
    import dask.array as da

    return da


_THREADS: dict = {}  # worker address -> its queries' thread count, found once per process


def task_threads() -> int:
    """Threads for one query on the worker running it: the worker's `threads` resource when
    it declares one (dask-worker --resources threads=N); else its machine's usable cores
    over the Dask threads of every worker on that machine (a machine's one worker started
    with --nthreads 1 gives each query all the cores; the default, as many Dask threads as
    cores, one each; two one-thread workers on two cores, one each). 0 (all cores) outside a
    worker."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return 0
    if worker.address in _THREADS:
        return _THREADS[worker.address]
    declared = (worker.state.total_resources or {}).get("threads")
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    if declared:
        threads = max(1, int(declared))
    else:
        dask_threads = worker.state.nthreads
        try:  # the Dask threads of every worker on this host, from the scheduler, once
            host = worker.address.rsplit(":", 1)[0]
            info = worker.client.scheduler_info(n_workers=-1)["workers"]
            dask_threads = sum(w["nthreads"] for a, w in info.items()
                               if a.rsplit(":", 1)[0] == host) or dask_threads
        except Exception:  # noqa: BLE001 - the worker's own count is a fine fallback
            pass
        threads = max(1, cores // max(1, dask_threads))
    _THREADS[worker.address] = threads
    return threads


class _Rebuilt:
    """A scene whose saved format cannot travel: its mesh and options, built on first use in
    the worker that holds this object (and kept there)."""

    def __init__(self, scene):
        self.vertices, self.faces = scene.mesh.vertices, scene.mesh.faces
        self.options = dict(scene.options)
        self._scene = None

    def __getstate__(self):
        return {"vertices": self.vertices, "faces": self.faces, "options": self.options}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._scene = None

    def get(self):
        if self._scene is None:
            from .api import build

            options = {k: v for k, v in self.options.items() if k != "threads"}
            self._scene = build(self.vertices, self.faces, **options)
        return self._scene


def _local(obj):
    return obj.get() if isinstance(obj, _Rebuilt) else obj


class Shipped:
    """An object broadcast to every worker of a client (ship()), kept in their memory until
    release()."""

    def __init__(self, client, future, nbytes: int, rebuilt: bool):
        self.client, self.future, self.nbytes, self.rebuilt = client, future, nbytes, rebuilt

    def release(self) -> None:
        if self.future is not None:
            self.future.release()
            self.future = None


def ship(client, obj) -> Shipped:
    """Broadcasts obj to every worker of client, once. A hitscan.Scene (or an object holding
    one, e.g. view factors' context) travels in the saved format; a scene whose format
    cannot be written is sent as its mesh and options and rebuilt on the workers. Anything
    that cannot be pickled raises HitscanError naming why."""
    from .api import Scene

    _dask()
    try:
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        rebuilt = False
    except HitscanError:
        if not isinstance(obj, Scene):
            raise
        obj, rebuilt = _Rebuilt(obj), True
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # pickle raises many kinds
        raise HitscanError(f"distribute(): a {type(obj).__name__} cannot be shipped to the "
                           f"workers ({type(exc).__name__}: {exc}); expected a hitscan.Scene "
                           "or a picklable object") from None
    if not client.scheduler_info().get("workers"):
        raise HitscanError("distribute(): the client's cluster has no workers")
    # The pickled bytes travel, not the object: distributed pickles it once, not per worker.
    future = client.scatter(_Pickled(data), broadcast=True, hash=False)
    return Shipped(client, future, len(data), rebuilt)


class _Pickled:
    """Bytes that unpickle into their object once, when they reach a worker."""

    def __init__(self, data: bytes):
        self.data = data

    def __reduce__(self):
        return (pickle.loads, (self.data,))


def run_blocks(client, shipped: Shipped, fn, specs):
    """fn(object, spec, threads) for each spec on the workers holding shipped's object; yields
    the results in the order of specs (all submitted at once)."""
    futures = client.map(_run_block, [shipped.future] * len(specs), [fn] * len(specs), specs,
                         pure=False)
    try:
        for f in futures:
            yield f.result()
    finally:
        for f in futures:
            f.release()


def _run_block(obj, fn, spec):
    return fn(_local(obj), spec, task_threads())


# --------------------------------------------------------------------------- queries


class DaskHits:
    """Closest hits as dask arrays of one computation (t, prim, u, v, and instance for an
    instanced scene: each (N,), fields of one structured array per chunk); compute() returns
    a hitscan.Hits (InstanceHits)."""

    def __init__(self, records, scene):
        self.records = records
        self.t, self.prim, self.u, self.v = (records[f] for f in ("t", "prim", "u", "v"))
        self.instance = records["instance"] if "instance" in records.dtype.names else None
        self._scene = scene

    def compute(self):
        from .api import Hits

        r = self.records.compute()
        t, prim, u, v = (r[f].copy() for f in ("t", "prim", "u", "v"))
        if self.instance is not None:
            from .instances import InstanceHits

            return InstanceHits(t, prim, r["instance"].copy(), u, v, self._scene)
        return Hits(t, prim, u, v, mesh=self._scene.mesh)


class DaskClosestPoints:
    """Closest points as dask arrays (point (N, 3), prim, u, v, distance); compute() returns
    a hitscan.ClosestPoints."""

    def __init__(self, records, mesh):
        self.records = records
        self.point = records["point"]
        self.prim, self.u, self.v, self.distance = (records[f] for f in
                                                    ("prim", "u", "v", "distance"))
        self._mesh = mesh

    def compute(self):
        from .surface import ClosestPoints

        r = self.records.compute()
        return ClosestPoints(r["point"].copy(), r["prim"].copy(), r["u"].copy(), r["v"].copy(),
                             r["distance"].copy(), self._mesh)


class DaskHitList:
    """Every hit of every ray, chunk by chunk: counts is an (N,) dask array of hits per ray;
    compute() gathers the chunks in ray order into one hitscan.HitList."""

    def __init__(self, chunks, counts, mesh):
        self._chunks = chunks  # delayed (offsets, t, prim, u, v) per chunk, in order
        self.counts = counts
        self._mesh = mesh

    def compute(self):
        import dask

        from .surface import HitList

        parts = dask.compute(*self._chunks)
        offsets = [np.zeros(1, np.int64)]
        base = 0
        for p in parts:
            offsets.append(p[0][1:] + base)
            base += int(p[0][-1])
        t, prim, u, v = (np.concatenate([p[k] for p in parts]) for k in range(1, 5))
        return HitList(np.concatenate(offsets), t, prim, u, v, self._mesh)


HIT_DTYPE = np.dtype([("t", np.float32), ("prim", np.int32), ("u", np.float32),
                      ("v", np.float32)])
INSTANCE_HIT_DTYPE = np.dtype([("t", np.float32), ("prim", np.int32), ("instance", np.int32),
                               ("u", np.float32), ("v", np.float32)])
POINT_DTYPE = np.dtype([("point", np.float32, (3,)), ("prim", np.int32), ("u", np.float32),
                        ("v", np.float32), ("distance", np.float32)])


def _rows(da, name: str, value, chunk: int):
    """(N, 3) dask array, one chunk along the columns."""
    arr = value if isinstance(value, da.Array) else da.from_array(np.asarray(value),
                                                                   chunks=(chunk, 3))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise HitscanError(f"distributed: {name} has shape {arr.shape}; expected (N, 3)")
    return arr.rechunk({1: 3})


def _per_ray(da, name: str, value, like):
    """A scalar as is, or an (N,) array chunked as like's rows."""
    if np.ndim(value) == 0 and not isinstance(value, da.Array):
        return value
    arr = value if isinstance(value, da.Array) else da.from_array(np.asarray(value))
    if arr.shape != (like.shape[0],):
        raise HitscanError(f"distributed: {name} has shape {arr.shape}; expected a scalar or "
                           f"({like.shape[0]},)")
    return arr.rechunk((like.chunks[0],))


def _hits_block(o, d, t0, t1, scene, include_start, exclude):
    scene = _local(scene)
    if hasattr(scene, "transforms"):  # Instances: hits name their instance too
        h = scene.intersect(o, d, _flat(t0), _flat(t1), threads=task_threads(),
                            include_start=include_start)
        out = np.empty(len(h), INSTANCE_HIT_DTYPE)
        out["instance"] = h.instance
    else:
        h = scene.intersect(o, d, _flat(t0), _flat(t1), threads=task_threads(),
                            include_start=include_start, exclude_prim=_flat(exclude))
        out = np.empty(len(h), HIT_DTYPE)
    out["t"], out["prim"], out["u"], out["v"] = h.t, h.prim, h.u, h.v
    return out


def _occluded_block(o, d, t0, t1, scene, exclude):
    scene = _local(scene)
    if hasattr(scene, "transforms"):
        return scene.occluded(o, d, _flat(t0), _flat(t1), threads=task_threads())
    return scene.occluded(o, d, _flat(t0), _flat(t1), threads=task_threads(),
                          exclude_prim=_flat(exclude))


def _visible_block(p, q, scene, eps):
    return _local(scene).visible(p, q, eps=eps, threads=task_threads())


def _points_block(p, scene, max_distance):
    c = _local(scene).closest_points(p, max_distance, threads=task_threads())
    out = np.empty(len(c), POINT_DTYPE)
    out["point"], out["prim"], out["u"], out["v"], out["distance"] = (
        c.point, c.prim, c.u, c.v, c.distance)
    return out


def _all_block(o, d, t0, t1, scene, max_hits, dedup, include_start):
    """A chunk's HitList as plain arrays (offsets, t, prim, u, v): its mesh stays behind."""
    h = _local(scene).intersect_all(o, d, _flat(t0), _flat(t1), max_hits=max_hits,
                                    dedup=dedup, threads=task_threads(),
                                    include_start=include_start)
    return h.offsets, h.t, h.prim, h.u, h.v


def _by_ray(fn, dtype, *args):
    """fn over the chunks of rays: (N, 3) arrays indexed by ray and column, (N,) arrays by
    ray, anything else (scalars, the shipped scene's future) passed to every chunk. (Not
    map_blocks: it lines up an (N,) array with the columns of an (N, 3) one.)"""
    da = _dask()
    pairs = []
    for a in args:
        if isinstance(a, da.Array):
            pairs += [a, "ij" if a.ndim == 2 else "i"]
        else:
            pairs += [a, None]
    return da.blockwise(fn, "i", *pairs, dtype=dtype, concatenate=True,
                        meta=np.empty(0, dtype))


def _flat(x):
    return x if x is None or np.ndim(x) == 0 else np.asarray(x)


class DistributedScene:
    """A scene (hitscan.Scene, or hitscan.Instances for intersect, occluded and visible)
    shipped to every worker of a Dask client (distribute()); its queries take numpy or dask
    arrays and return dask arrays, in the order of the rays given."""

    def __init__(self, scene, client, chunk: int = DEFAULT_CHUNK):
        from .api import Scene
        from .instances import Instances

        if not isinstance(scene, (Scene, Instances)):
            raise HitscanError(f"distribute(): scene is a {type(scene).__name__}; expected a "
                               "hitscan.Scene (hitscan.build) or hitscan.Instances")
        self.scene, self.client, self.chunk = scene, client, int(chunk)
        self.instanced = isinstance(scene, Instances)
        self.shipped = ship(client, scene)

    def _single(self, where: str) -> None:
        if self.instanced:
            raise HitscanError(f"distributed {where}: not for instanced scenes (intersect, "
                               "occluded and visible are)")
        return None

    def _no_exclusion(self, exclude_prim) -> None:
        if self.instanced and exclude_prim is not None:
            raise HitscanError("distributed: exclude_prim names no instance; instanced scenes "
                               "take no exclusion here")

    def _arg(self):
        if self.shipped.future is None:
            raise HitscanError("distributed: this scene was released (close())")
        return self.shipped.future

    def _rays(self, origins, directions, tmin, tmax):
        da = _dask()
        o = _rows(da, "origins", origins, self.chunk)
        d = _rows(da, "directions", directions, self.chunk).rechunk(o.chunks)
        return da, o, d, _per_ray(da, "tmin", tmin, o), _per_ray(da, "tmax", tmax, o)

    def intersect(self, origins, directions, tmin=0.0, tmax=np.inf, *,
                  include_start: bool = False, exclude_prim=None) -> DaskHits:
        """Closest hits, as Scene.intersect, over the cluster."""
        self._no_exclusion(exclude_prim)
        da, o, d, t0, t1 = self._rays(origins, directions, tmin, tmax)
        ex = None if exclude_prim is None else _per_ray(da, "exclude_prim", exclude_prim, o)
        records = _by_ray(_hits_block, INSTANCE_HIT_DTYPE if self.instanced else HIT_DTYPE, o,
                          d, t0, t1, self._arg(), bool(include_start), ex)
        return DaskHits(records, self.scene)

    def occluded(self, origins, directions, tmin=0.0, tmax=np.inf, *, exclude_prim=None):
        """(N,) dask bool array, as Scene.occluded."""
        self._no_exclusion(exclude_prim)
        da, o, d, t0, t1 = self._rays(origins, directions, tmin, tmax)
        ex = None if exclude_prim is None else _per_ray(da, "exclude_prim", exclude_prim, o)
        return _by_ray(_occluded_block, np.bool_, o, d, t0, t1, self._arg(), ex)

    def visible(self, p, q, *, eps: float = 1e-6):
        """(N,) dask bool array, as Scene.visible."""
        da = _dask()
        pp = _rows(da, "p", p, self.chunk)
        qq = _rows(da, "q", q, self.chunk).rechunk(pp.chunks)
        return _by_ray(_visible_block, np.bool_, pp, qq, self._arg(), float(eps))

    def closest_points(self, points, max_distance: float = np.inf) -> DaskClosestPoints:
        """Closest points, as Scene.closest_points."""
        self._single("closest_points()")
        da = _dask()
        pp = _rows(da, "points", points, self.chunk)
        records = _by_ray(_points_block, POINT_DTYPE, pp, self._arg(), float(max_distance))
        return DaskClosestPoints(records, self.scene.mesh)

    def intersect_all(self, origins, directions, tmin=0.0, tmax=np.inf, *,
                      max_hits: int | None = None, dedup: str = "shared",
                      include_start: bool = False) -> DaskHitList:
        """Every hit of every ray, as Scene.intersect_all, chunk by chunk (DaskHitList)."""
        import dask

        self._single("intersect_all()")
        da, o, d, t0, t1 = self._rays(origins, directions, tmin, tmax)
        arrays = [a.to_delayed().ravel() if isinstance(a, da.Array) else None
                  for a in (o, d, t0, t1)]
        scene = self._arg()
        chunks = []
        for k in range(len(o.chunks[0])):
            parts = [a[k] if a is not None else v for a, v in zip(arrays, (o, d, t0, t1))]
            chunks.append(dask.delayed(_all_block, pure=True)(*parts, scene, max_hits,
                                                               dedup, bool(include_start)))
        counts = da.concatenate([
            da.from_delayed(dask.delayed(lambda h: np.diff(h[0]))(c), (n,), np.int64)
            for c, n in zip(chunks, o.chunks[0])]) if chunks else da.zeros(0, np.int64)
        return DaskHitList(chunks, counts, self.scene.mesh)

    def close(self) -> None:
        """Releases the workers' copies of the scene."""
        self.shipped.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self) -> str:
        return (f"hitscan.distributed.DistributedScene({self.scene!r}, "
                f"{self.shipped.nbytes / 2**20:.1f} MiB shipped)")


def distribute(scene, client=None, chunk: int = DEFAULT_CHUNK) -> DistributedScene:
    """scene shipped once to every worker of client (default: the current Dask client), for
    queries over dask arrays in chunks of `chunk` rays where numpy arrays are given."""
    _dask()
    if client is None:
        from distributed import get_client

        try:
            client = get_client()
        except ValueError:
            raise HitscanError("distribute(): no Dask client; pass client= or create one "
                               "(dask.distributed.Client)") from None
    return DistributedScene(scene, client, chunk)
