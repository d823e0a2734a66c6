"""The Kalman measurement update for one scalar measurement (no inversion).

With a diagonal R the measurements of an epoch are processed one at a time, so the
gain needs a division by the scalar innovation variance instead of a matrix inverse:

    s = h P hᵀ + r                     (innovation variance)
    k = P hᵀ / s                       (gain)
    δx ← δx + k (y − h δx)             (y: measured minus predicted, at the nominal)
    P ← (I − k h) P (I − k h)ᵀ + k r kᵀ  (Joseph form)

With u = P hᵀ (= k s) the Joseph product expands to P − k uᵀ − u kᵀ + s k kᵀ, and
with the gain computed from u itself (k = u/s, as here) that is P − u uᵀ/s: the
three terms of the expansion cancel to one up to rounding.  It is computed as

    P ← P − w wᵀ,  w = u / √s,

one multiply-subtract per element, symmetric to the last bit (element (i, j) and
(j, i) are the same product), O(m²) for an (m, m) P, along contiguous rows.  It stays
positive semi-definite under rounding as long as r is not below the rounding of
h P hᵀ (the variance left along h is h P hᵀ · r/s), which a measurement noise of a
millimetre against covariances of metres is far from.

Rows are sparse (a GNSS row touches about 10 of 46 states): each row's non-zeros are
found once and u = P hᵀ, s and the innovation are summed over them only.  Compiled
with numba.  :func:`sequential_updates` processes all rows of an epoch in one
compiled call: each row is first tested against the χ²(1) gate with its innovation
variance, then applied.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def row_support(h: np.ndarray, nz: np.ndarray) -> int:
    """Indices of the non-zeros of the (m,) row ``h`` into ``nz`` (m,) int; returns how
    many."""
    k = 0
    for j in range(h.size):
        if h[j] != 0.0:
            nz[k] = j
            k += 1
    return k


@njit(cache=True)
def innovation_variance_nz(P: np.ndarray, h: np.ndarray, nz: np.ndarray, k: int, r: float,
                           u: np.ndarray) -> float:
    """:func:`innovation_variance` with the row's non-zeros ``nz[:k]``
    (:func:`row_support`) given.  P is symmetric, so u = P hᵀ is summed along the
    contiguous rows P[j, :] of the non-zeros."""
    m = P.shape[0]
    for i in range(m):
        u[i] = 0.0
    for jj in range(k):
        j = nz[jj]
        hj = h[j]
        for i in range(m):
            u[i] += P[j, i] * hj
    s = r
    for jj in range(k):
        s += h[nz[jj]] * u[nz[jj]]
    return s


@njit(cache=True)
def innovation_variance(P: np.ndarray, h: np.ndarray, r: float, u: np.ndarray) -> float:
    """s = h P hᵀ + r; fills u = P hᵀ (scratch, (m,)).  h is a dense (m,) row; P a
    symmetric (m, m) covariance."""
    nz = np.empty(P.shape[0], dtype=np.int64)
    k = row_support(h, nz)
    return innovation_variance_nz(P, h, nz, k, r, u)


@njit(cache=True)
def downdate(P: np.ndarray, u: np.ndarray, s: float, w: np.ndarray, skip0: int = 0,
             skip1: int = 0) -> None:
    """P ← P − u uᵀ / s in place as P − w wᵀ, w = u / √s (``w`` (m,) scratch),
    leaving the rows and columns of the states skip0 … skip1−1 alone.

    Rows of states with u_i = 0 (no covariance with the measurement, e.g. an empty
    range-bias slot) are skipped: nothing would change there."""
    m = P.shape[0]
    rs = 1.0 / math.sqrt(s)
    for i in range(m):
        w[i] = u[i] * rs
    for r in range(m):
        wr = w[r]
        if wr == 0.0 or (skip0 <= r and r < skip1):
            continue
        for c in range(skip0):
            P[r, c] -= wr * w[c]
        for c in range(max(skip1, skip0), m):
            P[r, c] -= wr * w[c]


@njit(cache=True)
def joseph_update(P: np.ndarray, dx: np.ndarray, h: np.ndarray, y: float, r: float,
                  s: float, u: np.ndarray) -> float:
    """Apply one scalar measurement; returns the innovation y − h δx used.

    Args:
        P: (m, m) symmetric covariance, updated in place (:func:`downdate`).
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
    downdate(P, u, s, np.empty(m))
    return nu


USED = 0
"""Outcome of a row in :func:`sequential_updates`: applied."""
GATED = 1
"""Outcome: rejected by the innovation test."""
MISSING = 2
"""Outcome: no finite innovation (measurement or prediction missing)."""


@njit(cache=True)
def _catch_up(P: np.ndarray, W: np.ndarray, lev: np.ndarray, r: int, L: int, skip0: int,
              skip1: int, idx: np.ndarray) -> None:
    """Apply the pending downdates lev[r] … L−1 (P ← P − w wᵀ, w the rows of W) to row
    r of P, in their order, four at a time along the row (the same subtractions in the
    same order as one downdate after the other)."""
    m = P.shape[0]
    if skip0 <= r and r < skip1:
        lev[r] = L
        return
    na = 0
    for q in range(lev[r], L):
        if W[q, r] != 0.0:
            idx[na] = q
            na += 1
    lev[r] = L
    c1 = max(skip1, skip0)
    g = 0
    while g + 4 <= na:
        l0, l1, l2, l3 = idx[g], idx[g + 1], idx[g + 2], idx[g + 3]
        a0, a1, a2, a3 = W[l0, r], W[l1, r], W[l2, r], W[l3, r]
        for c in range(skip0):
            P[r, c] = P[r, c] - a0 * W[l0, c] - a1 * W[l1, c] - a2 * W[l2, c] - a3 * W[l3, c]
        for c in range(c1, m):
            P[r, c] = P[r, c] - a0 * W[l0, c] - a1 * W[l1, c] - a2 * W[l2, c] - a3 * W[l3, c]
        g += 4
    while g < na:
        l0 = idx[g]
        a0 = W[l0, r]
        for c in range(skip0):
            P[r, c] -= a0 * W[l0, c]
        for c in range(c1, m):
            P[r, c] -= a0 * W[l0, c]
        g += 1


@njit(cache=True)
def sequential_updates(P: np.ndarray, dx: np.ndarray, H: np.ndarray, y: np.ndarray,
                       r: np.ndarray, r_gate: np.ndarray, gate: float, u: np.ndarray,
                       outcome: np.ndarray, nu_out: np.ndarray, s_out: np.ndarray,
                       skip0: int = 0, skip1: int = 0) -> int:
    """Sequential scalar updates of rows H (S, m) with innovations y at the nominal state.

    Each row is tested first: (y − h δx)² / (h P hᵀ + r_gate) > gate rejects it
    (``r_gate`` the single-epoch variance, ``r`` the one the update uses).  Writes per
    row the outcome (:data:`USED`, :data:`GATED`, :data:`MISSING`), the innovation and
    its variance h P hᵀ + r (NaN when missing); returns the number of rows used.

    The result is that of :func:`joseph_update` row after row, to the last bit; the
    work is ordered differently: a row's u = P hᵀ needs only the rows of P at the
    row's non-zeros, so only those are brought up to date before it, and every other
    row of P takes its pending downdates (:func:`downdate`) together at the end, in
    the same order, element by element.

    States skip0 … skip1−1 that no row touches and whose estimate the caller discards
    afterwards (the previous epoch's clone once its TDCP rows are done) can be left
    out: their rows and columns of P and their δx are not updated, which changes
    nothing else (the other states' update never reads them).
    """
    n_used = 0
    m = P.shape[0]
    S = H.shape[0]
    nz = np.empty(m, dtype=np.int64)
    W = np.empty((max(S, 1), m))
    lev = np.zeros(m, dtype=np.int64)
    idx = np.empty(max(S, 1), dtype=np.int64)
    L = 0
    for j in range(S):
        if not math.isfinite(y[j]):
            outcome[j] = MISSING
            nu_out[j] = math.nan
            s_out[j] = math.nan
            continue
        h = H[j]
        k = row_support(h, nz)
        for jj in range(k):
            _catch_up(P, W, lev, nz[jj], L, skip0, skip1, idx)
        s = innovation_variance_nz(P, h, nz, k, r[j], u)
        nu = y[j]
        for jj in range(k):
            nu -= h[nz[jj]] * dx[nz[jj]]
        nu_out[j] = nu
        s_out[j] = s
        if nu * nu / (s - r[j] + r_gate[j]) > gate:
            outcome[j] = GATED
            continue
        inv_s = 1.0 / s
        for i in range(m):
            if i < skip0 or i >= skip1:
                dx[i] += u[i] * inv_s * nu
        rs = 1.0 / math.sqrt(s)
        for i in range(m):
            W[L, i] = u[i] * rs
        L += 1
        outcome[j] = USED
        n_used += 1
    if L > 0:
        for i in range(m):
            _catch_up(P, W, lev, i, L, skip0, skip1, idx)
    return n_used
