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
Compiled with numba; the innovation test (χ² gate) is left to the caller, which
needs s before deciding.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def innovation_variance(P: np.ndarray, h: np.ndarray, r: float, u: np.ndarray) -> float:
    """s = h P hᵀ + r; fills u = P hᵀ (scratch, (m,)).  h is a dense (m,) row."""
    m = P.shape[0]
    s = r
    for i in range(m):
        acc = 0.0
        for j in range(m):
            if h[j] != 0.0:
                acc += P[i, j] * h[j]
        u[i] = acc
        s += h[i] * acc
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
    k = u / s
    for i in range(m):
        dx[i] += k[i] * nu
    for i in range(m):
        for j in range(m):
            P[i, j] += -k[i] * u[j] - u[i] * k[j] + s * k[i] * k[j]
    return nu
