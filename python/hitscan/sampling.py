"""Sampling and scattering on numpy arrays of directions (N, 3), shared by the renderer, the
view factors and the benchmark's rays (numpy only: part of the core).

    u1, u2 = stratified_2d(rng, n, strata)        # jittered grid numbers in [0, 1)
    d = cosine_directions(normals, u1, u2)        # cosine-weighted hemisphere
    p, pdf = triangle_points(v0, v1, v2, u1, u2)  # uniform points on triangles
    r = reflect(d, n); t, ok = refract(d, n, eta); f = fresnel_dielectric(cos_i, eta)

Directions and normals are float64. `reflect` and `refract` take the incoming direction d
(pointing towards the surface) and a unit normal on the side d comes from (dot(d, n) < 0).
"""

from __future__ import annotations

import numpy as np


__all__ = ["cosine_directions", "face_normals", "fresnel_dielectric", "orthonormal_basis", "reflect", "refract",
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


def face_normals(mesh, prim=None) -> np.ndarray:
    """(F, 3) float64 unit geometric normals (of the faces prim only, if given); zero rows for
    degenerate (zero-area) faces."""
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces)
    if prim is not None:
        f = f[prim]
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    # where= leaves the degenerate rows at zero instead of warning about 0/0.
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def orthonormal_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors t, s completing each unit normal n to a right-handed frame (t, s, n)."""
    n = normals
    # Branchless orthonormal basis (Duff et al. 2017), fine for any unit n.
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    s = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t, s


def cosine_directions(normals: np.ndarray, u1: np.ndarray, u2: np.ndarray,
                      basis: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Cosine-weighted unit directions about each unit normal (Malley's method: uniform points
    on the unit disc, lifted to the hemisphere) from numbers u1, u2 in [0, 1): stratified
    inputs give stratified directions. basis: orthonormal_basis(normals), when the caller
    has it already (e.g. gathered from per-triangle frames)."""
    t, s = orthonormal_basis(normals) if basis is None else basis
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    z = np.sqrt(np.maximum(0.0, 1 - u1))
    d = (r * np.cos(phi))[:, None] * t  # summed in place, in the order of the plain expression
    d += (r * np.sin(phi))[:, None] * s
    d += z[:, None] * normals
    return d
