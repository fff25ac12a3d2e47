"""hitscan.bench: the benchmark (this module: the timing harness and the peers), with
`hitscan.bench.stats` (tree quality per structure, `hitscan stats`) and
`hitscan.bench.cost_model` (the SAH's predictions against the clock, `hitscan plot cost`).
Its ray sets come from hitscan.render.rays (camera, shadow, diffuse and random rays).

Timing harness: build time and MRays/s per structure and ray kind, agreement with naive,
and peers measured side by side on the same rays in the same run (docs/benchmarks.md); next
to them each tree's SAH cost and EPO, and the work per ray it predicts against the work
counted (nodes visited, triangles tested) in one extra, untimed run of each ray kind.

Peers (`compare=`): "embree" is Embree 4 through embreex (a serial loop holding the GIL: 1 thread)
and Embree 3 through the C++ driver bench/embree3_peer.cpp (`hitscan_embree3_peer`: one ray
at a time and 16-ray packets, at every thread count measured, at each build quality asked);
"mitsuba" is Mitsuba 3's llvm_ad_rgb variant; "tinybvh" is tinybvh's BVH4_CPU and BVH8_CPU
through bench/tinybvh_peer.cpp (`hitscan_tinybvh_peer`: single rays, BuildHQ and Build). A
peer that is not installed or not built is reported as not measured, with the reason; the
bench goes on without it.

    result = run_bench(hitscan.load("bunny"), compare=["embree", "tinybvh"])
    print(format_tables(result))

Every table also gives, per ray kind, the share of the rays that enter the scene's root box
and the share that hit: misses are cheap for everyone, so a speed on rays that mostly miss
says little. Speed claims are ratios within one run: the machines are shared and drift.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import __version__
from .._core import HitscanError
from .._optional import require
from ..api import Hits, build, structures as registered_structures
from ..render.camera import make_camera, resolve_viewpoint
from ..render.rays import KINDS, make_rays, strided_index
from .stats import build_kwargs, costs_text, parse_structure, quality

#: naive is timed on at most this many ray-triangle pairs per ray kind, to keep runs short.
NAIVE_PAIRS = 1e8
#: Rays per kind compared against naive (a fixed strided subset).
AGREE_RAYS = 1000
#: Relative tolerance on t for two hits to count as the same.
T_RTOL = 1e-4
#: Default structures leave naive out above this many triangles (it is O(rays x triangles)).
NAIVE_MAX_TRIANGLES = 100_000

EMBREE = "embree"  # the embreex row's structure name (and the --compare name of both Embrees)
EMBREE3 = "embree3"
EMBREE3_MODES = ("single", "packet16")
EMBREE3_QUALITIES = ("low", "medium", "high")
MITSUBA = "mitsuba"
TINYBVH = "tinybvh"
#: tinybvh's layouts and builds the driver measures (its modes are LAYOUT.BUILD).
TINYBVH_LAYOUTS = ("bvh4_cpu", "bvh8_cpu")
TINYBVH_BUILDS = ("hq", "plain")
#: What compare= accepts.
PEERS = (EMBREE, MITSUBA, TINYBVH)
#: The drivers' names and the environment variables that point at them.
EMBREE3_DRIVER = "hitscan_embree3_peer"
TINYBVH_DRIVER = "hitscan_tinybvh_peer"
DRIVER_ENV = {EMBREE3_DRIVER: "HITSCAN_EMBREE3_PEER", TINYBVH_DRIVER: "HITSCAN_TINYBVH_PEER"}
#: Where a driver is looked for (under the current directory or the source tree) when its
#: environment variable is not set.
DRIVER_BUILD_DIR = Path("build") / "release" / "bench"
EMBREE3_BUILD_PATH = DRIVER_BUILD_DIR / EMBREE3_DRIVER
#: tinybvh's header, where bench/CMakeLists.txt looks for it by default (HITSCAN_TINYBVH_DIR).
TINYBVH_HEADER = Path("..") / "shared" / "peers" / "tinybvh" / "tiny_bvh.h"


def embree3_structure(quality: str, mode: str) -> str:
    """The structure name of an Embree 3 driver row: embree3.QUALITY.MODE."""
    return f"{EMBREE3}.{quality}.{mode}"


def tinybvh_structure(mode: str) -> str:
    """The structure name of a tinybvh driver row: tinybvh.LAYOUT.BUILD."""
    return f"{TINYBVH}.{mode}"


def peer_label(structure: str) -> str:
    """A peer row's label in tables: "embree (embreex)", "embree3 high packet16", "mitsuba",
    "tinybvh bvh8_cpu hq"; other names unchanged."""
    if structure == EMBREE:
        return "embree (embreex)"
    if structure.startswith((EMBREE3 + ".", TINYBVH + ".")):
        return structure.replace(".", " ")
    return structure


MITSUBA_VARIANT = "llvm_ad_rgb"


def default_structures(mesh) -> list[str]:
    """Every registered structure, without naive on meshes over NAIVE_MAX_TRIANGLES."""
    names = registered_structures()
    if mesh.triangle_count > NAIVE_MAX_TRIANGLES:
        names = [n for n in names if n != "naive"]
    return names


def cores() -> int:
    """Cores this process may run on: what threads=0 means."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _median_seconds(fn, repeat: int, warmup: bool = True) -> float:
    if warmup:
        fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


class EmbreePeer:
    """Embree 4 through embreex: a serial loop over the rays holding the GIL (1 thread)."""

    def __init__(self, mesh):
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        self.scene = rtcs.EmbreeScene()
        TriangleMesh(self.scene, np.ascontiguousarray(mesh.vertices, np.float32),
                     np.ascontiguousarray(mesh.faces, np.int32))
        # Embree builds lazily on the first query: one ray forces the build into the timing.
        self.scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32))

    def trace(self, rs):
        """Like RaySet.trace. Embree's tnear is fixed at 0, which is every RaySet's tmin;
        dists (tfar) is overwritten in place, hence the copy."""
        if rs.query == "occluded":
            return self.scene.run(rs.origins, rs.directions, dists=rs.tmax.copy(),
                                  query="OCCLUDED") == 0  # 0: hit, -1: miss
        r = self.scene.run(rs.origins, rs.directions, dists=rs.tmax.copy(), output=1)
        prim = r["primID"].astype(np.int32)
        t = np.where(prim >= 0, r["tfar"], np.float32(np.inf)).astype(np.float32)
        return Hits(t, prim, r["u"], r["v"])


def embree_status() -> tuple[bool, str]:
    """(available, version or the reason it is not)."""
    try:
        import embreex  # noqa: F401
        from embreex import rtcore_scene  # noqa: F401
    except Exception as exc:  # ImportError, or a broken shared library
        return False, f"embreex is not importable ({type(exc).__name__}: {exc}); pip install embreex"
    try:
        from importlib.metadata import version
        return True, version("embreex")
    except Exception:
        return True, "unknown"


# --- Embree 3: the C++ driver bench/embree3_peer.cpp ------------------------------------------

def _source_tree() -> Path | None:
    """The source checkout this package was loaded from (python/hitscan/bench/../../..), if it
    is one."""
    tree = Path(__file__).resolve().parents[3]
    if (tree / "CMakeLists.txt").is_file() and (tree / "bench").is_dir():
        return tree
    return None


def find_driver(driver: str, build_hint: str) -> tuple[Path | None, str]:
    """(path of a bench driver, "") or (None, why not): $DRIVER_ENV[driver] if set (and then
    only it), else build/release/bench/DRIVER under the current directory or the source tree
    this package was loaded from. build_hint: what building it needs, for the reason."""
    env_name = DRIVER_ENV[driver]
    env = os.environ.get(env_name)
    if env:
        p = Path(env)
        if p.is_file() and os.access(p, os.X_OK):
            return p, ""
        return None, f"{env_name}={env} is not an executable file"
    places = [Path.cwd() / DRIVER_BUILD_DIR / driver]
    tree = _source_tree()
    if tree is not None:
        places.append(tree / DRIVER_BUILD_DIR / driver)
    places = list(dict.fromkeys(places))
    for p in places:
        if p.is_file() and os.access(p, os.X_OK):
            return p, ""
    return None, (f"{driver} not built (looked in ${env_name}, "
                  + ", ".join(str(p) for p in places) + f"); {build_hint}, then cmake --preset "
                  f"release && cmake --build --preset release --target {driver}")


def embree3_driver() -> tuple[Path | None, str]:
    """(path of hitscan_embree3_peer, "") or (None, why not); see find_driver."""
    return find_driver(EMBREE3_DRIVER, "it needs libembree-dev")


def tinybvh_driver() -> tuple[Path | None, str]:
    """(path of hitscan_tinybvh_peer, "") or (None, why not); see find_driver. Where the driver
    is missing, says whether tinybvh's header is missing too."""
    path, why = find_driver(TINYBVH_DRIVER, "it needs tinybvh's tiny_bvh.h (cmake "
                            f"-DHITSCAN_TINYBVH_DIR=FOLDER, default {TINYBVH_HEADER.parent})")
    tree = _source_tree()
    if path is None and tree is not None and not (tree / TINYBVH_HEADER).is_file():
        why = f"tinybvh's header is missing ({(tree / TINYBVH_HEADER).resolve()}); " + why
    return path, why


def _driver_version(path: Path) -> tuple[dict | None, str]:
    """(the driver's --version JSON, "") or (None, why it failed)."""
    try:
        p = subprocess.run([str(path), "--version"], capture_output=True, text=True, timeout=60)
        about = json.loads(p.stdout) if p.returncode == 0 else None
    except (OSError, subprocess.SubprocessError, ValueError) as exc:
        return None, f"{path} --version failed ({type(exc).__name__}: {exc})"
    if not isinstance(about, dict):
        err = (p.stderr.strip().splitlines() or [f"exit status {p.returncode}"])[-1]
        return None, f"{path} --version failed: {err}"
    about["driver"] = str(path)
    return about, ""


def embree3_status() -> tuple[bool, str, dict]:
    """(available, "Embree 3.13.5" or the reason it is not, the driver's --version JSON with
    its path under "driver")."""
    path, why = embree3_driver()
    if path is None:
        return False, why, {}
    about, why = _driver_version(path)
    if about is None:
        return False, why, {}
    return True, f"Embree {about.get('embree_version', '?')}", about


def tinybvh_status() -> tuple[bool, str, dict]:
    """(available, "tinybvh 1.6.7" or the reason it is not, the driver's --version JSON with
    its path under "driver"). BVH8_CPU needs AVX2 and FMA: without them it is not measured."""
    path, why = tinybvh_driver()
    if path is None:
        return False, why, {}
    about, why = _driver_version(path)
    if about is None:
        return False, why, {}
    if not about.get("cpu_avx2_fma"):
        return False, "this CPU lacks AVX2 or FMA, which tinybvh's BVH8_CPU needs", about
    return True, f"tinybvh {about.get('tinybvh_version', '?')}", about


def _write_mesh_file(path, mesh) -> None:
    v = np.ascontiguousarray(mesh.vertices, np.float32)
    f = np.ascontiguousarray(mesh.faces, np.int32)
    with open(path, "wb") as out:
        out.write(b"HSMESH01" + struct.pack("<QQ", len(v), len(f)))
        out.write(v.tobytes())
        out.write(f.tobytes())


def _write_rays_file(path, rs) -> None:
    with open(path, "wb") as out:
        out.write(b"HSRAYS01" + struct.pack("<QII", len(rs), int(rs.query == "occluded"), 0))
        for a in (rs.origins, rs.directions, rs.tmin, rs.tmax):
            out.write(np.ascontiguousarray(a, np.float32).tobytes())


def _read_hits_file(path, rs, driver: str):
    """A driver's answers for rs: Hits, or a bool array for occlusion."""
    n = len(rs)
    if rs.query == "occluded":
        got = np.fromfile(path, np.uint8, n)
        if len(got) != n:
            raise RuntimeError(f"{path}: {driver} wrote fewer answers than rays")
        return got != 0
    prim = np.fromfile(path, np.int32, n)
    rest = np.fromfile(path, np.float32, 3 * n, offset=4 * n)
    if len(prim) != n or len(rest) != 3 * n:
        raise RuntimeError(f"{path}: {driver} wrote fewer answers than rays")
    return Hits(rest[:n].copy(), prim, rest[n:2 * n].copy(), rest[2 * n:].copy())


def run_driver(driver, mesh, ray_sets: dict, thread_counts, repeat: int, options, modes):
    """Run a bench driver (embree3_peer, tinybvh_peer: the same command line and files) once
    on ray_sets (name -> RaySet) with its own options (a list of arguments): (its JSON,
    {name: {mode: answers}}) for the given modes. Raises RuntimeError with the driver's last
    error line if it fails."""
    name = Path(str(driver)).name
    with tempfile.TemporaryDirectory(prefix=f"{name}_") as tmp:
        tmp = Path(tmp)
        _write_mesh_file(tmp / "mesh.bin", mesh)
        cmd = [str(driver), "--mesh", str(tmp / "mesh.bin"), "--threads",
               ",".join(str(t) for t in thread_counts), "--repeat", str(int(repeat)),
               *options, "--hits", str(tmp)]
        for k, rs in ray_sets.items():
            _write_rays_file(tmp / f"{k}.rays", rs)
            cmd += ["--rays", f"{k}={tmp / f'{k}.rays'}"]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            err = (p.stderr.strip().splitlines() or [f"exit status {p.returncode}"])[-1]
            raise RuntimeError(f"{name} failed: {err}")
        out = json.loads(p.stdout)
        answers = {k: {m: _read_hits_file(tmp / f"{k}.{m}.hits", rs, name) for m in modes}
                   for k, rs in ray_sets.items()}
    return out, answers


def run_embree3(driver, mesh, ray_sets: dict, thread_counts, repeat: int,
                quality: str = "medium"):
    """The Embree 3 driver at one build quality, both modes: (its JSON, {name: {mode:
    answers}}), modes single and packet16."""
    return run_driver(driver, mesh, ray_sets, thread_counts, repeat, ["--quality", quality],
                      EMBREE3_MODES)


def run_tinybvh(driver, mesh, ray_sets: dict, thread_counts, repeat: int,
                layouts=TINYBVH_LAYOUTS, builds=TINYBVH_BUILDS):
    """The tinybvh driver: (its JSON, {name: {mode: answers}}), a mode per layout and build
    (bvh8_cpu.hq, ...). Its t is parametric like hitscan's (the driver divides by |d|)."""
    modes = [f"{layout}.{b}" for layout in layouts for b in builds]
    return run_driver(driver, mesh, ray_sets, thread_counts, repeat,
                      ["--layouts", ",".join(layouts), "--builds", ",".join(builds)], modes)


# --- Mitsuba 3 ----------------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def mitsuba_status() -> tuple[bool, str]:
    """(available, "Mitsuba 3.x.y, Dr.Jit a.b.c, llvm_ad_rgb" or the reason it is not). The
    llvm variant needs libLLVM at run time; one tiny kernel is run to be sure it works."""
    try:
        import drjit as dr
        import mitsuba as mi

        mi.set_variant(MITSUBA_VARIANT)
        x = dr.arange(mi.Float, 4) * 2
        dr.eval(x)
        if np.asarray(x).tolist() != [0, 2, 4, 6]:
            raise RuntimeError("a test kernel gave wrong results")
    except Exception as exc:  # ImportError, no libLLVM, an unsupported CPU, ...
        return False, (f"mitsuba {MITSUBA_VARIANT} does not run ({type(exc).__name__}: "
                       f"{str(exc).strip().splitlines()[0] if str(exc).strip() else ''}); "
                       "pip install mitsuba, and libLLVM (Debian: llvm)")
    return True, f"Mitsuba {mi.__version__}, Dr.Jit {dr.__version__}, {MITSUBA_VARIANT}"


class MitsubaPeer:
    """Mitsuba 3 (llvm_ad_rgb: Embree inside, called on wide packets from Dr.Jit's kernels).
    The scene is built from the mesh when constructed (the upload of the arrays included);
    rays() converts a RaySet to a Ray3f once (not part of the timed queries); trace() runs
    scene.ray_intersect_preliminary (t, prim, u, v: what hitscan returns) or scene.ray_test,
    and waits for the kernel."""

    def __init__(self, mesh):
        import mitsuba as mi

        mi.set_variant(MITSUBA_VARIANT)
        v = np.ascontiguousarray(mesh.vertices, np.float32)
        f = np.ascontiguousarray(mesh.faces, np.uint32)
        shape = mi.Mesh("hitscan", vertex_count=len(v), face_count=len(f),
                        has_vertex_normals=False, has_vertex_texcoords=False)
        params = mi.traverse(shape)
        params["vertex_positions"] = mi.Float(v.ravel())
        params["faces"] = mi.UInt(f.ravel())
        params.update()
        self.scene = mi.load_dict({"type": "scene", "mesh": shape})  # Embree builds here

    @staticmethod
    def rays(rs):
        """rs as a Mitsuba Ray3f. Mitsuba's rays have no tmin (every RaySet's is 0)."""
        import mitsuba as mi

        if np.any(rs.tmin != 0):
            raise HitscanError("mitsuba: rays with tmin > 0 cannot be expressed")
        cols = [mi.Float(np.ascontiguousarray(a[:, i])) for a in (rs.origins, rs.directions)
                for i in range(3)]
        return mi.Ray3f(mi.Point3f(*cols[:3]), mi.Vector3f(*cols[3:]),
                        mi.Float(np.ascontiguousarray(rs.tmax)), 0.0, [])

    def trace(self, ray, query: str):
        import drjit as dr

        if query == "occluded":
            out = self.scene.ray_test(ray)
            dr.eval(out)
        else:
            out = self.scene.ray_intersect_preliminary(ray)
            dr.eval(out.t, out.prim_index, out.prim_uv)
        dr.sync_thread()
        return out

    @staticmethod
    def answers(out, query: str):
        """trace()'s result as Hits or a bool array."""
        if query == "occluded":
            return np.asarray(out, bool)
        t = np.asarray(out.t, np.float32)
        hit = np.isfinite(t)
        prim = np.where(hit, np.asarray(out.prim_index).astype(np.int64), -1).astype(np.int32)
        u = np.where(hit, np.asarray(out.prim_uv.x, np.float32), 0).astype(np.float32)
        v = np.where(hit, np.asarray(out.prim_uv.y, np.float32), 0).astype(np.float32)
        return Hits(np.where(hit, t, np.float32(np.inf)).astype(np.float32), prim, u, v)


def agreement(ref, got, query: str) -> dict:
    """Fractions of rays agreeing with the reference: hit/miss, t (relative T_RTOL) and prim
    (a different prim at the same t is a tie, which agrees). t and prim are None for
    occlusion queries, which return only hit/miss."""
    n = len(ref)
    if n == 0:
        return {"rays": 0, "hit": 1.0, "t": None if query == "occluded" else 1.0,
                "prim": None if query == "occluded" else 1.0}
    if query == "occluded":
        return {"rays": n, "hit": float(np.mean(ref == got)), "t": None, "prim": None}
    rh, gh = ref.prim >= 0, got.prim >= 0
    both = rh & gh
    close = np.zeros(n, bool)
    close[both] = (np.abs(got.t[both].astype(np.float64) - ref.t[both])
                   <= T_RTOL * np.abs(ref.t[both].astype(np.float64)))
    t_ok = (~rh & ~gh) | close
    prim_ok = t_ok | (both & (got.prim == ref.prim))
    return {"rays": n, "hit": float(np.mean(rh == gh)), "t": float(np.mean(t_ok)),
            "prim": float(np.mean(prim_ok))}


def _machine() -> dict:
    return {"cpu_count": os.cpu_count(), "cores_usable": cores(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(), "numpy": np.__version__,
            "hitscan": __version__}


def embree3_qualities(quality) -> list[str]:
    """Build qualities of the Embree 3 driver from "medium", "medium,high" or a list: the
    distinct names, in order; a bad name raises HitscanError."""
    names = quality.split(",") if isinstance(quality, str) else list(quality)
    names = list(dict.fromkeys(str(q).strip() for q in names))
    bad = [q for q in names if q not in EMBREE3_QUALITIES]
    if bad or not names:
        raise HitscanError(f"bench: embree3 build quality {bad[0] if bad else quality!r}; "
                           f"expected some of {', '.join(EMBREE3_QUALITIES)}")
    return names


def _check(mesh, structures, kinds, repeat, threads, size, compare=(), quality="medium",
           check_names=True):
    if not structures:
        raise HitscanError("bench: no structures given")
    for s in structures if check_names else ():
        try:
            parse_structure(s)
        except HitscanError as e:
            raise HitscanError(f"bench: {e}") from None
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise HitscanError(f"bench: unknown ray kind {bad[0]!r}; expected some of "
                           f"{', '.join(KINDS)}" if bad else "bench: no ray kinds given")
    if int(repeat) < 1:
        raise HitscanError(f"bench: repeat = {repeat}; expected at least 1")
    if not threads or any(int(t) < 0 for t in threads):
        raise HitscanError(f"bench: threads = {list(threads)}; expected integers >= 0 "
                           "(0 = all cores)")
    if size[0] < 1 or size[1] < 1:
        raise HitscanError(f"bench: size {size[0]}x{size[1]}; expected at least 1x1")
    bad = [p for p in compare if p not in PEERS]
    if bad:
        raise HitscanError(f"bench: unknown peer {bad[0]!r}; expected some of {', '.join(PEERS)}")
    embree3_qualities(quality)


def _set_speed(row: dict, kind: str, rays: int, seconds: float) -> None:
    row["rays"][kind] = rays
    row["seconds"][kind] = seconds
    row["mrays"][kind] = rays / seconds / 1e6 if seconds and seconds > 0 and rays else None


def _peer_row(structure: str, peer: str, mode: str, threads: int, build_seconds) -> dict:
    """A result row for a peer: the hitscan rows' keys (tree quality None) plus peer and mode."""
    return {"structure": structure, "peer": peer, "mode": mode, "threads": threads,
            "build_seconds": build_seconds, **{k: None for k in quality({})}, "subset": False,
            "rays": {}, "seconds": {}, "mrays": {}}


def _subset(answers, index):
    if isinstance(answers, Hits):
        return Hits(answers.t[index], answers.prim[index], answers.u[index], answers.v[index])
    return answers[index]


def root_box_share(rs, bounds) -> float:
    """The share of the rays of rs whose segment [tmin, tmax] meets the box bounds (the scene's
    root box, faces included): a slab test in float64. A direction component of 0 keeps the
    ray inside that slab or outside it for every t."""
    n = len(rs)
    if n == 0:
        return 0.0
    lo, hi = (np.asarray(b, np.float64) for b in bounds)
    o = rs.origins.astype(np.float64)
    d = rs.directions.astype(np.float64)
    t_enter = rs.tmin.astype(np.float64).copy()
    t_leave = rs.tmax.astype(np.float64).copy()
    for axis in range(3):
        da, oa = d[:, axis], o[:, axis]
        moving = da != 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = (lo[axis] - oa) / da
            t1 = (hi[axis] - oa) / da
        near, far = np.minimum(t0, t1), np.maximum(t0, t1)
        t_enter = np.where(moving, np.maximum(t_enter, near), t_enter)
        t_leave = np.where(moving, np.minimum(t_leave, far), t_leave)
        outside = ~moving & ((oa < lo[axis]) | (oa > hi[axis]))
        t_leave[outside] = -np.inf
    return float(np.mean(t_enter <= t_leave))


def hit_share(answers) -> float:
    """The share of the rays that hit (Hits) or are blocked (an occlusion query's bools)."""
    hit = answers.prim >= 0 if isinstance(answers, Hits) else np.asarray(answers, bool)
    return float(np.mean(hit)) if len(hit) else 0.0


def is_peer(row: dict) -> bool:
    """Whether a result row is a peer's (else one of hitscan's structures)."""
    return row.get("peer") is not None


def fastest_peers(rows, kinds) -> dict:
    """{str(threads): {kind: {"peer": structure, "mrays": m} or None}}: the fastest peer row
    on each ray kind at each thread count a peer was measured at."""
    out: dict = {}
    for r in rows:
        if not is_peer(r):
            continue
        per_kind = out.setdefault(str(r["threads"]), {k: None for k in kinds})
        for k in kinds:
            m = r["mrays"].get(k)
            if m and (per_kind[k] is None or m > per_kind[k]["mrays"]):
                per_kind[k] = {"peer": r["structure"], "mrays": m}
    return out


def add_peer_ratios(rows, kinds) -> dict:
    """Give each hitscan row "ratio_to_fastest_peer": {kind: {"ratio", "peer"} or None}, its
    MRays/s over the fastest peer's at the same thread count (> 1: hitscan faster). Returns
    fastest_peers(rows, kinds)."""
    fastest = fastest_peers(rows, kinds)
    if not fastest:
        return fastest
    for r in rows:
        if is_peer(r):
            continue
        best = fastest.get(str(r["threads"]), {})
        r["ratio_to_fastest_peer"] = {
            k: ({"ratio": r["mrays"][k] / best[k]["mrays"], "peer": best[k]["peer"]}
                if best.get(k) and r["mrays"].get(k) else None)
            for k in kinds}
    return fastest


def _run_mitsuba(mesh, ray_sets, check_sets, reference, kinds, thread_counts, repeat, rows,
                 agree, info, bar) -> None:
    """Mitsuba at each thread count (Dr.Jit's pool resized; restored afterwards)."""
    import drjit as dr

    before = dr.thread_count()
    try:
        info["convert_seconds"] = {}
        for t in thread_counts:
            dr.set_thread_count(t)
            bar.set_description(f"mitsuba build, {t} thr")
            peer = None

            def build_once():
                nonlocal peer
                peer = None  # free the previous scene first
                peer = MitsubaPeer(mesh)

            row = _peer_row(MITSUBA, MITSUBA, MITSUBA_VARIANT, t,
                            _median_seconds(build_once, repeat))
            bar.update(1)
            for k in kinds:
                bar.set_description(f"mitsuba {k}, {t} thr")
                rs = ray_sets[k]
                start = time.perf_counter()
                ray = peer.rays(rs)
                info["convert_seconds"][k] = time.perf_counter() - start
                _set_speed(row, k, len(rs),
                           _median_seconds(lambda: peer.trace(ray, rs.query), repeat))
                bar.update(1)
            rows.append(row)
        agree[MITSUBA] = {k: agreement(reference[k],
                                       peer.answers(peer.trace(peer.rays(rs), rs.query),
                                                    rs.query), rs.query)
                          for k, rs in check_sets.items()}
    finally:
        dr.set_thread_count(before)


def counted_cost(scene, rs, threads=None) -> dict:
    """Mean work per ray of one counted run of rs through scene: nodes_visited, boxes_tested,
    triangles_tested over all rays, and in "in_root" over the rays_in_root that entered the
    root box (what the SAH predicts; every ray for naive, which has no box)."""
    _, c = rs.trace_counted(scene, threads)
    in_root = c.nodes_visited > 0 if scene.structure != "naive" else np.ones(len(rs), bool)
    n = int(in_root.sum())
    return {"rays": len(rs), **c.mean(), "rays_in_root": n,
            "in_root": {k: float(getattr(c, k)[in_root].mean()) if n else 0.0
                        for k in c.__slots__}}


def run_bench(mesh, structures=None, kinds=KINDS, repeat: int = 5, threads=(1, 0),
              compare_embree: bool = False, size=(1024, 768), progress: bool = False,
              camera="auto", name: str | None = None, build_options: dict | None = None,
              compare=(), embree3_quality="medium", opened: dict | None = None) -> dict:
    """Measure every structure (at each thread count) and, optionally, peers on the same rays.

    mesh: a hitscan.Mesh. structures: names (default: default_structures(mesh)). kinds: ray
    kinds from rays.KINDS. repeat: timed runs (and builds) per figure, after one warm-up run.
    threads: thread counts, 0 = all cores. size: (width, height) of the primary rays; random
    rays are as many. camera: "auto" (the inside view where name has one, else framing),
    "framing", "inside", "outside" or None (the old default view), (eye, target) or a Camera;
    see camera.resolve_viewpoint. build_options: keyword arguments of hitscan.build() (preset,
    max_leaf_size, min_leaf_size, bin_count, traversal_cost, intersection_cost) applied to
    every structure measured. Each structure's rays are also run once with counters (not
    timed) for the measured cost per ray.
    compare: peers from PEERS: "embree" (embreex at 1 thread, and the Embree 3 driver in both
    modes at every thread count and build quality), "mitsuba" (at every thread count),
    "tinybvh" (the driver's layouts and builds at every thread count); compare_embree=True is
    compare=["embree"]. embree3_quality: the Embree 3 driver's build qualities, "medium",
    "medium,high" or a list (low, medium, high), each run in turn. Peers that are missing or
    fail are reported as not measured, with the reason. opened: {label: (scene, seconds)} of
    scenes read from saved files (hitscan.open), measured first as they are, without a build,
    their open time in place of a build's. Returns a JSON-ready dict.
    """
    tqdm = require("tqdm", "run_bench()").tqdm

    structures = list(default_structures(mesh) if structures is None else structures)
    opened = dict(opened or {})
    kinds = [k for k in KINDS if k in kinds]  # canonical order
    size = (int(size[0]), int(size[1]))
    compare = list(dict.fromkeys([EMBREE] * bool(compare_embree) + list(compare or ())))
    _check(mesh, structures or list(opened), kinds, repeat, threads, size, compare,
           embree3_quality, check_names=bool(structures))
    qualities = embree3_qualities(embree3_quality)
    options = build_kwargs(build_options)
    repeat = int(repeat)
    # Distinct thread counts, 0 resolved to the cores we have (1 and 0 coincide on 1 core).
    thread_counts = list(dict.fromkeys(int(t) or cores() for t in threads))
    want_embree, want_mitsuba, want_tinybvh = (p in compare for p in (EMBREE, MITSUBA, TINYBVH))
    embree_ok, embree_info = embree_status() if want_embree else (False, "not requested")
    e3_ok, e3_info, e3_about = embree3_status() if want_embree else (False, "not requested", {})
    mi_ok, mi_info = mitsuba_status() if want_mitsuba else (False, "not requested")
    tb_ok, tb_info, tb_about = tinybvh_status() if want_tinybvh else (False, "not requested", {})

    measured = list(opened) + structures
    steps = (len(measured) * len(thread_counts) * (1 + len(kinds)) + 3 + 2 * len(measured)
             + (1 + len(kinds) if embree_ok else 0) + (len(qualities) if e3_ok else 0)
             + (1 if tb_ok else 0) + (len(thread_counts) * (1 + len(kinds)) if mi_ok else 0))
    bar = tqdm(total=steps, desc="rays", file=sys.stderr, disable=not progress, leave=False,
               unit="step")

    def step(desc):
        bar.set_description(desc)
        bar.update(1)

    # One build of the library's default structure (default options, whatever build_options
    # say) places the framing camera, finds the primary hits the secondary rays start from,
    # and counts each kind's hits; all structures then trace identical rays.
    start = time.perf_counter()
    tracer_scene = build(mesh)
    viewpoint, viewpoint_name = resolve_viewpoint(mesh, camera, name, size[0], size[1],
                                                  tracer_scene)
    ray_sets = make_rays(mesh, tracer_scene, size[0], size[1], kinds, viewpoint)
    tracer = tracer_scene.structure
    rays_seconds = time.perf_counter() - start
    step("ray shares")
    shares = {k: {"rays": len(rs), "in_root_box": root_box_share(rs, mesh.bounds),
                  "hit": hit_share(rs.trace(tracer_scene))} for k, rs in ray_sets.items()}
    del tracer_scene
    step("reference")

    # Reference: naive on a fixed strided subset of each kind.
    check_index = {k: strided_index(len(rs), AGREE_RAYS) for k, rs in ray_sets.items()}
    check_sets = {k: rs.subset(check_index[k]) for k, rs in ray_sets.items()}
    naive = build(mesh, structure="naive")
    reference = {k: rs.trace(naive) for k, rs in check_sets.items()}
    step("reference")

    def agree_with_naive(answers_of):
        """Agreement per kind of a peer's answers on all rays of each kind (answers_of(k))."""
        return {k: agreement(reference[k], _subset(answers_of(k), check_index[k]), rs.query)
                for k, rs in ray_sets.items()}

    naive_rays = max(1, int(NAIVE_PAIRS // max(mesh.triangle_count, 1)))
    rows, agree, cost = [], {}, {}
    for name_ in measured:
        timed_sets = ray_sets
        if name_ == "naive":
            timed_sets = {k: rs.strided(naive_rays) for k, rs in ray_sets.items()}
        for t in thread_counts:
            bar.set_description(f"{name_} build, {t} thr")
            scene = None

            def build_once():
                nonlocal scene
                structure, sources = parse_structure(name_)
                scene = build(mesh, structure=structure, threads=t, **{**options, **sources})

            if name_ in opened:  # read from a saved file: its open time, not a build's
                scene, build_s = opened[name_]
            else:
                build_s = _median_seconds(build_once, repeat, warmup=False)
            bar.update(1)
            bar.set_description(f"{name_} stats, {t} thr")
            stats = scene.stats()  # the first call computes EPO; not part of the build time
            row = {"structure": name_, "threads": t, "build_seconds": build_s, **quality(stats),
                   "subset": name_ == "naive" and any(
                       len(timed_sets[k]) < len(ray_sets[k]) for k in kinds),
                   "rays": {}, "seconds": {}, "mrays": {}}
            for k in kinds:
                bar.set_description(f"{name_} {k}, {t} thr")
                rs = timed_sets[k]
                _set_speed(row, k, len(rs), _median_seconds(lambda: rs.trace(scene, t), repeat))
                bar.update(1)
            rows.append(row)
        agree[name_] = {k: agreement(reference[k], check_sets[k].trace(scene), rs.query)
                        for k, rs in check_sets.items()}
        step(f"{name_} agreement")
        # Counted runs: once per kind, on the rays timed, apart from (after) the timed runs.
        cost[name_] = {
            "subset": row["subset"],
            "predicted": {"nodes_per_ray": stats.get("predicted_nodes_per_ray"),
                          "triangles_per_ray": stats.get("predicted_triangles_per_ray")},
            "measured": {k: counted_cost(scene, timed_sets[k], thread_counts[-1])
                         for k in kinds}}
        step(f"{name_} counters")

    embree = {"requested": want_embree, "available": embree_ok, "info": embree_info}
    if embree_ok:
        bar.set_description("embree build")
        peer = None

        def build_embree():
            nonlocal peer
            peer = EmbreePeer(mesh)

        row = _peer_row(EMBREE, "embreex", "serial loop", 1,
                        _median_seconds(build_embree, repeat, warmup=False))
        bar.update(1)
        for k in kinds:
            bar.set_description(f"embree {k}")
            rs = ray_sets[k]
            _set_speed(row, k, len(rs), _median_seconds(lambda: peer.trace(rs), repeat))
            bar.update(1)
        rows.append(row)
        agree[EMBREE] = {k: agreement(reference[k], peer.trace(rs), rs.query)
                         for k, rs in check_sets.items()}
        for r in rows:  # > 1: hitscan is faster than Embree on those rays
            r["ratio_to_embree"] = {k: (r["mrays"][k] / row["mrays"][k]
                                        if r["mrays"][k] and row["mrays"][k] else None)
                                    for k in kinds}

    # Embree 3 at each build quality asked, one driver run each: "qualities" says per quality
    # whether it was measured (a failure at one quality keeps the others).
    embree3 = {"requested": want_embree, "available": e3_ok, "info": e3_info, **e3_about,
               "build_quality": qualities, "qualities": {}}
    if e3_ok:
        for q in qualities:
            bar.set_description(f"embree3 {q} (C++ driver)")
            try:
                out, answers = run_embree3(e3_about["driver"], mesh, ray_sets, thread_counts,
                                           repeat, q)
            except (OSError, RuntimeError, ValueError) as exc:
                embree3["qualities"][q] = {"available": False,
                                           "info": f"{type(exc).__name__}: {exc}"}
            else:
                embree3["qualities"][q] = {"available": True}
                embree3.update({k: out[k] for k in ("scene_flags", "chunk_rays", "native_ray16",
                                                    "tasking_system") if k in out})
                for mode in EMBREE3_MODES:
                    s_name = embree3_structure(q, mode)
                    for t in thread_counts:
                        row = _peer_row(s_name, EMBREE3, mode, t,
                                        out["build_seconds"][str(t)])
                        row["build_quality"] = q
                        for k in kinds:
                            _set_speed(row, k, len(ray_sets[k]),
                                       out["rays"][k]["seconds"][mode][str(t)])
                        rows.append(row)
                    agree[s_name] = agree_with_naive(lambda k: answers[k][mode])
            bar.update(1)
        if not any(v["available"] for v in embree3["qualities"].values()):
            embree3.update(available=False, info="; ".join(
                f"{q}: {v['info']}" for q, v in embree3["qualities"].items()))

    tinybvh = {"requested": want_tinybvh, "available": tb_ok, "info": tb_info, **tb_about}
    if tb_ok:
        bar.set_description("tinybvh (C++ driver)")
        try:
            out, answers = run_tinybvh(tb_about["driver"], mesh, ray_sets, thread_counts, repeat)
        except (OSError, RuntimeError, ValueError) as exc:
            tinybvh.update(available=False, info=f"{type(exc).__name__}: {exc}")
        else:
            tinybvh.update({k: out[k] for k in ("input", "build_threads", "chunk_rays")
                            if k in out})
            tinybvh["modes"] = {m: {"layout": v["layout"], "build": v["build"]}
                                for m, v in out["modes"].items()}
            for mode, per_mode in out["modes"].items():
                s_name = tinybvh_structure(mode)
                for t in thread_counts:
                    row = _peer_row(s_name, TINYBVH, mode, t, per_mode["build_seconds"])
                    row["build"] = per_mode["build"]
                    for k in kinds:
                        _set_speed(row, k, len(ray_sets[k]), per_mode["seconds"][k][str(t)])
                    rows.append(row)
                agree[s_name] = agree_with_naive(lambda k: answers[k][mode])
        bar.update(1)

    mitsuba = {"requested": want_mitsuba, "available": mi_ok, "info": mi_info,
               "variant": MITSUBA_VARIANT if mi_ok else None,
               "timed": "scene.ray_intersect_preliminary (closest hit: t, prim, u, v) or "
                        "scene.ray_test (occlusion) and the wait for the kernel; converting "
                        "the rays to Dr.Jit arrays (convert_seconds) and the answers back is "
                        "not timed"}
    if mi_ok:
        try:
            _run_mitsuba(mesh, ray_sets, check_sets, reference, kinds, thread_counts, repeat,
                         rows, agree, mitsuba, bar)
        except Exception as exc:  # a peer failing must not lose the measurements made
            mitsuba.update(available=False, info=f"failed: {type(exc).__name__}: {exc}")
            rows[:] = [r for r in rows if r["structure"] != MITSUBA]
            agree.pop(MITSUBA, None)
    fastest = add_peer_ratios(rows, kinds)
    bar.close()
    peers = {EMBREE: embree, EMBREE3: embree3, MITSUBA: mitsuba, TINYBVH: tinybvh}

    cam = make_camera(mesh.bounds, size[0], size[1], viewpoint)
    return {
        "scene": name, "triangles": mesh.triangle_count, "vertices": mesh.vertex_count,
        "degenerate_triangles": mesh.degenerate_count,
        "bounds": np.asarray(mesh.bounds).tolist(), "size": list(size),
        "camera": {"eye": [float(c) for c in cam.eye], "target": [float(c) for c in cam.target],
                   "fov_y": cam.fov_y, "viewpoint": viewpoint_name,
                   "requested": camera if camera is None or isinstance(camera, str)
                   else "given"},
        "repeat": repeat, "threads": thread_counts, "threads_requested": [int(t) for t in threads],
        "build_options": options,
        "kinds": kinds, "rays": {k: len(rs) for k, rs in ray_sets.items()},
        "ray_shares": shares,
        "rays_seconds": rays_seconds, "rays_traced_with": tracer,
        "naive_max_rays": naive_rays,
        "agreement_reference": {"structure": "naive", "rays": {k: len(c) for k, c in
                                                              check_sets.items()},
                                "t_rtol": T_RTOL},
        "results": rows, "agreement": agree, "cost_per_ray": cost, "embree": embree,
        "peers": peers, "not_measured": not_measured(peers), "compare": compare,
        "fastest_peer": fastest, "machine": _machine(),
    }


def not_measured(peers: dict) -> list[dict]:
    """One entry per peer (or Embree 3 build quality) requested but not measured: {"peer",
    "label", "why"}, for the tables' "not measured" rows."""
    out = []
    labels = {EMBREE: "embree (embreex)", MITSUBA: "mitsuba", TINYBVH: "tinybvh"}
    for key, info in peers.items():
        if not info.get("requested"):
            continue
        if key == EMBREE3:
            per_quality = info.get("qualities") or {}
            for q in info.get("build_quality") or []:
                state = per_quality.get(q)
                if not info.get("available") or (state and not state["available"]):
                    why = state["info"] if state and not state["available"] else info["info"]
                    out.append({"peer": EMBREE3, "label": f"embree3 {q}", "why": why})
        elif not info.get("available"):
            out.append({"peer": key, "label": labels[key], "why": info["info"]})
    return out


def _fmt(x, digits: int = 3) -> str:
    """Three significant figures, without exponents for ordinary values; '-' for missing."""
    if x is None:
        return "-"
    if x == 0 or abs(x) >= 10 ** (digits - 1):
        return f"{x:.0f}"
    return f"{x:.{max(0, digits - 1 - int(np.floor(np.log10(abs(x)))))}f}"


def _table(header, rows) -> list[str]:
    """Left-aligned first column, right-aligned others."""
    cells = [header] + rows
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    return ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in
                      enumerate(zip(r, widths))).rstrip() for r in cells]


def _label(row, result=None) -> str:
    if is_peer(row) or row["structure"] == EMBREE:
        return peer_label(row["structure"])
    return row["structure"] + ("*" if row["subset"] else "")


def _pct(x) -> str:
    """A share as a percentage: one decimal, and never 100.0% unless every ray."""
    if x is None:
        return "-"
    pct = 100 * x
    return f"{np.floor(pct * 10) / 10:.1f}%" if pct < 100 else "100%"


def _share_rows(result: dict, lead: int) -> list[list[str]]:
    """The two rows every table opens with: per ray kind the share of the rays that enter the
    root box and the share that hit; lead: the table's columns before the kinds."""
    shares = result.get("ray_shares")
    if not shares:
        return []
    kinds = result["kinds"]
    return [["% rays in root box", *[""] * (lead - 1),
             *(_pct(shares[k]["in_root_box"]) for k in kinds)],
            ["% rays that hit", *[""] * (lead - 1), *(_pct(shares[k]["hit"]) for k in kinds)]]


def _not_measured_lines(result: dict, width: int) -> list[str]:
    """"LABEL  not measured: why" for each peer requested but absent, LABEL padded to width."""
    missing = result.get("not_measured") or []
    width = max([width] + [len(n["label"]) for n in missing])
    return [f"{n['label'].ljust(width)}  not measured: {n['why']}" for n in missing]


def _cost_cell(m: dict) -> str:
    cell = f"{_fmt(m['in_root']['nodes_visited'])} / {_fmt(m['in_root']['triangles_tested'])}"
    if m["rays_in_root"] < m["rays"]:
        pct = 100 * m["rays_in_root"] / max(m["rays"], 1)
        cell += f" ({pct:.0f}%)" if pct < 99 else f" ({np.floor(pct * 10) / 10:.1f}%)"
    return cell


def _peer_notes(result: dict) -> list[str]:
    """One line per peer measured: what was run and how."""
    peers = result.get("peers") or {}
    lines = []
    e3 = peers.get(EMBREE3) or {}
    if e3.get("available"):
        measured = [q for q, v in (e3.get("qualities") or {}).items() if v["available"]]
        lines.append(f"embree3: {e3['info']} through {EMBREE3_DRIVER} (C++), "
                     f"{', '.join(measured) or '?'} build quality, robust off, "
                     f"{e3.get('tasking_system', '?')} build threads; single: rtcIntersect1/"
                     "rtcOccluded1 per ray; packet16: rtcIntersect16/rtcOccluded16 on 16 "
                     f"consecutive rays; chunks of {e3.get('chunk_rays', 256)} rays over "
                     "the threads, as hitscan")
    tb = peers.get(TINYBVH) or {}
    if tb.get("available"):
        lines.append(f"tinybvh: {tb['info']} through {TINYBVH_DRIVER} (C++), built from a "
                     "triangle soup (hq: BuildHQ, spatial splits; plain: Build), its build "
                     "threads its own; Intersect / IsOccluded one ray at a time; chunks of "
                     f"{tb.get('chunk_rays', 256)} rays over the threads, as hitscan")
    mi = peers.get(MITSUBA) or {}
    if mi.get("available"):
        lines.append(f"mitsuba: {mi['info']}; timed: ray_intersect_preliminary / ray_test "
                     "and the wait for the kernel, not the conversion of the rays to Dr.Jit "
                     "arrays")
    return lines


def _fastest_peer_table(result: dict) -> list[str]:
    """hitscan's MRays/s over the fastest peer's, per ray kind and thread count, each cell
    naming that peer."""
    fastest = result.get("fastest_peer") or {}
    if not fastest:
        return []
    kinds = result["kinds"]
    lines = ["ratio to the fastest peer measured in this run, on the same rays at the same "
             "thread count (> 1: hitscan faster); (the peer it is)"]
    body = _share_rows(result, 2)
    missing = set()
    for r in result["results"]:
        if is_peer(r) or r["structure"] == EMBREE:
            continue
        ratios = r.get("ratio_to_fastest_peer") or {}
        if str(r["threads"]) not in fastest:
            missing.add(r["threads"])
        body.append([_label(r), str(r["threads"]),
                     *(f"{_fmt(ratios[k]['ratio'])} ({peer_label(ratios[k]['peer'])})"
                       if ratios.get(k) else "-" for k in kinds)])
    lines += _table(["structure", "threads", *kinds], body)
    if missing:
        lines.append("no peer measured at " + ", ".join(f"{t} thread(s)" for t in sorted(missing))
                     + ": '-'")
    lines.append("")
    return lines


def format_tables(result: dict) -> str:
    """The bench result as plain-text tables: speed (with a "not measured" row for each peer
    asked for but absent), ratio to embreex, ratio to the fastest peer, agreement with naive,
    cost per ray; each table opens with the share of each kind's rays that enter the root
    box and that hit."""
    kinds = result["kinds"]
    m = result["machine"]
    cam = result["camera"]
    lines = [f"scene {result['scene'] or '?'}: {result['triangles']:,} triangles; rays from a "
             f"{result['size'][0]}x{result['size'][1]} {cam['viewpoint']} camera"
             + (f" (asked: {cam['requested']})" if cam.get("requested") not in
                (None, cam["viewpoint"], "given") else "")
             + f"; median of {result['repeat']} run(s) after a warm-up",
             f"machine: {m['cores_usable']} cores usable ({m['cpu_count']} CPUs), "
             f"{m['platform']}; hitscan {m['hitscan']}",
             "rays: " + ", ".join(f"{k} {n:,}" for k, n in result["rays"].items()), ""]

    opts = result.get("build_options") or {}
    tree_rows = [r for r in result["results"] if not is_peer(r) and r["structure"] != EMBREE]
    lines.append("MRays/s (higher is better); build in seconds, median of the builds; SAH cost "
                 f"and EPO in triangle tests ({costs_text(tree_rows)})"
                 + ("; build options: " + ", ".join(f"{k} {v}" for k, v in opts.items())
                    if opts else ""))
    body = _share_rows(result, 6) + [
        [_label(r, result), str(r["threads"]), _fmt(r["build_seconds"]),
         _fmt(r.get("sah_cost")), _fmt(r.get("epo")), _fmt(r["bytes_per_triangle"]),
         *(_fmt(r["mrays"][k]) for k in kinds)]
        for r in result["results"]]
    lines += _table(["structure", "threads", "build s", "SAH", "EPO", "B/tri", *kinds], body)
    lines += _not_measured_lines(result, max(len(r[0]) for r in body + [["structure"]]))
    if any(r["subset"] for r in result["results"]):
        lines.append(f"* naive: timed on at most {result['naive_max_rays']:,} rays of each kind "
                     f"(rays x triangles under {NAIVE_PAIRS:.0e})")
    lines += _peer_notes(result)

    emb = result["embree"]
    lines.append("")
    if emb["available"]:
        lines.append(f"ratio to Embree {emb['info']} on the same rays in this run (> 1: hitscan "
                     "faster; embreex is a serial loop, 1 thread)")
        body = _share_rows(result, 2) + [
            [_label(r, result), str(r["threads"]), *(_fmt(r["ratio_to_embree"][k]) for k in kinds)]
            for r in result["results"] if not is_peer(r) and r["structure"] != EMBREE]
        lines += _table(["structure", "threads", *kinds], body)
        lines.append("")
    lines += _fastest_peer_table(result)

    ref = result["agreement_reference"]["rays"]
    lines.append("agreement with naive on " + ", ".join(f"{n:,} {k}" for k, n in ref.items())
                 + f" rays: share of hit / t (rel {T_RTOL:g}) / prim (ties allowed)")
    body = _share_rows(result, 1)
    for s, per_kind in result["agreement"].items():
        cells = []
        for k in kinds:
            a = per_kind[k]
            cells.append("/".join(f"{a[f]:.4f}" for f in ("hit", "t", "prim")
                                  if a[f] is not None))
        body.append([peer_label(s), *cells])
    lines += _table(["structure", *kinds], body)

    cost = result.get("cost_per_ray") or {}
    if cost:
        lines.append("")
        lines.append("cost per ray: measured vs predicted: mean nodes visited / triangles tested "
                     "per ray that enters the root box, counted in one untimed run; predicted "
                     "by the SAH, without early termination; (n%): the share of the rays that "
                     "entered the root box, where not all did")
        body = _share_rows(result, 2)
        for s, c in cost.items():
            p = c["predicted"]
            body.append([s + ("*" if c["subset"] else ""),
                         f"{_fmt(p['nodes_per_ray'])} / {_fmt(p['triangles_per_ray'])}",
                         *(_cost_cell(c["measured"][k]) for k in kinds)])
        lines += _table(["structure", "predicted", *kinds], body)
    return "\n".join(lines)
