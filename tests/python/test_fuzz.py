"""Fuzzing the Python API (hypothesis): arrays of any dtype, shape and value for build() and
every query. Every call either answers or raises HitscanError (never another exception,
never a crash); answers on valid rays equal naive's bit for bit.

CI runs a fixed, derandomised set (HITSCAN_FUZZ_EXAMPLES per test, 150 by default); longer
runs by hand: HITSCAN_FUZZ_EXAMPLES=20000 python -m pytest tests/python/test_fuzz.py -s
prints the outcome counts at the end.
"""

from __future__ import annotations

import collections
import os

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import hitscan  # noqa: E402

EXAMPLES = int(os.environ.get("HITSCAN_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))
OUTCOMES: collections.Counter = collections.Counter()

DTYPES = [np.float32, np.float64, np.float16, np.int8, np.int32, np.int64, np.uint8, np.uint32,
          np.uint64, np.bool_, np.complex64]
SPECIAL = [0.0, -0.0, 1.0, -1.0, np.nan, np.inf, -np.inf, 1e39, -1e39, 3.4e38, 1e-45, 2.0**-70,
           2.0**-60, 1e300, 0.5, 3.0, -7.0, 2.0**31, -(2.0**31), 2.0**40]


def values(dtype):
    if dtype == np.bool_:
        return st.booleans()
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        return st.integers(int(info.min), int(info.max)) | st.integers(-2, 40).filter(
            lambda x: info.min <= x <= info.max)
    finite = st.floats(-20, 20, allow_nan=False, width=16 if dtype == np.float16 else 32)
    # Each special value as the dtype holds it (1e39 is inf in float32): hypothesis refuses
    # elements that an array of that dtype would change.
    with np.errstate(all="ignore"):
        held = [np.array(x).astype(dtype).item() for x in SPECIAL]
    return finite | st.sampled_from(held)


@st.composite
def arrays(draw, rows=None, cols=3):
    """Mostly (rows, 3), sometimes another shape; any dtype; values with NaN, infinities,
    overflow for float32, tiny and huge magnitudes."""
    dtype = draw(st.sampled_from(DTYPES))
    n = rows if rows is not None and draw(st.booleans()) else draw(st.integers(0, 12))
    if cols is None:  # per-ray values (tmin, tmax)
        shape = draw(st.sampled_from([(n,), (n,), (n, 1), ()]))
    else:
        shape = draw(st.sampled_from([(n, cols), (n, cols), (n, cols), (n,), (n, 2),
                                      (n, cols, 1), ()]))
    with np.errstate(all="ignore"):
        arr = draw(hnp.arrays(dtype, shape, elements=values(dtype), fill=values(dtype)))
    kind = draw(st.sampled_from(["array", "array", "list", "fortran", "strided"]))
    if kind == "list":
        return arr.tolist()
    if kind == "fortran" and arr.ndim == 2:
        return np.asfortranarray(arr)
    if kind == "strided" and arr.ndim == 2 and len(arr):
        return np.repeat(arr, 2, axis=0)[::2]
    return arr


@st.composite
def meshes(draw):
    """Half the time a valid mesh (one value may then be spoilt), else any two arrays."""
    if draw(st.booleans()):
        return draw(arrays()), draw(arrays())
    n = draw(st.integers(3, 30))
    vertices = draw(hnp.arrays(np.float64, (n, 3), elements=st.floats(-5, 5)))
    faces = draw(hnp.arrays(np.int64, (draw(st.integers(1, 20)), 3),
                            elements=st.integers(0, n - 1)))
    if draw(st.booleans()):  # spoil one value
        if draw(st.booleans()):
            vertices[draw(st.integers(0, n - 1)), draw(st.integers(0, 2))] = draw(
                st.sampled_from(SPECIAL))
        else:
            faces[0, draw(st.integers(0, 2))] = draw(st.sampled_from([-1, n, 2**40]))
    return vertices, faces


@st.composite
def rays(draw):
    """Half the time valid (6, 3) float rows (one value may be spoilt), else any array."""
    if draw(st.booleans()):
        return draw(arrays(rows=6))
    out = draw(hnp.arrays(draw(st.sampled_from([np.float32, np.float64])), (6, 3),
                          elements=st.floats(-5, 5, width=32)))
    if draw(st.booleans()):
        with np.errstate(over="ignore"):  # 1e39 into float32 is meant to become inf
            out[draw(st.integers(0, 5)), draw(st.integers(0, 2))] = draw(st.sampled_from(SPECIAL))
    return out


def record(name, call):
    """Runs call(): its answer, or None after a HitscanError; anything else fails the test."""
    try:
        out = call()
    except hitscan.HitscanError as exc:
        assert str(exc), "an error without a message"
        OUTCOMES[f"{name}: HitscanError"] += 1
        return None
    OUTCOMES[f"{name}: answered"] += 1
    return out


STRUCTURES = ["naive", "bvh2.binned", "bvh8", "kdtree.sah", "octree", "dacrt", "bvh2.sbvh"]


@FUZZ
@given(mesh=meshes(), structure=st.sampled_from(STRUCTURES),
       threads=st.sampled_from([0, 1, 2, -1, 2**32, 1.5, "2", None]))
def test_build_answers_or_raises_hitscan_error(mesh, structure, threads):
    vertices, faces = mesh
    kwargs = {} if threads is None else {"threads": threads}
    scene = record("build", lambda: hitscan.build(vertices, faces, structure=structure, **kwargs))
    if scene is not None:
        assert scene.mesh.triangle_count == len(np.asarray(faces))


RNG = np.random.default_rng(22)
V = RNG.random((60, 3)) * 4 - 2
F = RNG.integers(0, 60, (40, 3))
SCENES = {s: hitscan.build(V, F, structure=s) for s in STRUCTURES}


@FUZZ
@given(origins=rays(), directions=rays(),
       tmin=st.sampled_from([None, None, 0.0, 0.5, -1.0, np.nan, np.inf])
       | arrays(rows=6, cols=None),
       tmax=st.sampled_from([None, None, np.inf, 2.0, 0.0, -np.inf, np.nan, 1e39])
       | arrays(rows=6, cols=None),
       structure=st.sampled_from(STRUCTURES[1:]),
       query=st.sampled_from(["intersect", "occluded", "visible"]),
       threads=st.sampled_from([None, None, 0, 1, 3, -2, 2**33]))
def test_queries_answer_as_naive_or_raise_hitscan_error(origins, directions, tmin, tmax,
                                                         structure, query, threads):
    kwargs = {} if threads is None else {"threads": threads}
    if query != "visible":
        if tmin is not None:
            kwargs["tmin"] = tmin
        if tmax is not None:
            kwargs["tmax"] = tmax

    def call(scene):
        if query == "visible":
            return scene.visible(origins, directions, **kwargs)
        return getattr(scene, query)(origins, directions, **kwargs)

    got = record(query, lambda: call(SCENES[structure]))
    try:
        want = call(SCENES["naive"])
    except hitscan.HitscanError:
        want = None
    # The same inputs are valid for one structure exactly when they are for naive.
    assert (got is None) == (want is None)
    if got is None:
        return
    if query == "intersect":
        np.testing.assert_array_equal(got.prim >= 0, want.prim >= 0)
        np.testing.assert_array_equal(got.t, want.t)  # ties may differ in prim, never in t
    else:
        np.testing.assert_array_equal(got, want)


def test_zz_report_outcomes():
    """Prints the outcome counts (visible with -s) and checks both outcomes were reached."""
    print("\nfuzz outcomes:", dict(sorted(OUTCOMES.items())))
    if not OUTCOMES:
        pytest.skip("run with the fuzz tests")
    assert OUTCOMES["build: answered"] > 0 and OUTCOMES["build: HitscanError"] > 0
