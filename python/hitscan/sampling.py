"""Sampling and scattering helpers of the renderer, on numpy arrays of directions (N, 3).

    u1, u2 = stratified_2d(rng, n, strata)        # jittered grid numbers in [0, 1)
    d = cosine_directions(normals, u1, u2)        # cosine-weighted hemisphere (rays.py)
    p, pdf = triangle_points(v0, v1, v2, u1, u2)  # uniform points on triangles
    r = reflect(d, n); t, ok = refract(d, n, eta); f = fresnel_dielectric(cos_i, eta)

Directions and normals are float64. `reflect` and `refract` take the incoming direction d
(pointing towards the surface) and a unit normal on the side d comes from (dot(d, n) < 0).
"""

from __future__ import annotations

import numpy as np

from .rays import cosine_directions, orthonormal_basis

__all__ = ["cosine_directions", "fresnel_dielectric", "orthonormal_basis", "reflect", "refract",
           "stratified_2d", "triangle_points", "unit"]


def unit(v: np.ndarray) -> np.ndarray:
    """Rows of v scaled to unit length (zero rows stay zero)."""
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v, dtype=np.float64), where=length > 0)


def stratified_2d(rng: np.random.Generator, count: int, strata: int) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """count x strata numbers (u1, u2), shaped (count, strata): for each of count points, one
    jittered sample in each cell of a k x k grid over [0, 1)^2 (strata = k * k), or plain
    uniform numbers when strata is not a square. Stratified light and hemisphere samples
    converge faster than independent ones (penumbrae and AO get less noisy for the same rays).
    """
    k = int(round(np.sqrt(strata)))
    if k * k != strata:
        return rng.random((count, strata)), rng.random((count, strata))
    cell = np.arange(strata)
    u1 = (cell % k + rng.random((count, strata))) / k
    u2 = (cell // k + rng.random((count, strata))) / k
    return u1, u2


def triangle_points(v0: np.ndarray, v1: np.ndarray, v2: np.ndarray, u1: np.ndarray,
                    u2: np.ndarray) -> np.ndarray:
    """Uniform points on triangles (v0, v1, v2 rows) from numbers in [0, 1): the square-root
    warp, area-preserving, so stratified numbers stay stratified on the triangle."""
    s = np.sqrt(u1)[:, None]
    b1 = (1 - s)
    b2 = u2[:, None] * s
    return b1 * v0 + (s - b2) * v1 + b2 * v2


def reflect(d: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Mirror direction of d about the normal n: d - 2 (d.n) n (same length as d)."""
    return d - 2 * np.sum(d * n, axis=1, keepdims=True) * n


def refract(d: np.ndarray, n: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Snell's law for unit d through a surface with unit normal n (dot(d, n) < 0), eta =
    n_incident / n_transmitted per row. Returns unit transmitted directions and a mask that is
    False under total internal reflection (those rows are zero)."""
    eta = np.broadcast_to(np.asarray(eta, np.float64), (len(d),))
    cos_i = -np.sum(d * n, axis=1)
    sin2_t = eta * eta * np.maximum(0.0, 1 - cos_i * cos_i)
    ok = sin2_t <= 1
    cos_t = np.sqrt(np.maximum(0.0, 1 - sin2_t))
    t = eta[:, None] * d + (eta * cos_i - cos_t)[:, None] * n
    t[~ok] = 0
    return t, ok


def fresnel_dielectric(cos_i: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance of a dielectric interface for the cosine of incidence
    cos_i >= 0 and eta = n_incident / n_transmitted (exact, not Schlick's approximation):
    1 under total internal reflection."""
    cos_i = np.clip(cos_i, 0.0, 1.0)
    eta = np.broadcast_to(np.asarray(eta, np.float64), cos_i.shape)
    sin2_t = eta * eta * (1 - cos_i * cos_i)
    tir = sin2_t >= 1
    cos_t = np.sqrt(np.maximum(0.0, 1 - sin2_t))
    r_s = (eta * cos_i - cos_t) / np.maximum(eta * cos_i + cos_t, 1e-300)
    r_p = (cos_i - eta * cos_t) / np.maximum(cos_i + eta * cos_t, 1e-300)
    return np.where(tir, 1.0, 0.5 * (r_s * r_s + r_p * r_p))
