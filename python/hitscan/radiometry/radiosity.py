"""Radiosity: the diffuse energy balance between patches, B = E + rho * (F B).

    vf = hitscan.view_factors(mesh, groups)
    result = hitscan.solve_radiosity(vf, emission, reflectance)
    result.radiosity                 # B: power leaving each patch per unit area
    result.energy_balance()          # emitted = absorbed + escaped, up to the error of F

B_i is what patch i emits (E_i) plus the share rho_i it reflects of what arrives on it,
H_i = sum_j F_ij B_j (per unit area: reciprocity turns A_j B_j F_ji into A_i F_ij B_j). The
iteration converges when every row of rho F sums below 1, which physical reflectances
(< 1) and view factors (rows <= 1 for one-sided patches) ensure.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._core import HitscanError

METHODS = ("gauss-seidel", "jacobi")

#: Relative change (residual / largest B) at which the iteration stops by default.
DEFAULT_TOLERANCE = 1e-10


@dataclass(frozen=True)
class Radiosity:
    """The solved balance; arrays are (P,) or (P, C) like the emission."""

    radiosity: np.ndarray    # B: leaving each patch per unit area
    irradiance: np.ndarray   # H = F B: arriving per unit area
    emission: np.ndarray     # E, as given
    reflectance: np.ndarray  # rho, broadcast to E's shape
    F: np.ndarray
    areas: np.ndarray | None  # patch areas, when solved from a ViewFactors
    iterations: int
    residual: float          # max |E + rho F B - B| / max |B| at the end

    def energy_balance(self, areas: Any = None) -> dict:
        """Powers (area x per-unit-area values, summed over patches, per channel): emitted,
        absorbed (1 - rho of what arrives), escaped (what leaves patches towards no patch:
        B times 1 - the row sum of F) and imbalance = emitted - absorbed - escaped, which is
        zero for exact, reciprocal view factors."""
        where = "Radiosity.energy_balance()"
        a = self.areas if areas is None else np.asarray(areas, np.float64)
        if a is None:
            raise HitscanError(f"{where}: no patch areas; pass areas=, or solve from the "
                               "ViewFactors that view_factors() returns")
        if a.shape != (len(self.F),):
            raise HitscanError(f"{where}: areas has shape {a.shape}; expected "
                               f"({len(self.F)},), one per patch")
        a = a.reshape((-1,) + (1,) * (self.radiosity.ndim - 1))
        escaping = (1 - self.F.sum(axis=1)).reshape(a.shape)
        emitted = np.sum(a * self.emission, axis=0)
        absorbed = np.sum(a * (1 - self.reflectance) * self.irradiance, axis=0)
        escaped = np.sum(a * self.radiosity * escaping, axis=0)
        return {"emitted": emitted, "absorbed": absorbed, "escaped": escaped,
                "imbalance": emitted - absorbed - escaped}


def _values(where: str, name: str, value: Any) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise HitscanError(f"{where}: {name} cannot be read as numbers ({exc})") from None
    if not np.all(np.isfinite(arr)):
        k = np.unravel_index(np.argmax(~np.isfinite(arr)), arr.shape)
        raise HitscanError(f"{where}: {name}{list(k)} = {arr[k]}; expected finite numbers")
    return arr


def _check_range(where: str, name: str, arr: np.ndarray, bad: np.ndarray, expected: str):
    if bad.any():
        k = np.unravel_index(np.argmax(bad), arr.shape)
        index = "[" + ", ".join(map(str, k)) + "]" if arr.ndim else ""
        raise HitscanError(f"{where}: {name}{index} = {arr[k]:g}; expected {expected}")


def solve_radiosity(F: Any, emission: Any, reflectance: Any, *, method: str = "gauss-seidel",
                    tol: float = DEFAULT_TOLERANCE, max_iterations: int = 10_000) -> Radiosity:
    """Solve B = E + rho * (F B) by iteration, starting from B = E.

    F: (P, P) view factors, or the ViewFactors of view_factors() (its areas are kept for
        energy_balance()).
    emission: (P,) or (P, C) (C channels, e.g. RGB), >= 0.
    reflectance: a scalar, (P,) or E's shape; each 0 <= rho < 1.
    method: "gauss-seidel" (default: each patch uses the others' newest values, about twice
        as fast to converge) or "jacobi" (one matrix product per sweep).
    tol: stop when max |E + rho F B - B| <= tol * max |B|.
    Raises HitscanError on bad shapes or values, or when max_iterations pass first.
    """
    where = "solve_radiosity()"
    areas = getattr(F, "areas", None)
    F = _values(where, "F", getattr(F, "F", F))
    if F.ndim != 2 or F.shape[0] != F.shape[1] or F.shape[0] == 0:
        raise HitscanError(f"{where}: F has shape {F.shape}; expected a square (P, P) matrix")
    _check_range(where, "F", F, F < 0, "view factors >= 0")
    p = len(F)
    e = _values(where, "emission", emission)
    if e.ndim not in (1, 2) or e.shape[0] != p:
        raise HitscanError(f"{where}: emission has shape {e.shape} but F is {p} x {p}; "
                           f"expected ({p},) or ({p}, C), one row per patch")
    _check_range(where, "emission", e, e < 0, ">= 0")
    rho = _values(where, "reflectance", reflectance)
    _check_range(where, "reflectance", rho, (rho < 0) | (rho >= 1), "0 <= reflectance < 1")
    if rho.ndim == 1 and e.ndim == 2 and rho.shape == (p,):
        rho = rho[:, None]
    try:
        rho = np.broadcast_to(rho, e.shape)
    except ValueError:
        raise HitscanError(f"{where}: reflectance has shape {rho.shape}; expected a scalar, "
                           f"({p},) or {e.shape} like the emission") from None
    if method not in METHODS:
        raise HitscanError(f"{where}: method = {method!r}; expected one of {', '.join(METHODS)}")
    if isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not tol > 0:
        raise HitscanError(f"{where}: tol = {tol!r}; expected a number > 0")
    if (isinstance(max_iterations, bool) or not isinstance(max_iterations, numbers.Integral)
            or max_iterations < 1):
        raise HitscanError(f"{where}: max_iterations = {max_iterations!r}; expected an "
                           "integer >= 1")

    b = e.copy()
    residual = _residual(F, e, rho, b)
    iterations = 0
    while residual > tol and iterations < max_iterations:
        if method == "jacobi":
            b = e + rho * (F @ b)
        else:
            for i in range(p):
                b[i] = e[i] + rho[i] * (F[i] @ b)
        iterations += 1
        residual = _residual(F, e, rho, b)
    if residual > tol:
        bound = float(np.max(np.max(rho, axis=tuple(range(1, rho.ndim))) * F.sum(axis=1)))
        raise HitscanError(f"{where}: no convergence after {iterations} iterations (residual "
                           f"{residual:.3g}, tol {tol:g}); rows of reflectance x F sum to up "
                           f"to {bound:.4f}; expected below 1")
    return Radiosity(b, F @ b, e, np.array(rho), F, None if areas is None else
                     np.asarray(areas, np.float64), iterations, residual)


def _residual(F, e, rho, b) -> float:
    scale = float(np.max(np.abs(b)))
    if scale == 0.0:
        return 0.0
    return float(np.max(np.abs(e + rho * (F @ b) - b))) / scale


def point_light_irradiance(scene, groups: Any, light: Any, *, samples: int = 256,
                           two_sided: bool = False, seed: int = 0) -> np.ndarray:
    """(P,) mean irradiance of each patch from a point light of unit intensity at light:
    cos / d^2 over stratified points on the patch, 0 where something hides the light (or,
    one-sided, where the patch faces away from it)."""
    from .viewfactor import PatchSampler, make_patches, surface_offset

    where = "point_light_irradiance()"
    patches = make_patches(scene.mesh, groups, where)
    position = _values(where, "light", light)
    if position.shape != (3,):
        raise HitscanError(f"{where}: light has shape {position.shape}; expected (3,)")
    if isinstance(samples, bool) or not isinstance(samples, numbers.Integral) or samples < 1:
        raise HitscanError(f"{where}: samples = {samples!r}; expected an integer >= 1")
    rng = np.random.default_rng(seed)
    sampler = PatchSampler(scene.mesh, patches)
    offset = surface_offset(scene.mesh)
    result = np.zeros(len(patches))
    per_call = max(1, (1 << 18) // samples)
    for first in range(0, len(patches), per_call):
        source = np.arange(first, min(first + per_call, len(patches)))
        x, k = sampler.stratified(source, samples, rng)
        n = sampler.normal[k]
        d = position - x
        d2 = np.sum(d * d, axis=1)
        cos = np.sum(n * d, axis=1) / np.sqrt(np.maximum(d2, 1e-300))
        lit = (np.abs(cos) if two_sided else np.maximum(cos, 0.0)) / np.maximum(d2, 1e-300)
        lift = np.where(cos < 0, -offset, offset)[:, None] * n
        lit *= scene.visible(x + lift, np.broadcast_to(position, x.shape), eps=0.0)
        result[source] = lit.reshape(len(source), samples).mean(axis=1)
    return result


@dataclass(frozen=True)
class PatchLighting:
    """What light_patches() computed: the view factors, the solved balance, and each
    triangle's patch radiosity (NaN for triangles in no patch), ready for render()."""

    view_factors: Any
    radiosity: Radiosity
    triangle_values: np.ndarray


def light_patches(scene, groups: Any, *, emission: Any = None, light: Any = None,
                  reflectance: Any = 0.7, samples: int = 4096, two_sided: bool = False,
                  seed: int = 0, progress: bool = False) -> PatchLighting:
    """View factors between the patches of scene, then their radiosity: emission per patch
    as given, or (light = a point) the light's direct irradiance times the reflectance, so
    that B is the light's first bounce plus every later one. samples: rays per patch."""
    from .viewfactor import make_patches, view_factors

    where = "light_patches()"
    if (emission is None) == (light is None):
        raise HitscanError(f"{where}: give either emission (one value per patch) or light (a "
                           "point light's position)")
    patches = make_patches(scene.mesh, groups, where)
    vf = view_factors(scene, patches, samples=samples, two_sided=two_sided, seed=seed,
                      progress=progress)
    if emission is None:
        rho = _values(where, "reflectance", reflectance)
        if rho.shape not in ((), (len(patches),)):
            raise HitscanError(f"{where}: reflectance has shape {rho.shape}; expected a "
                               f"scalar or ({len(patches)},), one per patch")
        emission = rho * point_light_irradiance(scene, patches, light, two_sided=two_sided,
                                                seed=seed)
    result = solve_radiosity(vf, emission, reflectance)
    b = result.radiosity
    b = b if b.ndim == 1 else b.mean(axis=1)
    values = np.full(scene.mesh.triangle_count, np.nan)
    inside = patches.triangle_patch >= 0
    values[inside] = b[patches.triangle_patch[inside]]
    return PatchLighting(vf, result, values)
