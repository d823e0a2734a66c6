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

**Discretisation.**  The strapdown solution runs at every IMU sample; the covariance
over the **GNSS interval** (blocks of at most 0.25 s, ending at each epoch, so P is
current at every update), with Φ = I + F ΔT + ½ (F ΔT)² and
Q_d = Q ΔT + ½ (F Q + Q Fᵀ) ΔT².  Why this is enough: the entries of F that change
within an interval are those carrying Ĉ_nb and f_n = Ĉ f̂ (in a 60° turn Ĉ turns by
10° in 0.25 s).  The covariance feels them through their integrals over the interval
(δv gains −[∫f_n dt ×] δψ − ∫Ĉ dt δb_a, δψ gains −∫Ĉ dt δb_g), so F is built from the
*means* of Ĉ and f_n over the block (accumulated per sample), with the
position/velocity terms (Earth and transport rate, gravity gradient: they change over
minutes) at the block's start.  What is left out is the order of the rotating terms
inside the block, a relative part of about ω ΔT / 6 (3 % in a 60° turn, nil in straight
flight) of the *second-order* growth, which is itself below the white-noise growth over
one interval: tests/unit/fusion/test_errormodel.py bounds the block against 25
per-sample steps in a 60° bank turn (the whole increment within ω ΔT / 6, the
correlations within 0.03).  This is what makes the covariance cheap: one sparse Φ P Φᵀ
per interval instead of per sample (the 1σ written per sample interpolates the
variances inside a block).  White noises are isotropic per sensor (a datasheet gives
one density per sensor type), so Ĉ Q Ĉᵀ = Q and Q is diagonal.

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

WS_MATS = 12
"""3×3 scratch matrices :func:`fill_F_ws` needs."""
WS_VECS = 5
"""3-vector scratch rows :func:`fill_F_ws` needs."""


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
    fill_F_ws(x_nav, f_hat_b, n, F, np.zeros((WS_MATS, 3, 3)), np.zeros((WS_VECS, 3)))


@njit(cache=True)
def fill_F_ws(x_nav: np.ndarray, f_hat_b: np.ndarray, n: int, F: np.ndarray,
              ws: np.ndarray, wv: np.ndarray) -> None:
    """:func:`fill_F` with caller-owned scratch (``ws`` (WS_MATS, 3, 3), ``wv``
    (WS_VECS, 3)), so a per-sample loop allocates nothing."""
    dcm_into(x_nav, ws[7])
    C = ws[7]
    fn = wv[4]
    for i in range(3):
        fn[i] = C[i, 0] * f_hat_b[0] + C[i, 1] * f_hat_b[1] + C[i, 2] * f_hat_b[2]
    fill_F_cfn(x_nav, n, F, ws, wv)


@njit(cache=True)
def dcm_into(x_nav: np.ndarray, C: np.ndarray) -> None:
    """Ĉ_nb (3, 3) of the packed state's quaternion (scalar first)."""
    qw, qx, qy, qz = x_nav[6], x_nav[7], x_nav[8], x_nav[9]
    C[0, 0] = 1 - 2 * (qy * qy + qz * qz)
    C[0, 1] = 2 * (qx * qy - qw * qz)
    C[0, 2] = 2 * (qx * qz + qw * qy)
    C[1, 0] = 2 * (qx * qy + qw * qz)
    C[1, 1] = 1 - 2 * (qx * qx + qz * qz)
    C[1, 2] = 2 * (qy * qz - qw * qx)
    C[2, 0] = 2 * (qx * qz - qw * qy)
    C[2, 1] = 2 * (qy * qz + qw * qx)
    C[2, 2] = 1 - 2 * (qx * qx + qy * qy)


@njit(cache=True)
def fill_F_cfn(x_nav: np.ndarray, n: int, F: np.ndarray, ws: np.ndarray, wv: np.ndarray
               ) -> None:
    """:func:`fill_F` with Ĉ_nb given in ``ws[7]`` and f_n = Ĉ f̂ in ``wv[4]`` (the
    rest of ``ws`` (WS_MATS, 3, 3) and ``wv`` (WS_VECS, 3) is scratch): the covariance
    step over several IMU samples passes their means here."""
    for k in range(WS_MATS):
        if k != 7:
            ws[k] = 0.0
    for k in range(4):
        wv[k] = 0.0
    for i in range(n):
        for j in range(n):
            F[i, j] = 0.0
    lat, h = x_nav[0], x_nav[2]
    vn, ve, vd = x_nav[3], x_nav[4], x_nav[5]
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
    Jp = ws[0]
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
    wie = wv[0]
    wie[0], wie[1], wie[2] = OMEGA_IE_RPS * c, 0.0, -OMEGA_IE_RPS * s
    wen = wv[1]
    wen[0], wen[1], wen[2] = ve / Re, -vn / Rn, -ve * t / Re
    dwie = ws[1]
    dwie[0, 0] = -OMEGA_IE_RPS * s
    dwie[2, 0] = -OMEGA_IE_RPS * c
    dwen = ws[2]
    dwen[0, 0] = -ve * dRE / (Re * Re)
    dwen[1, 0] = vn * dRN / (Rn * Rn)
    dwen[2, 0] = -ve * (1.0 / (c * c * Re) - t * dRE / (Re * Re))
    dwen[0, 2] = -ve / (Re * Re)
    dwen[1, 2] = vn / (Rn * Rn)
    dwen[2, 2] = ve * t / (Re * Re)
    Wv = ws[3]
    Wv[0, 1] = 1.0 / Re
    Wv[1, 0] = -1.0 / Rn
    Wv[2, 1] = -t / Re
    # gravity gradient d g_n / d p
    dg = ws[4]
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
    Sv = ws[5]
    _skew_into(v, Sv)
    w2v = wv[2]
    win = wv[3]
    for i in range(3):
        w2v[i] = 2.0 * wie[i] + wen[i]
        win[i] = wie[i] + wen[i]
    S = ws[6]
    C = ws[7]
    fn = wv[4]
    A = ws[8]
    B = ws[9]
    _skew_into(w2v, S)
    for i in range(3):
        for j in range(3):
            a = dg[i, j]
            b = -S[i, j]
            for k in range(3):
                a += Sv[i, k] * (2.0 * dwie[k, j] + dwen[k, j])
                b += Sv[i, k] * Wv[k, j]
            A[i, j] = a
            B[i, j] = b
    Sf = ws[10]
    _skew_into(fn, Sf)
    _skew_into(win, S)
    Ar = ws[11]
    for i in range(3):
        for j in range(3):
            Ar[i, j] = -(dwie[i, j] + dwen[i, j])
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
def cov_block(P: np.ndarray, F: np.ndarray, rows: np.ndarray, cols: np.ndarray, n: int,
              dT: float, q: np.ndarray, Phi: np.ndarray, B: np.ndarray, pr: np.ndarray,
              pc: np.ndarray, Bt: np.ndarray) -> None:
    """P ← Φ P Φᵀ + Q_d in place over a step of dT seconds, second order:

    Φ = I + F dT + ½ (F dT)²,  Q_d = diag(q) dT + ½ (F diag(q) + diag(q) Fᵀ) dT²,

    on the first n states (the clone after them has Φ = I, no noise).  F (n, n) has its
    structural non-zeros at (rows, cols), row-major (:func:`sparsity`); Φ (n, n) is
    written (the caller may chain it for a smoother); B (n, m), Bt (n, n), pr, pc (n·n,)
    int are scratch.  Every product runs along contiguous rows.
    """
    m = P.shape[0]
    for i in range(n):
        for j in range(n):
            Phi[i, j] = 0.0
        Phi[i, i] = 1.0
    h = 0.5 * dT * dT
    # (rows, cols) are in row-major order (np.nonzero): row j of F is rows[rp[j]:rp[j+1]]
    rp = np.zeros(n + 1, dtype=np.int64)
    for k in range(rows.size):
        rp[rows[k] + 1] += 1
    for i in range(n):
        rp[i + 1] += rp[i]
    for k in range(rows.size):
        i, j = rows[k], cols[k]
        fij = F[i, j]
        Phi[i, j] += fij * dT
        for k2 in range(rp[j], rp[j + 1]):
            c = cols[k2]
            fjc = F[j, c]
            if fjc != 0.0:
                Phi[i, c] += h * fij * fjc
    nz = 0
    for i in range(n):
        for j in range(n):
            if Phi[i, j] != 0.0:
                pr[nz] = i
                pc[nz] = j
                nz += 1
    # B = Φ P[:n, :], along the rows of P
    for i in range(n):
        for c in range(m):
            B[i, c] = 0.0
    for k in range(nz):
        i, j = pr[k], pc[k]
        a = Phi[i, j]
        for c in range(m):
            B[i, c] += a * P[j, c]
    # P[:n, :n] = B[:, :n] Φᵀ, stored transposed (row jj = Σ_kk Φ[jj, kk] B[:, kk], along
    # rows of Bt = B[:, :n]ᵀ): it is symmetric, and the symmetrisation below pairs the
    # same two sums either way
    for i in range(n):
        for kk in range(n):
            Bt[kk, i] = B[i, kk]
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.0
    for k in range(nz):
        jj, kk = pr[k], pc[k]
        a = Phi[jj, kk]
        for i in range(n):
            P[jj, i] += a * Bt[kk, i]
    for i in range(n):
        for j in range(n, m):
            P[i, j] = B[i, j]
            P[j, i] = B[i, j]
    for i in range(n):
        P[i, i] += q[i] * dT
    for k in range(rows.size):
        i, j = rows[k], cols[k]
        c = h * F[i, j] * q[j]
        P[i, j] += c
        P[j, i] += c
    for i in range(n):
        for j in range(i + 1, n):
            a = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = a
            P[j, i] = a


@njit(cache=True)
def propagate(x_nav: np.ndarray, sens: np.ndarray, P: np.ndarray, t: np.ndarray,
              w: np.ndarray, f: np.ndarray, i0: int, i1: int, t_prev: float,
              rows: np.ndarray, cols: np.ndarray, n: int, qd: np.ndarray, yaw_free: bool,
              k_sf: np.ndarray, out_nav: np.ndarray, out_var: np.ndarray,
              out_sens: np.ndarray, phi: np.ndarray, acc_phi: bool, cov_dt: float
              ) -> float:
    """Run the strapdown solution and the covariance over IMU samples i0 … i1−1.

    The strapdown runs at every sample; the covariance in blocks of consecutive
    samples up to ``cov_dt`` seconds long (the last block ends at sample i1−1, so P is
    current there), with F from the means of Ĉ_nb and f_n = Ĉ f̂ over the block and the
    position/velocity terms at its start (module docstring, *Discretisation*).
    ``cov_dt`` ≤ 0 gives one block per sample.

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
            PSD grows by k_sf[0] |ω̂|², the velocity PSD by k_sf[1] (|f̂| − g)² (means
            over the block).
        yaw_free: False while the heading is not yet known (the yaw error is then
            kept out of the covariance).
        out_nav: (N, NX) receives the state after each sample; out_var: (N, n) the
            variance of each filter state after each sample (interpolated in time
            inside a block); out_sens: (N, 11) the nominal sensor states.
        phi: (n, n) transition of the filter states; with ``acc_phi`` each block's Φ
            is multiplied onto it from the left (Φ ← Φ_block Φ), so a caller that sets
            it to I at an epoch gets the transition over the interval (the RTS smoother
            needs it); untouched otherwise.
        cov_dt: longest covariance block, s.
    Returns:
        the time of the state after the last sample.

    Allocates only its scratch, once per call (not per sample).
    """
    m = P.shape[0]
    F = np.zeros((n, n))
    B = np.zeros((n, m))
    Phi = np.zeros((n, n))
    Bp = np.zeros((n, n))
    Bt = np.zeros((n, n))
    pr = np.zeros(n * n, dtype=np.int64)
    pc = np.zeros(n * n, dtype=np.int64)
    ws = np.zeros((WS_MATS, 3, 3))
    wv = np.zeros((WS_VECS, 3))
    Ck = np.zeros((3, 3))
    x0 = x_nav.copy()
    d0 = np.zeros(n)
    wh = np.zeros(3)
    fh = np.zeros(3)
    q = qd.copy()
    t_blk = 0.0
    t_b0 = t_prev
    k_b0 = i0
    w2s = 0.0
    fa2s = 0.0
    for k in range(i0, i1):
        dt = t[k] - t_prev
        if dt > 0.0:
            if t_blk == 0.0:  # a new block
                for i in range(x_nav.size):
                    x0[i] = x_nav[i]
                for i in range(n):
                    d0[i] = P[i, i]
                ws[7] = 0.0
                wv[4] = 0.0
                w2s = 0.0
                fa2s = 0.0
                t_b0 = t_prev
                k_b0 = k
            for i in range(3):
                wh[i] = w[k, i] - sens[i]
                fh[i] = f[k, i] - sens[3 + i]
            dcm_into(x_nav, Ck)
            for i in range(3):
                for j in range(3):
                    ws[7, i, j] += Ck[i, j] * dt
                    wv[4, i] += Ck[i, j] * fh[j] * dt
            w2s += (wh[0] * wh[0] + wh[1] * wh[1] + wh[2] * wh[2]) * dt
            fa = math.sqrt(fh[0] * fh[0] + fh[1] * fh[1] + fh[2] * fh[2]) - 9.81
            fa2s += fa * fa * dt
            sd.step_kernel(x_nav, wh, fh, dt, x_nav)
            sens[6] += sens[7] * dt
            if n == 20:
                for i in range(3):
                    sens[i] += sens[8 + i] * dt
            t_prev = t[k]
            t_blk += dt
            for i in range(x_nav.size):
                out_nav[k, i] = x_nav[i]
            for i in range(sens.size):
                out_sens[k, i] = sens[i]
        if t_blk > 0.0 and (t_blk >= cov_dt or k == i1 - 1):
            # covariance over the block [t_b0, t_prev]
            for i in range(3):
                for j in range(3):
                    ws[7, i, j] /= t_blk
                wv[4, i] /= t_blk
            fill_F_cfn(x0, n, F, ws, wv)
            for i in range(3):
                q[6 + i] = qd[6 + i] + k_sf[0] * w2s / t_blk
                q[3 + i] = qd[3 + i] + k_sf[1] * fa2s / t_blk
            cov_block(P, F, rows, cols, n, t_blk, q, Phi, B, pr, pc, Bt)
            if acc_phi:
                for i in range(n):
                    for j in range(n):
                        Bp[i, j] = phi[i, j]
                for i in range(n):
                    for j in range(n):
                        a = 0.0
                        for kk in range(n):
                            a += Phi[i, kk] * Bp[kk, j]
                        phi[i, j] = a
            if not yaw_free:
                for j in range(m):
                    P[8, j] = 0.0
                    P[j, 8] = 0.0
            for kk in range(k_b0, k + 1):
                if t[kk] > t_b0 and t[kk] <= t_prev:
                    fr = (t[kk] - t_b0) / t_blk
                    for i in range(n):
                        out_var[kk, i] = (1.0 - fr) * d0[i] + fr * P[i, i]
            t_blk = 0.0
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


__all__ = ["WS_MATS", "WS_VECS", "cov_block", "cov_step", "dcm_into", "fill_F", "fill_F_cfn",
           "fill_F_ws", "nav_derivative", "propagate", "sparsity"]
