"""Linearised NED error dynamics of the strapdown solution, and their propagation.

Continuous error model δẋ = F δx + G w for the states of :mod:`mavpost.fusion.states`
(truth minus estimate; ``C_true = exp([δψ×]) Ĉ``).  With p = (lat, lon, h), the
position error in metres δr = T δp, T = diag(R_N + h, (R_E + h) cos lat, −1), the
estimated rates ω̂ = ω̃ − b̂_g, f̂ = f̃ − b̂_a and f_n = Ĉ f̂:

* position:  δṙ = (T J_p T⁻¹ + Ṫ T⁻¹) δr + δv, J_p = ∂ṗ/∂p of the curvilinear
  equations (lat' = v_N/(R_N+h), lon' = v_E/((R_E+h) cos lat), h' = −v_D), Ṫ from
  the change of the radii and of cos lat along the trajectory;
* velocity:  δv̇ = (∂g/∂p + [v×] ∂(2ω_ie + ω_en)/∂p) T⁻¹ δr
  + (−[(2ω_ie + ω_en)×] + [v×] ∂ω_en/∂v) δv − [f_n×] δψ − Ĉ δb_a − Ĉ w_a
  (normal gravity with its height and latitude gradient, Coriolis, transport rate);
* attitude:  δψ̇ = −∂ω_in/∂p T⁻¹ δr − ∂ω_en/∂v δv − [ω_in×] δψ − Ĉ δb_g − Ĉ w_g,
  ω_in = ω_ie + ω_en (Earth and transport rate);
* sensor errors: random walks ḃ_g = w_bg (17 states) or ḃ_g = d + w_bg, ḋ = w_d
  (20 states, d the gyro drift), ḃ_a = w_ba; clock c δṫ = c δḟ, c δḟ̇ = w_f.

Every block is checked against finite differences of the full nonlinear model
(tests/unit/fusion/test_errormodel.py).

**Discretisation** over each IMU step (10 ms at 100 Hz): Φ = I + F Δt with F evaluated
at the start of the step, P ← Φ P Φᵀ + Q Δt.  Over the 0.25 s between GNSS epochs F
is not constant: in a 60° turn Ĉ turns by 10° and f_n by as much, so freezing F over
the GNSS interval would be a first-order error; over one IMU step the neglected
second-order term (½ F² Δt²) is below 1e-4 of the first.  F is sparse (about 100 of
400 entries); Φ P Φᵀ is computed with its fixed sparsity pattern, so one covariance
step costs a few thousand multiply-adds.  White noises are isotropic per sensor
(a datasheet gives one density per sensor type), so Ĉ Q Ĉᵀ = Q and Q is diagonal.

Written by hand (numba) because the per-sample loop is the hot path and no maintained
package offers a compiled error-state INS model with these states.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from mavpost.fusion.states import ATT, BA, BG, CLK, DRIFT, GDRIFT, POS, VEL, StateLayout
from mavpost.geo.wgs84 import (
    A_M,
    E2,
    GAMMA_E_MPS2,
    GRAVITY_NORTH_COEF_PS2,
    M_GRAV,
    OMEGA_IE_RPS,
    SOMIGLIANA_K,
)
from mavpost.geo.wgs84 import F as FLAT
from mavpost.ins import strapdown as sd

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def sparsity(layout: StateLayout) -> tuple[IntArray, IntArray]:
    """Structural non-zeros (rows, cols) of F for ``layout`` (blocks of 3×3 or 1×1)."""
    blocks = [(POS, POS), (POS, VEL), (VEL, POS), (VEL, VEL), (VEL, ATT), (VEL, BA),
              (ATT, POS), (ATT, VEL), (ATT, ATT), (ATT, BG)]
    if layout.gyro_drift:
        blocks.append((BG, GDRIFT))
    mask = np.zeros((layout.n, layout.n), dtype=bool)
    for r, c in blocks:
        mask[r, c] = True
    mask[CLK, DRIFT] = True
    rows, cols = np.nonzero(mask)
    return rows.astype(np.int64), cols.astype(np.int64)


@njit(cache=True)
def _skew_into(v: np.ndarray, out: np.ndarray) -> None:
    out[0, 0] = 0.0
    out[0, 1] = -v[2]
    out[0, 2] = v[1]
    out[1, 0] = v[2]
    out[1, 1] = 0.0
    out[1, 2] = -v[0]
    out[2, 0] = -v[1]
    out[2, 1] = v[0]
    out[2, 2] = 0.0


@njit(cache=True)
def fill_F(x_nav: np.ndarray, f_hat_b: np.ndarray, n: int, F: np.ndarray) -> None:
    """Fill the (n, n) continuous error-dynamics matrix F at the nominal state.

    Args:
        x_nav: packed strapdown state (:data:`mavpost.ins.strapdown.NX`).
        f_hat_b: (3,) bias-corrected specific force, body, m/s².
        n: 17 or 20.
        F: (n, n) output; every entry is written.
    """
    for i in range(n):
        for j in range(n):
            F[i, j] = 0.0
    lat, h = x_nav[0], x_nav[2]
    vn, ve, vd = x_nav[3], x_nav[4], x_nav[5]
    q = x_nav[6:10]
    s, c = math.sin(lat), math.cos(lat)
    w2 = 1.0 - E2 * s * s
    w = math.sqrt(w2)
    RN = A_M * (1.0 - E2) / (w2 * w)
    RE = A_M / w
    dRN = 3.0 * A_M * (1.0 - E2) * E2 * s * c / (w2 * w2 * w)
    dRE = A_M * E2 * s * c / (w2 * w)
    Rn, Re = RN + h, RE + h
    t = s / c
    latd = vn / Rn
    hd = -vd
    # T, T^-1, Tdot (diagonal)
    T = (Rn, Re * c, -1.0)
    Ti = (1.0 / Rn, 1.0 / (Re * c), -1.0)
    Td = (dRN * latd + hd, (dRE * latd + hd) * c - Re * s * latd, 0.0)
    # J_p = d(lat', lon', h')/d(lat, lon, h)
    Jp = np.zeros((3, 3))
    Jp[0, 0] = -vn * dRN / (Rn * Rn)
    Jp[0, 2] = -vn / (Rn * Rn)
    Jp[1, 0] = ve * (s / (Re * c * c) - dRE / (Re * Re * c))
    Jp[1, 2] = -ve / (Re * Re * c)
    for i in range(3):
        for j in range(3):
            F[i, j] = T[i] * Jp[i, j] * Ti[j]
        F[i, i] += Td[i] * Ti[i]
        F[i, 3 + i] = 1.0
    # rates and their gradients w.r.t. p = (lat, lon, h) and v
    wie = np.array([OMEGA_IE_RPS * c, 0.0, -OMEGA_IE_RPS * s])
    wen = np.array([ve / Re, -vn / Rn, -ve * t / Re])
    dwie = np.zeros((3, 3))
    dwie[0, 0] = -OMEGA_IE_RPS * s
    dwie[2, 0] = -OMEGA_IE_RPS * c
    dwen = np.zeros((3, 3))
    dwen[0, 0] = -ve * dRE / (Re * Re)
    dwen[1, 0] = vn * dRN / (Rn * Rn)
    dwen[2, 0] = -ve * (1.0 / (c * c * Re) - t * dRE / (Re * Re))
    dwen[0, 2] = -ve / (Re * Re)
    dwen[1, 2] = vn / (Rn * Rn)
    dwen[2, 2] = ve * t / (Re * Re)
    Wv = np.zeros((3, 3))
    Wv[0, 1] = 1.0 / Re
    Wv[1, 0] = -1.0 / Rn
    Wv[2, 1] = -t / Re
    # gravity gradient d g_n / d p
    dg = np.zeros((3, 3))
    dg[0, 0] = -2.0 * GRAVITY_NORTH_COEF_PS2 * h * math.cos(2.0 * lat)
    dg[0, 2] = -GRAVITY_NORTH_COEF_PS2 * math.sin(2.0 * lat)
    g0 = GAMMA_E_MPS2 * (1.0 + SOMIGLIANA_K * s * s) / w
    dg0 = GAMMA_E_MPS2 * (2.0 * SOMIGLIANA_K * s * c / w
                          + (1.0 + SOMIGLIANA_K * s * s) * E2 * s * c / (w2 * w))
    corr = (1.0 - 2.0 / A_M * (1.0 + FLAT + M_GRAV - 2.0 * FLAT * s * s) * h
            + 3.0 / (A_M * A_M) * h * h)
    dcorr_lat = 2.0 / A_M * 4.0 * FLAT * s * c * h
    dcorr_h = -2.0 / A_M * (1.0 + FLAT + M_GRAV - 2.0 * FLAT * s * s) + 6.0 * h / (A_M * A_M)
    dg[2, 0] = dg0 * corr + g0 * dcorr_lat
    dg[2, 2] = g0 * dcorr_h
    v = x_nav[3:6]
    Sv = np.zeros((3, 3))
    _skew_into(v, Sv)
    w2v = 2.0 * wie + wen
    win = wie + wen
    S = np.zeros((3, 3))
    # C_nb and f_n
    C = np.zeros((3, 3))
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    C[0, 0] = 1 - 2 * (qy * qy + qz * qz)
    C[0, 1] = 2 * (qx * qy - qw * qz)
    C[0, 2] = 2 * (qx * qz + qw * qy)
    C[1, 0] = 2 * (qx * qy + qw * qz)
    C[1, 1] = 1 - 2 * (qx * qx + qz * qz)
    C[1, 2] = 2 * (qy * qz - qw * qx)
    C[2, 0] = 2 * (qx * qz - qw * qy)
    C[2, 1] = 2 * (qy * qz + qw * qx)
    C[2, 2] = 1 - 2 * (qx * qx + qy * qy)
    fn = np.zeros(3)
    A = np.zeros((3, 3))
    B = np.zeros((3, 3))
    _skew_into(w2v, S)
    for i in range(3):
        for j in range(3):
            fn[i] += C[i, j] * f_hat_b[j]
            a = dg[i, j]
            b = -S[i, j]
            for k in range(3):
                a += Sv[i, k] * (2.0 * dwie[k, j] + dwen[k, j])
                b += Sv[i, k] * Wv[k, j]
            A[i, j] = a
            B[i, j] = b
    Sf = np.zeros((3, 3))
    _skew_into(fn, Sf)
    _skew_into(win, S)
    Ar = -(dwie + dwen)
    for i in range(3):
        for j in range(3):
            F[3 + i, j] = A[i, j] * Ti[j]
            F[3 + i, 3 + j] = B[i, j]
            F[3 + i, 6 + j] = -Sf[i, j]
            F[3 + i, 12 + j] = -C[i, j]
            F[6 + i, j] = Ar[i, j] * Ti[j]
            F[6 + i, 3 + j] = -Wv[i, j]
            F[6 + i, 6 + j] = -S[i, j]
            F[6 + i, 9 + j] = -C[i, j]
    if n == 20:
        for i in range(3):
            F[9 + i, 17 + i] = 1.0
    F[15, 16] = 1.0


@njit(cache=True)
def cov_step(P: np.ndarray, F: np.ndarray, rows: np.ndarray, cols: np.ndarray, n: int,
             dt: float, qd: np.ndarray, B: np.ndarray) -> None:
    """P ← Φ P Φᵀ + diag(qd) Δt in place, Φ = I + F Δt on the first n states.

    P is (m, m), m ≥ n (states after n, the clone, have Φ = I); F is (n, n) with its
    non-zeros at (rows, cols); B is an (n, m) scratch array.
    """
    m = P.shape[0]
    # B = Φ P[:n, :]
    for i in range(n):
        for j in range(m):
            B[i, j] = P[i, j]
    for k in range(rows.size):
        i, j = rows[k], cols[k]
        a = F[i, j] * dt
        for c in range(m):
            B[i, c] += a * P[j, c]
    # P[:n, :] = B, then P[:n, :n] = B[:, :n] Φᵀ, i.e. += Δt Σ_k F[j, k] B[i, k]
    for i in range(n):
        for j in range(m):
            P[i, j] = B[i, j]
    for k in range(rows.size):
        jj, kk = rows[k], cols[k]
        a = F[jj, kk] * dt
        for i in range(n):
            P[i, jj] += a * B[i, kk]
    for i in range(n):
        for j in range(n, m):
            P[j, i] = P[i, j]
        P[i, i] += qd[i] * dt
    # keep P symmetric (the two triangle computations round differently)
    for i in range(n):
        for j in range(i + 1, n):
            a = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = a
            P[j, i] = a


@njit(cache=True)
def propagate(x_nav: np.ndarray, sens: np.ndarray, P: np.ndarray, t: np.ndarray,
              w: np.ndarray, f: np.ndarray, i0: int, i1: int, t_prev: float,
              rows: np.ndarray, cols: np.ndarray, n: int, qd: np.ndarray, yaw_free: bool,
              k_sf: np.ndarray, out_nav: np.ndarray, out_sig: np.ndarray,
              out_sens: np.ndarray) -> float:
    """Run the strapdown solution and the covariance over IMU samples i0 … i1−1.

    Args:
        x_nav: (NX,) packed strapdown state at ``t_prev`` (updated in place).
        sens: (11,) nominal sensor states: b̂_g (3), b̂_a (3), clock m, drift m/s, and
            (3 more, 20-state) gyro drift rad/s²; updated in place.
        P: (m, m) covariance (updated in place).
        t, w, f: IMU times (N,), mean rates (N, 3) rad/s and specific force (N, 3).
        i0, i1: sample range; t_prev: time of x_nav.
        rows, cols: the sparsity of F (:func:`sparsity`).
        n: 17 or 20; qd: (n,) noise densities (variance per second).
        k_sf: (2,) rate-dependent noise of scale factor and misalignment: the attitude
            PSD grows by k_sf[0] |ω̂|², the velocity PSD by k_sf[1] (|f̂| − g)².
        yaw_free: False while the heading is not yet known (the yaw error is then
            kept out of the covariance).
        out_nav: (N, NX) receives the state after each sample; out_sig: (N, n) the
            1σ of each filter state after each sample; out_sens: (N, 11) the nominal
            sensor states.
    Returns:
        the time of the state after the last sample.
    """
    m = P.shape[0]
    F = np.zeros((n, n))
    B = np.zeros((n, m))
    wh = np.zeros(3)
    fh = np.zeros(3)
    q = qd.copy()
    for k in range(i0, i1):
        dt = t[k] - t_prev
        if dt <= 0.0:
            continue
        for i in range(3):
            wh[i] = w[k, i] - sens[i]
            fh[i] = f[k, i] - sens[3 + i]
        fill_F(x_nav, fh, n, F)
        sd.step_kernel(x_nav, wh, fh, dt, x_nav)
        w2 = wh[0] * wh[0] + wh[1] * wh[1] + wh[2] * wh[2]
        fa = math.sqrt(fh[0] * fh[0] + fh[1] * fh[1] + fh[2] * fh[2]) - 9.81
        for i in range(3):
            q[6 + i] = qd[6 + i] + k_sf[0] * w2
            q[3 + i] = qd[3 + i] + k_sf[1] * fa * fa
        cov_step(P, F, rows, cols, n, dt, q, B)
        if not yaw_free:
            for j in range(m):
                P[8, j] = 0.0
                P[j, 8] = 0.0
        sens[6] += sens[7] * dt
        if n == 20:
            for i in range(3):
                sens[i] += sens[8 + i] * dt
        t_prev = t[k]
        for i in range(x_nav.size):
            out_nav[k, i] = x_nav[i]
        for i in range(n):
            out_sig[k, i] = math.sqrt(max(P[i, i], 0.0))
        for i in range(sens.size):
            out_sens[k, i] = sens[i]
    return t_prev


def nav_derivative(lat: float, h: float, v_n: FloatArray, C_nb: FloatArray,
                   omega_ib_b: FloatArray, f_ib_b: FloatArray
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The nonlinear NED navigation equations (reference for the Jacobian tests).

    Returns (ṗ = (lat', lon', h'), v̇_n, Ċ_nb) for the state and the true rates.
    """
    from mavpost.geo.rotations import skew
    from mavpost.geo.wgs84 import (
        gravity_n,
        meridian_radius,
        omega_en_n,
        omega_ie_n,
        transverse_radius,
    )

    rn = float(meridian_radius(lat)) + h
    re = float(transverse_radius(lat)) + h
    pd_ = np.array([v_n[0] / rn, v_n[1] / (re * math.cos(lat)), -v_n[2]])
    wie = np.asarray(omega_ie_n(lat))
    wen = np.asarray(omega_en_n(lat, h, v_n))
    vd = C_nb @ f_ib_b + np.asarray(gravity_n(lat, h)) - np.cross(2 * wie + wen, v_n)
    Cd = C_nb @ skew(omega_ib_b) - skew(wie + wen) @ C_nb
    return pd_, vd, Cd


__all__ = ["cov_step", "fill_F", "nav_derivative", "propagate", "sparsity"]
