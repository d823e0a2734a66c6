"""The Kalman measurement update for one scalar measurement (Joseph form, no inversion).

With a diagonal R the measurements of an epoch are processed one at a time, so the
gain needs a division by the scalar innovation variance instead of a matrix inverse:

    s = h P hᵀ + r                     (innovation variance)
    k = P hᵀ / s                       (gain)
    δx ← δx + k (y − h δx)             (y: measured minus predicted, at the nominal)
    P ← (I − k h) P (I − k h)ᵀ + k r kᵀ  (Joseph form: stays symmetric positive
                                           semi-definite under rounding)

The Joseph product is expanded so that it costs O(m²) for an (m, m) P:
with u = P hᵀ (= k s), (I − k h) P (I − k h)ᵀ + r k kᵀ = P − k uᵀ − u kᵀ + (s) k kᵀ.
Compiled with numba.  :func:`sequential_updates` processes all rows of an epoch in one
compiled call: each row is first tested against the χ²(1) gate with its innovation
variance, then applied.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def innovation_variance(P: np.ndarray, h: np.ndarray, r: float, u: np.ndarray) -> float:
    """s = h P hᵀ + r; fills u = P hᵀ (scratch, (m,)).  h is a dense (m,) row."""
    m = P.shape[0]
    nz = np.empty(m, dtype=np.int64)  # the row's non-zeros (a GNSS row has about 10)
    k = 0
    for j in range(m):
        if h[j] != 0.0:
            nz[k] = j
            k += 1
    s = r
    for i in range(m):
        acc = 0.0
        for jj in range(k):
            j = nz[jj]
            acc += P[i, j] * h[j]
        u[i] = acc
    for jj in range(k):
        s += h[nz[jj]] * u[nz[jj]]
    return s


@njit(cache=True)
def joseph_update(P: np.ndarray, dx: np.ndarray, h: np.ndarray, y: float, r: float,
                  s: float, u: np.ndarray) -> float:
    """Apply one scalar measurement; returns the innovation y − h δx used.

    Args:
        P: (m, m) covariance, updated in place.
        dx: (m,) error-state estimate, updated in place.
        h: (m,) measurement row; y: measured minus predicted at the nominal state;
        r: measurement variance; s, u: from :func:`innovation_variance`.
    """
    m = P.shape[0]
    nu = y
    for i in range(m):
        nu -= h[i] * dx[i]
    inv_s = 1.0 / s
    for i in range(m):
        dx[i] += u[i] * inv_s * nu
    # the product is symmetric: the upper triangle, mirrored
    for i in range(m):
        ki = u[i] * inv_s
        for j in range(i, m):
            kj = u[j] * inv_s
            a = P[i, j] - ki * u[j] - u[i] * kj + s * ki * kj
            P[i, j] = a
            P[j, i] = a
    return nu


USED = 0
"""Outcome of a row in :func:`sequential_updates`: applied."""
GATED = 1
"""Outcome: rejected by the innovation test."""
MISSING = 2
"""Outcome: no finite innovation (measurement or prediction missing)."""


@njit(cache=True)
def sequential_updates(P: np.ndarray, dx: np.ndarray, H: np.ndarray, y: np.ndarray,
                       r: np.ndarray, r_gate: np.ndarray, gate: float, u: np.ndarray,
                       outcome: np.ndarray, nu_out: np.ndarray, s_out: np.ndarray) -> int:
    """Sequential scalar updates of rows H (S, m) with innovations y at the nominal state.

    Each row is tested first: (y − h δx)² / (h P hᵀ + r_gate) > gate rejects it
    (``r_gate`` the single-epoch variance, ``r`` the one the update uses).  Writes per
    row the outcome (:data:`USED`, :data:`GATED`, :data:`MISSING`), the innovation and
    its variance h P hᵀ + r (NaN when missing); returns the number of rows used.
    """
    n_used = 0
    m = P.shape[0]
    for j in range(H.shape[0]):
        if not math.isfinite(y[j]):
            outcome[j] = MISSING
            nu_out[j] = math.nan
            s_out[j] = math.nan
            continue
        h = H[j]
        s = innovation_variance(P, h, r[j], u)
        nu = y[j]
        for i in range(m):
            nu -= h[i] * dx[i]
        nu_out[j] = nu
        s_out[j] = s
        if nu * nu / (s - r[j] + r_gate[j]) > gate:
            outcome[j] = GATED
            continue
        joseph_update(P, dx, h, y[j], r[j], s, u)
        outcome[j] = USED
        n_used += 1
    return n_used
