"""The error-dynamics matrix F against finite differences of the nonlinear NED model,
and the sparse covariance step against the dense Φ P Φᵀ + Q Δt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavpost.fusion.errormodel import cov_step, fill_F, nav_derivative, sparsity
from mavpost.fusion.states import ATT, BA, BG, POS, VEL, StateLayout
from mavpost.geo.rotations import C_from_euler, orthonormalize, quat_from_C, rotvec_from_C
from mavpost.geo.wgs84 import meridian_radius, transverse_radius
from mavpost.ins.strapdown import NX

LAT, H = math.radians(52.3), 120.0
V = np.array([18.0, -14.0, 1.5])
C0 = C_from_euler(math.radians(35.0), math.radians(6.0), math.radians(-120.0))
W_HAT = np.array([0.05, -0.12, 0.6])
F_HAT = np.array([1.2, -0.4, -15.0])


def _T(lat: float, h: float) -> np.ndarray:
    rn = float(meridian_radius(lat)) + h
    re = float(transverse_radius(lat)) + h
    return np.diag([rn, re * math.cos(lat), -1.0])


def _error(xt: tuple, xe: tuple) -> np.ndarray:
    """δ = (δr, δv, δψ, δb_g, δb_a) of truth xt against estimate xe (the filter's
    definitions: δr = T(p̂)(p − p̂), δψ = rotvec(C Ĉᵀ))."""
    pt, vt, Ct, bgt, bat = xt
    pe, ve, Ce, bge, bae = xe
    dr = _T(pe[0], pe[2]) @ (pt - pe)
    dpsi = rotvec_from_C(orthonormalize(Ct) @ orthonormalize(Ce).T)
    return np.concatenate([dr, vt - ve, dpsi, bgt - bge, bat - bae])


def _deriv(x: tuple, w_meas: np.ndarray, f_meas: np.ndarray) -> tuple:
    p, v, C, bg, ba = x
    pd_, vd, Cd = nav_derivative(p[0], p[2], v, C, w_meas - bg, f_meas - ba)
    return pd_, vd, Cd, np.zeros(3), np.zeros(3)


def _step(x: tuple, d: tuple, h: float) -> tuple:
    return tuple(a + h * b for a, b in zip(x, d, strict=True))


@pytest.mark.parametrize("block,size", [(POS, 50.0), (VEL, 0.03), (ATT, 2e-4), (BG, 1e-4),
                                        (BA, 0.02)])
def test_F_matches_finite_differences_of_the_nonlinear_model(block: slice, size: float) -> None:
    rng = np.random.default_rng(3)
    n = 17
    dx = np.zeros(15)
    dx[block] = size * rng.normal(size=3)
    # estimate, and the truth it misses by dx
    pe = np.array([LAT, math.radians(10.5), H])
    bge, bae = np.array([1e-3, -2e-3, 5e-4]), np.array([0.1, -0.05, 0.2])
    w_meas, f_meas = W_HAT + bge, F_HAT + bae
    xe = (pe, V.copy(), C0.copy(), bge, bae)
    pt = pe + np.linalg.solve(_T(pe[0], pe[2]), dx[POS])
    xt = (pt, V + dx[VEL], C_from_euler(0, 0, 0) @ _rot(dx[ATT]) @ C0, bge + dx[BG],
          bae + dx[BA])
    assert np.allclose(_error(xt, xe), dx, rtol=1e-6, atol=1e-9)
    h = 1e-2
    dt_ = _deriv(xt, w_meas, f_meas)
    de = _deriv(xe, w_meas, f_meas)
    e_dot = (_error(_step(xt, dt_, h), _step(xe, de, h))
             - _error(_step(xt, dt_, -h), _step(xe, de, -h))) / (2 * h)
    x_nav = np.zeros(NX)
    x_nav[0:3] = pe
    x_nav[3:6] = V
    x_nav[6:10] = quat_from_C(C0)
    F = np.zeros((n, n))
    fill_F(x_nav, F_HAT, n, F)
    lin = F[:15, :15] @ dx
    for rows in (POS, VEL, ATT):
        scale = float(np.abs(F[rows, :15][:, block]).max() * size)
        # second-order terms are below 1e-3 of the first at these perturbation sizes
        np.testing.assert_allclose(e_dot[rows], lin[rows], rtol=0,
                                   atol=max(2e-3 * scale, 1e-10), err_msg=str(rows))


def _rot(rv: np.ndarray) -> np.ndarray:
    from mavpost.geo.rotations import C_from_rotvec

    return np.asarray(C_from_rotvec(rv))


def test_F_terms_that_matter_are_present() -> None:
    """Gravity-gradient, Earth-rate and specific-force couplings have their known size."""
    x_nav = np.zeros(NX)
    x_nav[0:3] = [LAT, 0.2, 0.0]
    x_nav[6] = 1.0
    F = np.zeros((20, 20))
    fill_F(x_nav, np.array([0.0, 0.0, -9.81]), 20, F)
    # vertical gravity gradient: +2g/R on δr_d → δv̇_d (down error grows downwards)
    assert F[5, 2] == pytest.approx(2 * 9.81 / 6.37e6, rel=0.01)
    # tilt → horizontal velocity: δv̇_n = -g δψ_e (f_d = -g)
    assert F[3, 7] == pytest.approx(-9.81, rel=1e-6)
    assert F[4, 6] == pytest.approx(9.81, rel=1e-6)
    # gyro drift feeds the gyro bias
    assert F[9, 17] == 1.0 and F[15, 16] == 1.0


def test_sparse_covariance_step_equals_dense() -> None:
    rng = np.random.default_rng(5)
    lay = StateLayout(20)
    n, m = lay.n, lay.n_aug
    x_nav = np.zeros(NX)
    x_nav[0:3] = [LAT, 0.2, H]
    x_nav[3:6] = V
    x_nav[6:10] = quat_from_C(C0)
    F = np.zeros((n, n))
    fill_F(x_nav, F_HAT, n, F)
    rows, cols = sparsity(lay)
    mask = np.zeros((n, n), dtype=bool)
    mask[rows, cols] = True
    assert not np.any(F[~mask]), "F has entries outside its declared sparsity"
    A = rng.normal(size=(m, m))
    P = A @ A.T
    qd = rng.uniform(0.1, 1.0, n)
    dt = 0.01
    Phi = np.eye(m)
    Phi[:n, :n] += F * dt
    Q = np.zeros((m, m))
    Q[:n, :n] = np.diag(qd * dt)
    expect = Phi @ P @ Phi.T + Q
    P2 = P.copy()
    cov_step(P2, F, rows, cols, n, dt, qd, np.zeros((n, m)))
    np.testing.assert_allclose(P2, expect, rtol=1e-12, atol=1e-12 * np.abs(P).max())


def test_block_covariance_step_equals_dense_second_order() -> None:
    """cov_block against the dense Φ P Φᵀ + Q_d of its docstring (Φ = I + F dT +
    ½ (F dT)², Q_d = Q dT + ½ (F Q + Q Fᵀ) dT² on the n filter states, Φ = I and no
    noise on the 26 states after them) on a random SPD P; float64 rounding only."""
    from mavpost.fusion.errormodel import cov_block

    for n in (17, 20):
        lay = StateLayout(n)
        rows, cols = sparsity(lay)
        F = np.zeros((n, n))
        x = np.zeros(NX)
        x[0], x[2], x[3:6], x[6:10] = LAT, H, V, quat_from_C(C0)
        fill_F(x, F_HAT, n, F)
        rng = np.random.default_rng(n)
        m, dT = n + 26, 0.25
        A = rng.normal(size=(m, m))
        P = A @ A.T + np.eye(m)
        q = rng.uniform(0.1, 1.0, n)
        Phi_d = np.eye(m)
        Phi_d[:n, :n] += F * dT + 0.5 * (F @ F) * dT ** 2
        Q = np.zeros((m, m))
        Q[:n, :n] = np.diag(q) * dT + 0.5 * (F @ np.diag(q) + np.diag(q) @ F.T) * dT ** 2
        expect = Phi_d @ P @ Phi_d.T + Q
        P2, Phi = P.copy(), np.zeros((n, n))
        cov_block(P2, F, rows, cols, n, dT, q, Phi, np.zeros((n, m)), np.zeros(n * n, np.int64),
                  np.zeros(n * n, np.int64), np.zeros((n, n)))
        np.testing.assert_allclose(Phi, Phi_d[:n, :n], rtol=0, atol=1e-15)
        np.testing.assert_allclose(P2, expect, rtol=0, atol=1e-12 * np.abs(expect).max())
        np.testing.assert_array_equal(P2, P2.T)


def test_joseph_scalar_updates_equal_the_batch_update() -> None:
    """Sequential scalar Joseph updates with a diagonal R equal the batch Kalman update."""
    from mavpost.fusion.kalman import innovation_variance, joseph_update

    rng = np.random.default_rng(7)
    m, k = 9, 4
    A = rng.normal(size=(m, m))
    P = A @ A.T + np.eye(m)
    H = rng.normal(size=(k, m))
    r = rng.uniform(0.5, 2.0, k)
    y = rng.normal(size=k)
    S = H @ P @ H.T + np.diag(r)
    K = P @ H.T @ np.linalg.inv(S)
    P_batch = (np.eye(m) - K @ H) @ P
    dx_batch = K @ y
    P2, dx = P.copy(), np.zeros(m)
    u = np.zeros(m)
    for i in range(k):
        s = innovation_variance(P2, H[i], r[i], u)
        joseph_update(P2, dx, H[i], y[i], r[i], s, u)
    np.testing.assert_allclose(dx, dx_batch, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(P2, P_batch, rtol=1e-9, atol=1e-11)
    assert np.all(np.linalg.eigvalsh(P2) > 0)


def test_covariance_over_the_gnss_interval_matches_per_sample_in_a_60_degree_turn() -> None:
    """One covariance step over 0.25 s (means of Ĉ and f_n, second order) against 25
    per-sample steps in a coordinated 60° bank turn at 25 m/s (ω = g tan φ / V = 0.68
    rad/s: Ĉ turns by 10° within the block).  What the block leaves out is the order of
    the rotating terms inside it, a relative part of about ω ΔT / 6 (2.8 %) of the
    second-order growth; the bound is on the whole increment."""
    from mavpost.fusion.errormodel import propagate
    from mavpost.ins import strapdown as sd

    lay = StateLayout(20)
    n, m = lay.n, lay.n_aug
    g, v, bank = 9.81, 25.0, math.radians(60.0)
    om = g * math.tan(bank) / v
    N = 25
    t = 1.4e9 + 0.01 * np.arange(1, N + 1)
    w = np.tile([0.0, om * math.sin(bank), om * math.cos(bank)], (N, 1))
    f = np.tile([0.0, 0.0, -g / math.cos(bank)], (N, 1))
    x0 = sd.NavState.from_euler(1.4e9, LAT, 0.18, H, [v, 0.0, 0.0], bank, 0.0, 0.0).to_array()
    sig = np.r_[[1.0] * 3, [0.05] * 3, [5e-3] * 3, [1e-4] * 3, [0.02] * 3, 3.0, 0.1, [1e-6] * 3]
    P0 = np.zeros((m, m))
    P0[:n, :n] = np.diag(sig ** 2)
    idx = np.r_[0:3, 6:9, 15]
    P0[n:, :] = P0[idx, :]
    P0[:, n:] = P0[:, idx]
    qd = np.r_[[0.0] * 3, [1.5e-3 ** 2] * 3, [1.75e-3 ** 2] * 3, [1e-12] * 3, [1e-8] * 3,
               0.01, 1e-4, [1e-16] * 3]
    rows, cols = sparsity(lay)
    res = []
    for cov_dt in (0.0, 0.25):
        P, phi = P0.copy(), np.eye(n)
        propagate(x0.copy(), np.zeros(11), P, t, w, f, 0, N, 1.4e9, rows, cols, n, qd, True,
                  np.zeros(2), np.zeros((N, NX)), np.zeros((N, n)), np.zeros((N, 11)), phi,
                  True, cov_dt)
        res.append((P, phi))
    (Ps, phis), (Pb, phib) = res
    bound = om * 0.25 / 6.0
    inc = np.abs(np.diag(Ps - P0))[:n]
    assert np.all(np.abs(np.diag(Pb - Ps))[:n] <= bound * inc + 1e-18)
    corr = np.abs(Pb - Ps) / np.sqrt(np.outer(np.diag(Ps), np.diag(Ps)))
    assert corr.max() < bound
    # the chained transition is the product of the per-sample ones to the same order
    assert np.abs(phib - phis).max() <= bound * np.abs(phis - np.eye(n)).max()


def test_levelling_tilt_is_correlated_with_the_accelerometer_bias_so_rest_does_not_shrink_it(
) -> None:
    # at rest the filter sees δv̇ = −[f_n×] δψ − Ĉ δb_a = 0: after levelling that sum is
    # zero by construction, so a zero-velocity-rate observation of it carries nothing
    from mavpost.fusion.filter import level_correlation
    from mavpost.fusion.kalman import innovation_variance, joseph_update
    from mavpost.ins import strapdown as sd

    C = C_from_euler(0.03, -0.02, 0.0)
    n = 17
    P = np.diag(np.r_[np.ones(6), np.full(3, 1e-2), np.full(3, 1e-6), np.full(3, 0.2 ** 2),
                      1.0, 1.0])
    level_correlation(P, C)
    assert np.isclose(np.sqrt(P[6, 6]), 0.2 / 9.81, rtol=1e-2)
    F = np.zeros((n, n))
    fill_F(sd.NavState.from_euler(0.0, 0.9, 0.2, 100.0, [0, 0, 0], 0.03, -0.02, 0.0)
           .to_array(), C.T @ np.array([0.0, 0.0, -9.81]), n, F)
    before = np.diag(P).copy()
    u = np.zeros(n)
    for i in (3, 4):  # the horizontal velocity-rate rows of F
        h = F[i].copy()
        h[0:6] = 0.0
        s = innovation_variance(P, h, 1e-8, u)
        joseph_update(P, np.zeros(n), h, 0.0, 1e-8, s, u)
    np.testing.assert_allclose(np.diag(P)[6:8], before[6:8], rtol=1e-3)
    np.testing.assert_allclose(np.diag(P)[12:15], before[12:15], rtol=1e-3)
