"""View factors between patches (groups of triangles), estimated by Monte Carlo over the
scene's ray queries, with a standard error per entry.

    vf = hitscan.view_factors(mesh, groups, samples=1 << 21, seed=0)
    F, stderr = vf                      # (P, P); F[i, j]: share of patch i's diffuse emission
    vf.checks()                         # reciprocity and closure: reported, never forced

F_ij = (1 / A_i) * integral over x in A_i, y in A_j of cos(theta_i) cos(theta_j) / (pi r^2) V(x, y)

Patches are one-sided: they emit and receive on the side their normal points to, the normal of
a triangle (v0, v1, v2) being (v1 - v0) x (v2 - v0) (counter-clockwise seen from the front).
two_sided=True uses |cos| on both patches instead, so a two-sided patch's row counts both of
its faces and can sum to 2. Any triangle blocks the view, whether it is in a patch or not.

Two estimators, both over stratified points on each patch (the patch's triangles stratified
by area, a jittered grid inside them mapped by the square-root warp):
- "rays" (default): cosine-distributed rays from patch i; F_ij is the share whose first hit is
  the front of a triangle of patch j. One ray serves a whole row, occlusion and closure come
  for free, and patches sharing an edge are no harder than any other.
- "area": point pairs (x on i, y on j); F_ij = A_j * mean(cos_i cos_j / (pi r^2) * V). Precise
  for small or distant patches, but its variance is unbounded for patches that share an edge
  (the kernel grows as 1/r^2), where its standard error cannot be trusted.
The standard error is that of independent samples; stratification makes the true error
smaller, so it is conservative (docs/results/viewfactor_accuracy.txt measures both).

The exact view factors of a few configurations, used by the tests and the accuracy benchmark,
are at the end (exact_*); viewfactor_cases builds their meshes.
"""

from __future__ import annotations

import math
import numbers
import os
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._core import HitscanError
from .._optional import require
from ..sampling import cosine_directions, face_normals, orthonormal_basis

METHODS = ("rays", "area")

#: Samples per entry by default: about 3e-4 standard error for view factors near 0.3 with
#: rays, so that the analytic cases come out within 1e-3 (docs/results/viewfactor_accuracy.txt).
DEFAULT_SAMPLES = 1 << 21

#: Queries per round of sampling (the progress bar's step), at most BATCH samples per entry.
ROUND_QUERIES = 1 << 20

#: Queries per ray-query call, which also bounds the samples of one stratified set: the
#: arrays of a call stay in cache-friendly sizes (sampling in numpy costs more than tracing).
BATCH = 1 << 18

#: Sample points are lifted off their triangle along its normal by this fraction of the
#: scene's largest coordinate before a query, far above float32 rounding (6e-8) and far
#: below any feature a view factor can resolve, so that no surface shadows itself.
SURFACE_OFFSET = 1e-5

#: With a target error, stop growing rounds at this factor over what the current standard
#: errors predict (the prediction itself is noisy after a small first round).
TARGET_GROWTH = 4.0

#: First round with a target error: enough samples per entry for a usable variance.
TARGET_FIRST_ROUND = 1 << 12


# --------------------------------------------------------------------------- patches

@dataclass(frozen=True)
class Patches:
    """Triangles grouped into patches. Patch p has group id labels[p]; it is row and column p
    of the view factor matrix."""

    labels: np.ndarray          # (P,) int64 group id of each patch
    triangle_patch: np.ndarray  # (T,) int64 patch index of each triangle, -1 = in no patch
    areas: np.ndarray           # (P,) float64

    def __len__(self) -> int:
        return len(self.labels)

    def triangles(self, p: int) -> np.ndarray:
        """Triangle indices of patch p."""
        return np.flatnonzero(self.triangle_patch == p)


def _triangle_areas(mesh) -> np.ndarray:
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces)
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                axis=1)


def _is_list_of_lists(groups: Any) -> bool:
    return (isinstance(groups, (list, tuple)) and len(groups) > 0
            and all(isinstance(g, (list, tuple, range, np.ndarray)) for g in groups))


def make_patches(mesh, groups: Any, where: str = "view_factors()") -> Patches:
    """Patches from groups: an integer array of one group id per triangle (ids need not be
    contiguous; -1 = the triangle is in no patch but still blocks the view), or a list of
    lists of triangle indices (patch p = the p-th list; triangles in no list are in no patch).
    Patches are ordered by group id (or list order). Every patch needs a nonzero area."""
    t = mesh.triangle_count
    if isinstance(groups, Patches):
        if len(groups.triangle_patch) != t:
            raise HitscanError(f"{where}: groups has {len(groups.triangle_patch)} triangles "
                               f"but the mesh has {t}; expected patches of this mesh")
        return groups
    if _is_list_of_lists(groups):
        triangle_patch = np.full(t, -1, np.int64)
        for p, members in enumerate(groups):
            ids = np.asarray(members)
            if ids.size == 0:
                raise HitscanError(f"{where}: groups[{p}] is empty; expected at least one "
                                   "triangle index per group")
            if ids.ndim != 1 or ids.dtype.kind not in "iu":
                raise HitscanError(f"{where}: groups[{p}] has dtype {ids.dtype} and shape "
                                   f"{ids.shape}; expected a list of triangle indices")
            bad = (ids < 0) | (ids >= t)
            if bad.any():
                raise HitscanError(f"{where}: groups[{p}] contains triangle {int(ids[bad][0])} "
                                   f"but the mesh has {t} triangles; expected 0 <= index < {t}")
            taken = triangle_patch[ids] >= 0
            if taken.any():
                k = int(ids[taken][0])
                raise HitscanError(f"{where}: triangle {k} is in groups[{triangle_patch[k]}] "
                                   f"and groups[{p}]; expected each triangle in one group")
            if len(np.unique(ids)) != len(ids):
                raise HitscanError(f"{where}: triangle {_first_duplicate(ids)} is listed twice "
                                   f"in groups[{p}]; expected each triangle once")
            triangle_patch[ids] = p
        labels = np.arange(len(groups), dtype=np.int64)
    else:
        try:
            ids = np.asarray(groups)
        except Exception as exc:  # ragged nesting
            raise HitscanError(f"{where}: groups cannot be read as an array ({exc}); expected "
                               "one group id per triangle or a list of lists of triangle "
                               "indices") from None
        if ids.ndim != 1:
            raise HitscanError(f"{where}: groups has shape {ids.shape}; expected ({t},), one "
                               "group id per triangle, or a list of lists of triangle indices")
        if len(ids) != t:
            raise HitscanError(f"{where}: groups has {len(ids)} entries but the mesh has {t} "
                               "triangles; expected one group id per triangle")
        if ids.dtype.kind not in "iu":
            raise HitscanError(f"{where}: groups has dtype {ids.dtype}; expected integer "
                               "group ids")
        ids = ids.astype(np.int64)
        if (ids < -1).any():
            k = int(np.argmax(ids < -1))
            raise HitscanError(f"{where}: groups[{k}] = {int(ids[k])}; expected a group id "
                               ">= 0, or -1 for a triangle in no patch")
        labels, inverse = np.unique(ids, return_inverse=True)
        inverse = inverse.reshape(-1).astype(np.int64)
        if labels.size and labels[0] == -1:
            labels, inverse = labels[1:], inverse - 1
        triangle_patch = inverse
    if len(labels) == 0:
        raise HitscanError(f"{where}: groups puts no triangle in a patch; expected at least "
                           "one group")
    areas = np.bincount(triangle_patch[triangle_patch >= 0],
                        weights=_triangle_areas(mesh)[triangle_patch >= 0],
                        minlength=len(labels))
    if (areas <= 0).any():
        p = int(np.argmax(areas <= 0))
        raise HitscanError(f"{where}: group {int(labels[p])} has zero area (only degenerate "
                           "triangles); expected a patch with area > 0")
    return Patches(labels, triangle_patch, areas)


def _first_duplicate(ids: np.ndarray) -> int:
    values, counts = np.unique(ids, return_counts=True)
    return int(values[np.argmax(counts > 1)])


def grid_patches(mesh, cells: int = 8) -> np.ndarray:
    """A group id per triangle that cuts a scene into patches automatically: triangles whose
    centroids share a cell of a cells^3 grid over the bounding box and whose normals share a
    dominant axis and sign. Zero-area triangles get -1."""
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces)
    lo, hi = np.asarray(mesh.bounds, np.float64)
    centroid = v[f].mean(axis=1)
    cell = np.clip(((centroid - lo) / np.maximum(hi - lo, 1e-30) * cells).astype(np.int64),
                   0, cells - 1)
    n = face_normals(mesh)
    axis = np.argmax(np.abs(n), axis=1)
    direction = 2 * axis + (n[np.arange(len(n)), axis] < 0)
    key = ((cell[:, 0] * cells + cell[:, 1]) * cells + cell[:, 2]) * 6 + direction
    key[_triangle_areas(mesh) <= 0] = -1
    return key


def read_groups(path) -> np.ndarray:
    """One group id per triangle from a file: .npy, or text (one id per line or separated by
    commas or spaces; lines starting with # and a non-numeric first line, a CSV header, are
    skipped)."""
    return _read_numbers(path, "groups", int)


def read_values(path, what: str = "values") -> np.ndarray:
    """One number per patch (e.g. emission) from a file in read_groups' formats; what names
    the file in error messages."""
    return _read_numbers(path, what, float)


def _read_numbers(path, what: str, kind) -> np.ndarray:
    where = f"{what} file {os.fspath(path)!r}"
    if str(path).endswith(".npy"):
        try:
            values = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise HitscanError(f"{where}: cannot read it as a .npy array: {exc}") from None
        if values.ndim != 1 or values.dtype.kind not in ("iu" if kind is int else "iuf"):
            raise HitscanError(f"{where}: holds a {values.dtype} array of shape "
                               f"{values.shape}; expected one {'integer ' * (kind is int)}"
                               "value per entry")
        return values.astype(np.int64 if kind is int else np.float64)
    try:
        with open(path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise HitscanError(f"{where}: cannot read it: {exc}") from None
    values = []
    first = True
    for number, line in enumerate(lines, 1):
        tokens = line.replace(",", " ").replace(";", " ").split()
        if not tokens or tokens[0].startswith("#"):
            continue
        try:
            values.extend(_parse_number(tok, kind) for tok in tokens)
        except ValueError as exc:
            if first and not any(_is_number(tok) for tok in tokens):
                first = False
                continue  # a header
            raise HitscanError(f"{where}: line {number}: {exc}") from None
        first = False
    if not values:
        raise HitscanError(f"{where}: holds no values; expected one per entry")
    return np.array(values, np.int64 if kind is int else np.float64)


def _is_number(token: str) -> bool:
    try:
        float(token)
        return True
    except ValueError:
        return False


def _parse_number(token: str, kind):
    try:
        value = float(token)
    except ValueError:
        raise ValueError(f"{token!r} is not a number") from None
    if kind is int:
        if not value.is_integer():
            raise ValueError(f"{token!r} is not an integer group id")
        return int(value)
    if not math.isfinite(value):
        raise ValueError(f"{token!r} is not a finite number")
    return value


# --------------------------------------------------------------------------- sampling

def stratified_square(rows: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """(rows, n, 2) points in [0, 1)^2: each row is n jittered cells of a grid of about n
    cells (a random n of them when n is not a grid size), in random order, so that two rows
    pair their points at random. Every point is uniform on the square."""
    cols = math.ceil(math.sqrt(n))
    height = math.ceil(n / cols)
    cells = rng.permuted(np.broadcast_to(np.arange(cols * height), (rows, cols * height)),
                         axis=1)[:, :n]
    jitter = rng.random((rows, n, 2))
    return np.stack([(cells % cols + jitter[..., 0]) / cols,
                     (cells // cols + jitter[..., 1]) / height], axis=-1)


class PatchSampler:
    """Stratified, area-uniform points on patches (see stratified()), from the triangles of
    every patch laid end to end by cumulative area; zero-area triangles are left out."""

    def __init__(self, mesh, patches: Patches):
        area = _triangle_areas(mesh)
        member = (patches.triangle_patch >= 0) & (area > 0)
        # Triangles of patch 0, then of patch 1, ...; zero-area ones cannot be sampled.
        order = np.flatnonzero(member)
        order = order[np.argsort(patches.triangle_patch[order], kind="stable")]
        self.triangle = order
        self.area = area[order]
        end = np.cumsum(self.area)
        self.start = end - self.area
        self.end = end
        owner = patches.triangle_patch[order]
        self.first = np.searchsorted(owner, np.arange(len(patches)), side="left")
        self.last = np.searchsorted(owner, np.arange(len(patches)), side="right") - 1
        v = np.asarray(mesh.vertices, np.float64)
        f = np.asarray(mesh.faces)[order]
        self.v0 = v[f[:, 0]]
        self.e1 = v[f[:, 1]] - self.v0
        self.e2 = v[f[:, 2]] - self.v0
        self.normal = face_normals(mesh, order)
        self.basis = orthonormal_basis(self.normal)
        self.patch_start = self.start[self.first]
        self.patch_area = patches.areas

    def stratified(self, patch: np.ndarray, n: int, rng: np.random.Generator,
                   shuffle: bool = False):
        """n stratified points on each patch of patch (m,): (m * n, 3) points, row after
        row, and (m * n,) k, their triangles as indices into this sampler's arrays
        (normal[k], basis[0][k], basis[1][k]; triangle[k] is the mesh's id). shuffle=True
        puts each row in random order, so that pairing it with another row's points pairs
        them at random. Each patch's triangles get their share of the n points by area (a
        stratified draw along the cumulative areas), and each triangle's points a jittered
        grid of as many cells, mapped by the square-root warp: the estimate is unbiased,
        and smooth integrands vary little between strata."""
        m = len(patch)
        rows = np.repeat(patch, n)
        t = (np.arange(n) + rng.random((m, n))).reshape(-1) / n
        target = self.patch_start[rows] + t * self.patch_area[rows]
        k = np.searchsorted(self.end, target, side="right")
        k = np.clip(k, self.first[rows], self.last[rows])  # rounding at a patch's ends
        # t rises along each row, so one triangle's points of one row are contiguous.
        block = np.arange(m).repeat(n) * len(self.area) + k
        starts = np.flatnonzero(np.r_[True, block[1:] != block[:-1]])
        size = np.diff(np.r_[starts, len(block)])
        rank = np.arange(len(block)) - np.repeat(starts, size)
        # The triangle's grid: its cells in row-major order, stratified along that order.
        block_cols = np.ceil(np.sqrt(size)).astype(np.int64)
        block_cells = block_cols * -(-size // block_cols)
        cols = np.repeat(block_cols, size)
        cells = np.repeat(block_cells, size)
        cell = ((rank + rng.random(len(rank))) * (cells / np.repeat(size, size))).astype(np.int64)
        cell = np.minimum(cell, cells - 1)
        a = (cell % cols + rng.random(len(cell))) / cols
        b = (cell // cols + rng.random(len(cell))) * (cols / cells)
        # Square-root warp, p = v0 + sqrt(a) (1 - b) e1 + sqrt(a) b e2, written in place
        # (gathers by np.take: a third of the time of this line as plain expressions).
        w2 = np.sqrt(a)
        w1 = w2 * (1 - b)
        w2 *= b
        p = np.take(self.e1, k, axis=0)
        p *= w1[:, None]
        along = np.take(self.e2, k, axis=0)
        along *= w2[:, None]
        p += along
        p += np.take(self.v0, k, axis=0)
        if shuffle:
            order = rng.permuted(np.broadcast_to(np.arange(n), (m, n)), axis=1)
            order = (order + np.arange(m)[:, None] * n).reshape(-1)
            k, p = k[order], p[order]
        return p, k


def surface_offset(mesh) -> float:
    """How far sample points are lifted off their surface (SURFACE_OFFSET x scene scale)."""
    return SURFACE_OFFSET * max(float(np.max(np.abs(mesh.bounds))), 1e-30)


# --------------------------------------------------------------------------- estimators

class _Sums:
    """Running sums of the samples of every entry and of every row's total; all entries of a
    row have had the same number of samples (count)."""

    def __init__(self, p: int):
        self.count = np.zeros(p)
        self.sum = np.zeros((p, p))
        self.squares = np.zeros((p, p))
        self.row_sum = np.zeros(p)
        self.row_squares = np.zeros(p)

    @staticmethod
    def _stats(count, total, squares):
        n = np.maximum(count, 1)
        mean = total / n
        var = np.maximum(squares / n - mean * mean, 0.0) * n / np.maximum(n - 1, 1)
        return mean, np.sqrt(var / n)

    def estimate(self):
        return self._stats(self.count[:, None], self.sum, self.squares)

    def row_estimate(self):
        return self._stats(self.count, self.row_sum, self.row_squares)

    def add(self, part: dict) -> None:
        """A block's sums (_ray_block, _area_block), added where they belong. Blocks are
        added in the same order wherever they were computed, so the sums are bitwise the
        same on one machine and on a cluster."""
        first, stop = part["range"]
        if part["method"] == "rays":
            self.sum[first:stop] += part["total"]
            self.squares[first:stop] += part["squares"]
            self.count[first:stop] += part["n"]
            self.row_sum[first:stop] += part["row_sum"]
            self.row_squares[first:stop] += part["row_squares"]
        else:
            self.sum.reshape(-1)[first:stop] += part["total"]
            self.squares.reshape(-1)[first:stop] += part["squares"]
            if part["last"]:
                self.count += part["n"]


@dataclass
class _Context:
    """What every block of samples needs, built once (and shipped once to each worker of a
    cluster): the scene, the patches and their sampler, and the options."""

    scene: Any
    patches: Patches
    sampler: PatchSampler
    normals: np.ndarray | None
    offset: float
    two_sided: bool
    method: str
    seed: int


def _blocks(ctx: _Context, n: int) -> list[tuple[int, int]]:
    """The blocks of one round of n samples per entry: source patch ranges (rays) or ranges
    of ordered patch pairs (area), each about BATCH queries."""
    p_count = len(ctx.patches)
    if ctx.method == "rays":
        per_call = max(1, BATCH // (n * (2 if ctx.two_sided else 1)))
        total = p_count
    else:
        per_call = max(1, BATCH // n)
        total = p_count * p_count
    return [(first, min(first + per_call, total)) for first in range(0, total, per_call)]


def _block(ctx: _Context, round_index: int, block_index: int, first: int, stop: int, n: int,
           threads) -> dict:
    """The sums of one block, from its own random stream (the seed, the round and the
    block): the same numbers wherever and in whatever order blocks are computed."""
    rng = np.random.default_rng([ctx.seed, round_index, block_index])
    if ctx.method == "rays":
        return _ray_block(ctx, first, stop, n, rng, threads)
    return _area_block(ctx, first, stop, n, rng, threads)


def _ray_block(ctx: _Context, first: int, stop: int, n: int, rng, threads) -> dict:
    """n cosine-distributed rays from each patch in [first, stop) (two-sided: n pairs, one
    ray from each face, the second the first mirrored through the surface)."""
    sampler, patches, scene = ctx.sampler, ctx.patches, ctx.scene
    p_count = len(patches)
    source = np.arange(first, stop)
    rows = np.repeat(source, n)
    points, k = sampler.stratified(source, n, rng)
    normal = np.take(sampler.normal, k, axis=0)
    u = stratified_square(len(source), n, rng).reshape(-1, 2)
    d = cosine_directions(normal, u[:, 0], u[:, 1],
                          basis=(np.take(sampler.basis[0], k, axis=0),
                                 np.take(sampler.basis[1], k, axis=0)))
    patch_of, normals, two_sided, offset = (patches.triangle_patch, ctx.normals,
                                            ctx.two_sided, ctx.offset)
    hit = _first_patch(scene, points + offset * normal, d, patch_of, normals, two_sided,
                       threads)
    values = [hit]
    if two_sided:  # the same ray mirrored through the surface leaves from the back
        back = d - 2 * np.sum(d * normal, axis=1, keepdims=True) * normal
        values.append(_first_patch(scene, points - offset * normal, back, patch_of,
                                   normals, two_sided, threads))
    # Entry (source row r, patch j) of this block of rows is r * p_count + j.
    local = rows - first
    block = len(source) * p_count
    total = np.zeros(block)
    for h in values:
        ok = h >= 0
        total += np.bincount(local[ok] * p_count + h[ok], minlength=block)
    squares = total.copy()
    row_value = sum((h >= 0).astype(np.float64) for h in values)
    if two_sided:  # a sample that sees j from both faces counts 2, its square 4
        same = (values[0] >= 0) & (values[0] == values[1])
        squares += 2 * np.bincount(local[same] * p_count + values[0][same], minlength=block)
    return {"method": "rays", "range": (first, stop), "n": n,
            "total": total.reshape(len(source), p_count),
            "squares": squares.reshape(len(source), p_count),
            "row_sum": np.bincount(local, weights=row_value, minlength=len(source)),
            "row_squares": np.bincount(local, weights=row_value ** 2, minlength=len(source))}


def _first_patch(scene, origins, directions, patch_of, normals, two_sided, threads):
    """Patch index of each ray's first hit, -1 for a miss, a triangle in no patch, or (one
    sided) the back of a triangle."""
    hits = scene.intersect(origins, directions, threads=threads)
    prim = hits.prim
    hit = prim >= 0
    patch = np.full(len(prim), -1, np.int64)
    patch[hit] = patch_of[prim[hit]]
    if not two_sided:
        front = np.zeros(len(prim), bool)
        front[hit] = np.sum(directions[hit] * normals[prim[hit]], axis=1) < 0
        patch[~front] = -1
    return patch


def _area_block(ctx: _Context, first: int, stop: int, n: int, rng, threads) -> dict:
    """n point pairs for every ordered pair of patches in [first, stop) (pair i * P + j)."""
    sampler, patches, scene = ctx.sampler, ctx.patches, ctx.scene
    two_sided, offset = ctx.two_sided, ctx.offset
    p_count = len(patches)
    pair = np.arange(first, stop)
    i, j = np.divmod(pair, p_count)
    x, kx = sampler.stratified(i, n, rng)
    y, ky = sampler.stratified(j, n, rng, shuffle=True)
    nx, ny = np.take(sampler.normal, kx, axis=0), np.take(sampler.normal, ky, axis=0)
    d = y - x
    r2 = np.sum(d * d, axis=1)
    cos_x = np.sum(nx * d, axis=1)   # times r
    cos_y = -np.sum(ny * d, axis=1)  # times r
    if two_sided:
        facing = (r2 > 0) & (cos_x != 0) & (cos_y != 0)
    else:
        facing = (r2 > 0) & (cos_x > 0) & (cos_y > 0)
    facing &= kx != ky  # a flat triangle cannot see itself
    value = np.zeros(len(d))
    f = np.flatnonzero(facing)
    kernel = np.abs(cos_x[f] * cos_y[f]) / (np.pi * r2[f] ** 2)
    seen = scene.visible(x[f] + offset * np.sign(cos_x[f])[:, None] * nx[f],
                         y[f] + offset * np.sign(cos_y[f])[:, None] * ny[f],
                         eps=0.0, threads=threads)
    rows = np.repeat(pair, n)
    value[f] = kernel * seen * patches.areas[np.repeat(j, n)[f]]
    return {"method": "area", "range": (first, stop), "n": n,
            "last": stop == p_count * p_count,
            "total": np.bincount(rows - first, weights=value, minlength=len(pair)),
            "squares": np.bincount(rows - first, weights=value ** 2, minlength=len(pair))}


def _touching_patches(mesh, patches: Patches):
    """Two patches sharing a vertex position, or None."""
    inside = patches.triangle_patch >= 0
    _, position = np.unique(np.asarray(mesh.vertices), axis=0, return_inverse=True)
    corner = position.reshape(-1)[np.asarray(mesh.faces)[inside]].reshape(-1)
    owner = np.repeat(patches.triangle_patch[inside], 3)
    pairs = np.unique(np.stack([corner, owner], axis=1), axis=0)
    shared = np.flatnonzero(np.bincount(pairs[:, 0])[pairs[:, 0]] > 1)
    if len(shared) == 0:
        return None
    vertex = pairs[shared[0], 0]
    return tuple(pairs[pairs[:, 0] == vertex, 1][:2])


# --------------------------------------------------------------------------- the result

@dataclass(frozen=True)
class ViewFactors:
    """View factors between patches: F[i, j] and its standard error stderr[i, j], rows and
    columns in the order of labels (the group ids). Unpacks as F, stderr = view_factors(...)."""

    F: np.ndarray
    stderr: np.ndarray
    labels: np.ndarray        # (P,) group id of each row/column
    areas: np.ndarray         # (P,) patch areas
    row_sums: np.ndarray      # (P,) sum of each row of F
    row_stderr: np.ndarray    # (P,) standard error of each row sum
    samples: int              # samples per entry (rays per patch, or point pairs per pair)
    method: str
    two_sided: bool
    seconds: float

    def __iter__(self):
        yield self.F
        yield self.stderr

    def checks(self) -> dict:
        """Reciprocity (A_i F_ij = A_j F_ji) and closure (rows summing to 1, which holds only
        in a closed enclosure seen from the front), each with its worst entry in standard
        errors (z). Nothing is corrected."""
        a = self.areas
        # F_ij against what reciprocity makes of F_ji, in units of F_ij.
        mirrored = (a[None, :] / a[:, None]) * self.F.T
        diff = self.F - mirrored
        sd = np.hypot(self.stderr, (a[None, :] / a[:, None]) * self.stderr.T)
        z = _z(diff, sd)
        upper = np.triu(np.ones_like(self.F, bool), 1)
        pair = np.unravel_index(np.argmax(np.where(upper, z, -1)), self.F.shape) \
            if len(a) > 1 else (0, 0)
        worst_abs = float(np.max(np.abs(diff[upper]))) if len(a) > 1 else 0.0
        closure = self.row_sums - 1.0
        rz = _z(closure, self.row_stderr)
        row = int(np.argmax(np.abs(closure)))
        return {
            "reciprocity": {"max_abs": worst_abs,
                            "max_z": float(z[pair]) if len(a) > 1 else 0.0,
                            "worst_pair": (int(pair[0]), int(pair[1]))},
            "closure": {"row_sums": self.row_sums.copy(),
                        "max_abs": float(np.abs(closure[row])),
                        "z": float(rz[row]), "worst_row": row},
        }

    def format_checks(self) -> str:
        """checks() as lines of text, with group ids."""
        c = self.checks()
        r, cl = c["reciprocity"], c["closure"]
        i, j = r["worst_pair"]
        lab = self.labels
        lines = [f"reciprocity  A_i F_ij = A_j F_ji: largest difference {r['max_abs']:.2e} "
                 f"(in F_ij), worst {r['max_z']:.1f} standard errors, groups {lab[i]}, {lab[j]}",
                 f"closure      rows sum to {cl['row_sums'].min():.6f} .. "
                 f"{cl['row_sums'].max():.6f}; farthest from 1 by {cl['max_abs']:.2e} "
                 f"({cl['z']:.1f} standard errors), group {lab[cl['worst_row']]} "
                 "(1 only in a closed enclosure)"]
        return "\n".join(lines)


def _z(diff: np.ndarray, sd: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sd > 0, np.abs(diff) / sd, np.where(diff == 0, 0.0, np.inf))


# --------------------------------------------------------------------------- the estimator

def _positive_int(where, name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise HitscanError(f"{where}: {name} = {value!r}; expected an integer >= 1")
    return int(value)


class _BlockRunner:
    """Computes the blocks of rounds of samples, in order: here, one after the other, or on
    a Dask cluster (client), the context shipped once to every worker and every block of
    the rounds given submitted at once; either way yields (block sums, samples the round
    completed when it is its last block, else 0) in (round, block) order."""

    def __init__(self, ctx: _Context, threads, client=None):
        self.ctx, self.threads, self.client = ctx, threads, client
        self.shipped = None
        if client is not None:
            from ..distributed import ship

            self.shipped = ship(client, ctx)

    def __call__(self, rounds):
        work = [(r, b, first, stop, n, b == len(blocks) - 1)
                for r, n in rounds for blocks in [_blocks(self.ctx, n)]
                for b, (first, stop) in enumerate(blocks)]
        if self.client is None:
            for r, b, first, stop, n, last in work:
                yield _block(self.ctx, r, b, first, stop, n, self.threads), n if last else 0
            return
        from ..distributed import run_blocks

        for (r, b, first, stop, n, last), part in zip(work, run_blocks(
                self.client, self.shipped, _block_task, [w[:5] for w in work])):
            yield part, n if last else 0

    def close(self):
        if self.shipped is not None:
            self.shipped.release()


def _block_task(ctx, spec, threads):
    """One block on a cluster's worker (spec: round, block, first, stop, n)."""
    return _block(ctx, *spec, threads)


def view_factors(mesh: Any, groups: Any, *, samples: int = DEFAULT_SAMPLES,
                 target_stderr: float | None = None, method: str = "rays",
                 two_sided: bool = False, seed: int = 0, threads: int | None = None,
                 progress: bool = False, client: Any = None) -> ViewFactors:
    """Monte Carlo view factors between the patches of mesh given by groups.

    mesh: a hitscan.Scene (its mesh and structure are used) or anything hitscan.build takes.
    groups: one integer group id per triangle (-1 = in no patch; it still blocks the view),
        or a list of lists of triangle indices; see make_patches.
    samples: samples per entry: rays from each patch (method="rays"; two-sided, a ray from
        each face) or point pairs per ordered pair of patches (method="area"). With
        target_stderr, the most per entry.
    target_stderr: add rounds of samples until every entry's standard error is below it (or
        samples is reached). An entry that no sample has reached yet reports 0.
    method: "rays" (default) or "area"; see the module's description.
    two_sided: patches emit and receive on both faces (|cos|).
    seed: the random streams (an integer >= 0); the same seed, mesh and options give the
        same result, here or on a cluster: each block of samples (a range of source patches,
        or of patch pairs, per round) draws from a stream of its own.
    threads: for the ray queries (default: the scene's; on a cluster, each worker's share of
        its cores, see hitscan.distributed).
    progress: show a progress bar (tqdm, on stderr).
    client: a dask.distributed Client: the blocks of samples run on its workers (the scene
        and patches shipped once to each), and their sums are added here in the same order
        as on one machine, so that F and stderr are bitwise the single-machine ones.
    Returns a ViewFactors: F, stderr = result; result.checks() reports reciprocity and closure.
    """
    from ..api import Scene, build

    where = "view_factors()"
    scene = mesh if isinstance(mesh, Scene) else build(mesh)
    mesh = scene.mesh
    patches = make_patches(mesh, groups, where)
    samples = _positive_int(where, "samples", samples)
    if method not in METHODS:
        raise HitscanError(f"{where}: method = {method!r}; expected one of {', '.join(METHODS)}")
    if target_stderr is not None and (isinstance(target_stderr, bool) or not isinstance(
            target_stderr, numbers.Real) or not 0 < float(target_stderr) < math.inf):
        raise HitscanError(f"{where}: target_stderr = {target_stderr!r}; expected a number > 0")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise HitscanError(f"{where}: seed = {seed!r}; expected an integer")
    two_sided = bool(two_sided)

    if method == "area":
        touching = _touching_patches(mesh, patches)
        if touching is not None:
            a, b = (int(patches.labels[p]) for p in touching)
            warnings.warn(f"{where}: method='area' with patches that touch (groups {a} and {b} "
                          "share a vertex): near the contact the kernel grows as 1/r^2, the "
                          "error is heavy-tailed and its standard error too small there; "
                          "method='rays' has no such limit", stacklevel=2)

    start = time.perf_counter()
    if int(seed) < 0:
        raise HitscanError(f"{where}: seed = {seed!r}; expected an integer >= 0")
    ctx = _Context(scene, patches, PatchSampler(mesh, patches),
                   face_normals(mesh) if method == "rays" else None, surface_offset(mesh),
                   two_sided, method, int(seed))
    p_count = len(patches)
    sums = _Sums(p_count)
    queries_per_sample = p_count * (2 if two_sided else 1) if method == "rays" else p_count ** 2
    round_size = max(1, min(BATCH, ROUND_QUERIES // queries_per_sample))
    goal = samples if target_stderr is None else min(samples, TARGET_FIRST_ROUND)

    tqdm = require("tqdm", "view_factors(progress=True)").tqdm

    bar = tqdm(total=goal, desc="view factors", unit="samples", file=sys.stderr,
               disable=not progress, leave=False)
    run = _BlockRunner(ctx, threads, client)
    done, round_index = 0, 0
    try:
        while done < goal:
            # Every round up to the goal is known: a cluster gets all their blocks at once.
            rounds = []
            while done < goal:
                n = min(round_size, goal - done)
                rounds.append((round_index, n))
                round_index += 1
                done += n
            for part, samples_done in run(rounds):
                sums.add(part)
                if samples_done:
                    bar.update(samples_done)
            if target_stderr is not None and done >= goal:
                worst = float(sums.estimate()[1].max())
                if worst <= target_stderr or done >= samples:
                    break
                needed = math.ceil(done * (worst / float(target_stderr)) ** 2)
                goal = min(samples, max(done + 1, min(needed, int(done * TARGET_GROWTH))))
                bar.total = goal
                bar.refresh()
    finally:
        run.close()
        bar.close()

    F, stderr = sums.estimate()
    if method == "rays":
        row_sums, row_stderr = sums.row_estimate()
    else:  # independent samples per entry
        row_sums, row_stderr = F.sum(axis=1), np.sqrt(np.sum(stderr ** 2, axis=1))
    return ViewFactors(F, stderr, patches.labels, patches.areas, row_sums, row_stderr, done,
                       method, two_sided, time.perf_counter() - start)


# --------------------------------------------------------------------------- exact values

def exact_parallel_discs(radius_from: float, radius_to: float, distance: float) -> float:
    """Coaxial parallel discs facing each other (Howell's catalogue, C-41): from the disc of
    radius_from to the one of radius_to, distance apart."""
    r1, r2 = radius_from / distance, radius_to / distance
    x = 1 + (1 + r2 * r2) / (r1 * r1)
    return 0.5 * (x - math.sqrt(x * x - 4 * (r2 / r1) ** 2))


def exact_parallel_rectangles(a: float, b: float, distance: float) -> float:
    """Identical a x b rectangles, parallel, directly opposite each other (Howell, C-11)."""
    x, y = a / distance, b / distance
    sx, sy = math.sqrt(1 + x * x), math.sqrt(1 + y * y)
    return 2 / (math.pi * x * y) * (
        math.log(sx * sy / math.sqrt(1 + x * x + y * y))
        + x * sy * math.atan(x / sy) + y * sx * math.atan(y / sx)
        - x * math.atan(x) - y * math.atan(y))


def exact_perpendicular_rectangles(shared: float, width_from: float, height_to: float) -> float:
    """Two perpendicular rectangles with a common edge of length shared (Howell, C-14): from
    the one extending width_from away from the edge to the one extending height_to."""
    w, h = width_from / shared, height_to / shared
    w2, h2 = w * w, h * h
    s = math.sqrt(w2 + h2)
    log_term = (math.log((1 + w2) * (1 + h2) / (1 + w2 + h2))
                + w2 * math.log(w2 * (1 + w2 + h2) / ((1 + w2) * (w2 + h2)))
                + h2 * math.log(h2 * (1 + w2 + h2) / ((1 + h2) * (w2 + h2))))
    return (w * math.atan(1 / w) + h * math.atan(1 / h) - s * math.atan(1 / s)
            + 0.25 * log_term) / (math.pi * w)


def polygon_area(polygon: np.ndarray) -> float:
    """Area of a planar polygon given as (K, 3) vertices in order."""
    p = np.asarray(polygon, np.float64)
    return 0.5 * float(np.linalg.norm(np.sum(np.cross(p, np.roll(p, -1, axis=0)), axis=0)))


def exact_polygons(polygon_from: np.ndarray, polygon_to: np.ndarray, nodes: int = 16) -> float:
    """View factor between two planar polygons that see each other whole (nothing between
    them, each entirely in front of the other) and do not touch, by the contour-integral form
    of Stokes' theorem, A_1 F_12 = 1/(2 pi) * |sum over edge pairs of the integral of
    ln(r) dl_1 . dl_2|, with Gauss-Legendre nodes per edge: exact to rounding for
    separated polygons, so it gives the reference of a polygonal disc rather than the disc's."""
    g, w = np.polynomial.legendre.leggauss(nodes)
    s, w = (g + 1) / 2, w / 2

    def edge_nodes(polygon):
        p = np.asarray(polygon, np.float64)
        d = np.roll(p, -1, axis=0) - p                       # edge vectors (E, 3)
        x = p[:, None, :] + s[None, :, None] * d[:, None, :]  # (E, nodes, 3)
        return x.reshape(-1, 3), d

    x1, d1 = edge_nodes(polygon_from)
    x2, d2 = edge_nodes(polygon_to)
    ww = np.tile(w, len(d1))[:, None] * np.tile(w, len(d2))[None, :]
    log_r = 0.5 * np.log(np.sum((x1[:, None, :] - x2[None, :, :]) ** 2, axis=2))
    per_pair = (ww * log_r).reshape(len(d1), nodes, len(d2), nodes).sum(axis=(1, 3))
    total = float(np.sum(per_pair * (d1 @ d2.T)))
    return abs(total) / (2 * math.pi * polygon_area(polygon_from))
