"""Rauch–Tung–Striebel smoother over the stored forward filter: :func:`rts_smooth`.

**What the forward filter stores** (``run_filter(..., store_rts=True)``, per aided GNSS
epoch k, :class:`~mavpost.fusion.filter.ForwardStore`): the covariance P⁻_k before the
epoch's updates, P⁺_k after them and the closed-loop reset (before the clone is taken),
the correction δx̂_k estimated at the epoch, and Φ_k, the transition of the n filter
states from the previous stored epoch (the product of the covariance steps' Φ, chained
in the compiled propagation).

**The state the smoother runs on.**  The TDCP rows of epoch k+1 involve the errors of
epoch k through the clone, so the filter's n states alone are not a Markov chain whose
measurements depend on the current state only.  The augmented state the filter carries,
y_k = [x_k; c_k] (c_k = S x_{k−1}: POS, ATT, CLK of the previous epoch, S the
selection), is: y_{k+1} = A_k y_k + [w_k; 0] with

    A_k = [[Φ_{k+1}, 0], [S, 0]]    (the clone is taken, then the filter states move),

and every measurement of epoch k+1 depends on y_{k+1} only.  The range-bias states
after the clone (:mod:`mavpost.fusion.rangebias`, ``store.bias_phi``) add their own
diagonal block to A: b_{k+1} = diag(φ_{k+1}) b_k + w_b, with φ = 0 where a slot was
reset (its new value independent of the old).  P⁻ and P⁺ above are
exactly the covariances of y, so the textbook RTS recursion holds on it.

**Closed loop.**  After each epoch the correction is fed back into the nominal
(strapdown) state, so the forward estimate of the error is 0 after the reset and, the
nominal being propagated, 0 again before the next epoch's updates.  Let e_k be the
smoothed error *relative to the post-update nominal* of epoch k.  Relative to the
pre-update nominal of epoch k+1 the smoothed error is e_{k+1} + δx̂_{k+1} (the
nominal moved by δx̂_{k+1} at the reset; for the clone part, which the filter does not
feed back, read δx̂ as the clone's estimated error and the nominal as moved by it:
A_k's zero clone column makes that choice irrelevant for the recursion).  With the
forward means both 0 the RTS equations become

    G_k   = P⁺_k A_kᵀ (P⁻_{k+1})⁻¹
    e_k   = G_k (e_{k+1} + δx̂_{k+1}),            e_K = 0 at the last epoch,
    Pˢ_k  = P⁺_k + G_k (Pˢ_{k+1} − P⁻_{k+1}) G_kᵀ,  Pˢ_K = P⁺_K.

A segment ends where the filter reset its covariance (heading acquisition); the
recursion runs in each segment separately.  Epochs without aiding (outages) are not
stored: Φ then spans the whole gap, so the smoother bridges it.

**The IMU-rate solution.**  Between epochs k and k+1 the forward solution is the
nominal propagated from the post-update state of k; its smoothed error goes from e_k
(at t_k) to e_{k+1} + δx̂_{k+1} (just before the update at t_{k+1}).  The error is
interpolated linearly in time between the two (it changes smoothly over a 0.25 s
interval: the filter's own inertial propagation carries the fast motion) and applied
to position, velocity, attitude (C_true = exp([δψ×]) Ĉ), biases and clock.  The 1σ
comes from Pˢ, its variances interpolated in time likewise (slightly optimistic in
mid-interval, where the true smoothed variance bulges by the process noise of half an
interval).  Outside the smoothed epochs (before the first, after the last) the
forward solution is kept.

Written here rather than taken from a library: the smoother runs on the filter's own
stored closed-loop quantities (no maintained package offers RTS over an externally run
error-state filter with stochastic cloning); the linear algebra is numpy/scipy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
import scipy.linalg

from mavpost.errors import DataError
from mavpost.fusion.filter import CLONE_IDX, FilterResult, ForwardStore
from mavpost.fusion.states import ATT, BA, BG, CLK, DRIFT, GDRIFT, POS, VEL
from mavpost.geo.rotations import euler_from_quat, quat_correct, quat_from_euler
from mavpost.geo.wgs84 import meridian_radius, transverse_radius
from mavpost.log import NavSolution

FloatArray = npt.NDArray[np.float64]


def _gain(P_post: FloatArray, A: FloatArray, P_prior_next: FloatArray) -> FloatArray:
    """G = P⁺ Aᵀ (P⁻)⁻¹, solved on the states P⁻ gives a variance (a state held at zero —
    a range-bias slot not yet used, the yaw before the heading — has a zero row and
    column and gets no gain), in units of each state's σ (P⁻ spans 1e-11 for a gyro bias
    to 1e3 for the clock, and a position and its clone differ by little more than the
    interval's process noise): Cholesky of the correlation matrix (with 1e-8 added to
    its unit diagonal, then 1e-7, when rounding has left it just short of definite: a
    position and its clone differ by a variance near 1e-9 of theirs), else its
    eigen-decomposition with eigenvalues below 1e-12 of the largest left out."""
    d = np.diag(P_prior_next)
    act = np.flatnonzero(d > 0.0)
    G = np.zeros_like(P_post)
    if act.size == 0:
        return G
    s = np.sqrt(d[act])
    rhs = (A @ P_post)[act] / s[:, None]  # (P⁻)⁻¹ A P⁺ = Gᵀ: both covariances symmetric
    Pn = P_prior_next[np.ix_(act, act)] / np.outer(s, s)
    for jitter in (0.0, 1e-8, 1e-7):  # rounding leaves P⁻ a few 1e-9 short of definite
        try:
            c = scipy.linalg.cho_factor(Pn + jitter * np.eye(act.size), check_finite=False)
            X = scipy.linalg.cho_solve(c, rhs, check_finite=False)
            break
        except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
            continue
    else:
        w, V = np.linalg.eigh(0.5 * (Pn + Pn.T))
        keep = w > 1e-12 * w.max()
        X = V[:, keep] @ ((V[:, keep].T @ rhs) / w[keep][:, None])
    G[:, act] = (X / s[:, None]).T
    return G


def smooth_errors(store: ForwardStore) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The backward pass (module docstring) over every covariance segment.

    Returns:
        e_post: (E, m) smoothed error relative to each epoch's post-update nominal;
        e_prior: (E, m) relative to its pre-update nominal (e_post + δx̂);
        P_s: (E, m, m) smoothed covariance.
    """
    E = store.dx.shape[0]
    m = store.dx.shape[1]
    n = store.n
    e_post = np.zeros((E, m))
    P_s = store.P_post.copy()
    S = np.zeros((CLONE_IDX.size, n))
    S[np.arange(CLONE_IDX.size), CLONE_IDX] = 1.0
    A = np.zeros((m, m))
    for k in range(E - 2, -1, -1):
        if store.segment[k + 1] != store.segment[k]:
            continue  # the covariance was reset between k and k+1: k ends a segment
        A[:n, :n] = store.phi[k + 1]
        A[n:n + S.shape[0], :n] = S
        if store.bias_phi is not None:  # range-bias states: diag(φ), 0 where reset
            nb = store.bias_phi.shape[1]
            A[m - nb:, m - nb:] = np.diag(store.bias_phi[k + 1])
        G = _gain(store.P_post[k], A, store.P_prior[k + 1])
        e_post[k] = G @ (e_post[k + 1] + store.dx[k + 1])
        P_s[k] = store.P_post[k] + G @ (P_s[k + 1] - store.P_prior[k + 1]) @ G.T
        P_s[k] = 0.5 * (P_s[k] + P_s[k].T)
    return e_post, e_post + store.dx, P_s


def rts_smooth(result: FilterResult) -> FilterResult:
    """The forward result corrected by the RTS smoother (module docstring).

    Args:
        result: from ``run_filter(..., store_rts=True)`` at the IMU rate.
    Returns:
        a :class:`~mavpost.fusion.filter.FilterResult` with the smoothed solution
        (same rows and columns, name ``<variant>+rts``, ``config["smoother"] = "rts"``);
        measurements and epochs are the forward filter's.
    Raises:
        DataError: the result carries no stored forward pass.
    """
    st = result.store
    if st is None or st.dx.shape[0] < 2:
        raise DataError("the RTS smoother needs the forward filter run with its epochs "
                        "stored, over at least two aided GNSS epochs")
    n = st.n
    e_post, e_prior, P_s = smooth_errors(st)
    tab = result.solution.table.copy()
    t = tab["t_gps_s"].to_numpy(np.float64)
    # smoothed error and variance at every row: linear in time from e_post[k] at t_k to
    # e_prior[k+1] just before t_{k+1} (same segment), e_post at the epoch rows
    err = np.zeros((t.size, n))
    var = np.full((t.size, n), np.nan)
    d = np.diagonal(P_s, axis1=1, axis2=2)[:, :n]
    ts = st.t_s
    j = np.searchsorted(ts, t, side="right") - 1  # last epoch at or before the row
    inside = (j >= 0) & (j < ts.size - 1)
    jj = np.clip(j, 0, ts.size - 2)
    same = st.segment[jj + 1] == st.segment[jj]
    mid = inside & same
    fr = np.where(mid, (t - ts[jj]) / np.where(ts[jj + 1] > ts[jj], ts[jj + 1] - ts[jj], 1.0),
                  0.0)[:, None]
    err[mid] = ((1 - fr) * e_post[jj, :n] + fr * e_prior[jj + 1, :n])[mid]
    var[mid] = ((1 - fr) * d[jj] + fr * d[jj + 1])[mid]
    at = np.flatnonzero(np.isin(t, ts))
    k_at = np.searchsorted(ts, t[at])
    err[at] = e_post[k_at, :n]
    var[at] = d[k_at]
    smoothed = np.isfinite(var[:, 0])
    _apply_errors(tab, err, smoothed, n)
    _set_sigma(tab, var, smoothed)
    cfg: dict[str, Any] = {**result.config, "smoother": "rts"}
    sol = NavSolution(tab, name=f"{result.solution.name}+rts", config=cfg)
    return FilterResult(sol, result.measurements, result.epochs, cfg, st)


def _apply_errors(tab: pd.DataFrame, err: FloatArray, rows: npt.NDArray[np.bool_], n: int
                  ) -> None:
    """Correct the rows of the solution table by the errors (truth − estimate)."""
    e = err[rows]
    lat = tab["lat_rad"].to_numpy(np.float64)[rows]
    h = tab["h_m"].to_numpy(np.float64)[rows]
    rn = np.asarray(meridian_radius(lat)) + h
    re = np.asarray(transverse_radius(lat)) + h
    tab.loc[rows, "lat_rad"] = lat + e[:, POS][:, 0] / rn
    tab.loc[rows, "lon_rad"] = tab["lon_rad"].to_numpy(np.float64)[rows] + \
        e[:, POS][:, 1] / (re * np.cos(lat))
    tab.loc[rows, "h_m"] = h - e[:, POS][:, 2]
    for i, c in enumerate(("vn_mps", "ve_mps", "vd_mps")):
        tab.loc[rows, c] = tab[c].to_numpy(np.float64)[rows] + e[:, VEL][:, i]
    yaw = tab["yaw_rad"].to_numpy(np.float64)[rows]
    ok = np.isfinite(yaw)
    q = quat_from_euler(tab["roll_rad"].to_numpy(np.float64)[rows][ok],
                        tab["pitch_rad"].to_numpy(np.float64)[rows][ok], yaw[ok])
    r, p, y = euler_from_quat(quat_correct(q, e[ok][:, ATT]))
    idx = np.flatnonzero(rows)[ok]
    tab.loc[idx, "roll_rad"] = r
    tab.loc[idx, "pitch_rad"] = p
    tab.loc[idx, "yaw_rad"] = y
    for i, a in enumerate("xyz"):
        tab.loc[rows, f"bg_{a}_rps"] = tab[f"bg_{a}_rps"].to_numpy(np.float64)[rows] + \
            e[:, BG][:, i]
        tab.loc[rows, f"ba_{a}_mps2"] = tab[f"ba_{a}_mps2"].to_numpy(np.float64)[rows] + \
            e[:, BA][:, i]
        if n == 20:
            c = f"gdrift_{a}_rps2"
            tab.loc[rows, c] = tab[c].to_numpy(np.float64)[rows] + e[:, GDRIFT][:, i]
    tab.loc[rows, "clk_m"] = tab["clk_m"].to_numpy(np.float64)[rows] + e[:, CLK]
    tab.loc[rows, "clk_drift_mps"] = tab["clk_drift_mps"].to_numpy(np.float64)[rows] + \
        e[:, DRIFT]


def _set_sigma(tab: pd.DataFrame, var: FloatArray, rows: npt.NDArray[np.bool_]) -> None:
    """1σ columns from the smoothed variances (Euler σ as the forward solution's)."""
    s = np.sqrt(np.maximum(var[rows], 0.0))
    for i, c in enumerate(("pn_sigma_m", "pe_sigma_m", "pd_sigma_m", "vn_sigma_mps",
                           "ve_sigma_mps", "vd_sigma_mps")):
        tab.loc[rows, c] = s[:, i]
    y = np.nan_to_num(tab["yaw_rad"].to_numpy(np.float64)[rows])
    cy, sy = np.cos(y), np.sin(y)
    tab.loc[rows, "roll_sigma_rad"] = np.sqrt((cy * s[:, 6]) ** 2 + (sy * s[:, 7]) ** 2)
    tab.loc[rows, "pitch_sigma_rad"] = np.sqrt((sy * s[:, 6]) ** 2 + (cy * s[:, 7]) ** 2)
    valid = np.isfinite(tab["yaw_rad"].to_numpy(np.float64)[rows])
    tab.loc[rows, "yaw_sigma_rad"] = np.where(valid, s[:, 8], np.nan)
    for i, a in enumerate("xyz"):
        tab.loc[rows, f"bg_{a}_sigma_rps"] = s[:, 9 + i]
        tab.loc[rows, f"ba_{a}_sigma_mps2"] = s[:, 12 + i]


__all__ = ["rts_smooth", "smooth_errors"]
