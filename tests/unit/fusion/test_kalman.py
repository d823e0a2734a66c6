"""The scalar sequential update: the deferred, row-by-row order of
:func:`mavpost.fusion.kalman.sequential_updates` against one
:func:`~mavpost.fusion.kalman.joseph_update` after the other, the skipped block, and the
downdate against the batch Kalman update."""

from __future__ import annotations

import math

import numpy as np

from mavpost.fusion.kalman import (
    GATED,
    MISSING,
    USED,
    downdate,
    innovation_variance,
    joseph_update,
    sequential_updates,
)


def _case(rng: np.random.Generator, m: int, S: int, free: int = 0
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A random SPD P (m, m) whose last three states are empty (zero rows, as an unused
    range-bias slot), S sparse rows touching 10 states from ``free`` on, innovations
    with one NaN and one outlier, and R."""
    A = rng.normal(size=(m, m))
    P = A @ A.T + np.eye(m)
    P = 0.5 * (P + P.T)
    P[m - 3:, :] = 0.0
    P[:, m - 3:] = 0.0
    H = np.zeros((S, m))
    for j in range(S):
        idx = free + rng.choice(m - 3 - free, 10, replace=False)
        H[j, idx] = rng.normal(size=10)
    y = 3.0 * rng.normal(size=S)
    y[S // 2] = math.nan
    y[S - 1] = 500.0  # an outlier for the gate
    return P, H, y, np.full(S, 0.5)


def _one_after_the_other(P: np.ndarray, H: np.ndarray, y: np.ndarray, r: np.ndarray,
                         gate: float) -> tuple[np.ndarray, np.ndarray, list[int]]:
    P, dx, u = P.copy(), np.zeros(P.shape[0]), np.zeros(P.shape[0])
    out = []
    for j in range(H.shape[0]):
        if not math.isfinite(y[j]):
            out.append(MISSING)
            continue
        s = innovation_variance(P, H[j], float(r[j]), u)
        nu = float(y[j])
        for i in range(P.shape[0]):
            nu -= H[j, i] * dx[i]
        if nu * nu / s > gate:
            out.append(GATED)
            continue
        joseph_update(P, dx, H[j], float(y[j]), float(r[j]), s, u)
        out.append(USED)
    return P, dx, out


def test_sequential_updates_equal_one_update_after_the_other() -> None:
    # the same subtractions in the same order, only scheduled differently: equal to
    # the last bit (IEEE arithmetic in one order), gating and a missing row included
    rng = np.random.default_rng(11)
    for m, S in ((13, 3), (46, 16), (54, 9)):
        P0, H, y, r = _case(rng, m, S)
        P1, dx1, out1 = _one_after_the_other(P0, H, y, r, gate=4.0)
        P2, dx2 = P0.copy(), np.zeros(m)
        oc, nu, sv = np.zeros(S, dtype=np.int64), np.zeros(S), np.zeros(S)
        n_used = sequential_updates(P2, dx2, H, y, r, r, 4.0, np.zeros(m), oc, nu, sv)
        assert list(oc) == out1 and n_used == out1.count(USED)
        assert GATED in out1 and USED in out1
        np.testing.assert_array_equal(P2, P1)
        np.testing.assert_array_equal(dx2, dx1)
        np.testing.assert_array_equal(P2, P2.T)


def test_skipped_states_leave_the_others_unchanged() -> None:
    # a block no row touches (the previous epoch's clone during the pseudorange rows)
    # left out: every other element of P and δx is what the full update gives
    rng = np.random.default_rng(12)
    m, S, b0, b1 = 46, 8, 0, 7
    P0, H, y, r = _case(rng, m, S, free=b1)
    full, part = P0.copy(), P0.copy()
    dxf, dxp = np.zeros(m), np.zeros(m)
    for P, dx, sk in ((full, dxf, (0, 0)), (part, dxp, (b0, b1))):
        sequential_updates(P, dx, H, y, r, r, 1e9, np.zeros(m), np.zeros(S, dtype=np.int64),
                           np.zeros(S), np.zeros(S), *sk)
    keep = np.r_[b1:m]
    np.testing.assert_array_equal(part[np.ix_(keep, keep)], full[np.ix_(keep, keep)])
    np.testing.assert_array_equal(dxp[keep], dxf[keep])
    np.testing.assert_array_equal(part[b0:b1], P0[b0:b1])
    np.testing.assert_array_equal(dxp[b0:b1], 0.0)
    assert np.abs(full[b0:b1] - P0[b0:b1]).max() > 1e-3  # the block would have moved


def test_downdate_is_the_kalman_covariance_update() -> None:
    # P − u uᵀ/s = (I − k h) P with k = P hᵀ/s, to float64 rounding of the products
    rng = np.random.default_rng(13)
    m = 20
    A = rng.normal(size=(m, m))
    P = A @ A.T + np.eye(m)
    h = rng.normal(size=m)
    h[::3] = 0.0
    u = np.zeros(m)
    s = innovation_variance(P, h, 0.3, u)
    assert math.isclose(s, float(h @ P @ h) + 0.3, rel_tol=1e-13)
    expect = (np.eye(m) - np.outer(P @ h / s, h)) @ P
    P2 = P.copy()
    downdate(P2, u, s, np.empty(m))
    np.testing.assert_allclose(P2, expect, rtol=0, atol=1e-12 * np.abs(P).max())
    np.testing.assert_array_equal(P2, P2.T)
