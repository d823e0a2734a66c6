"""The parts of the smoother's 1σ that the graph cannot hold as states: the
scale-factor/misalignment bias change and the slowly varying range errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from mavpost.fusion.smoother.config import noise_figures
from mavpost.fusion.smoother.graph import ImuSegments, bias_walk, interval_means
from mavpost.fusion.smoother.measurements import PseudorangeRows, slow_error_covariance
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.geo.rotations import attitude_error


def test_scale_factor_and_misalignment_come_from_the_datasheet() -> None:
    nf = noise_figures({"imu.gyro_scale_factor_pct": 0.2, "imu.acc_misalignment_deg": 0.1})
    assert math.isclose(nf.gyro_scale_factor, 0.002)
    assert math.isclose(nf.acc_misalignment_rad, math.radians(0.1))
    assert nf.acc_scale_factor == 0.0 and nf.gyro_misalignment_rad == 0.0


def test_bias_walk_holds_a_constant_scale_factor_and_misalignment_exactly() -> None:
    """A constant E (scale factor and misalignment) of a rate that steps up, back down
    and up again: the biases E x̄ it causes per interval satisfy the bias process with
    the true E and zero noise — the same error at each return to the same rate, which a
    random walk of its changes would not hold."""
    rng = np.random.default_rng(5)
    nf = noise_figures({"imu.gyro_scale_factor_pct": 0.2, "imu.gyro_misalignment_deg": 0.1,
                        "imu.acc_scale_factor_pct": 0.2, "imu.acc_misalignment_deg": 0.1})
    steps = np.array([[0, 0, 0], [0.7, 0.1, -0.2], [0, 0, 0], [0.7, 0.1, -0.2], [0.3, 0, 0.5]])
    force = np.array([[0, 0, -9.8], [1, 2, -19.6], [0, 0, -9.8], [1, 2, -19.6], [0, 0, -12]])
    rate = np.repeat(steps, 4, axis=0) + rng.normal(0, 0.01, (20, 3))
    f = np.repeat(force, 4, axis=0) + rng.normal(0, 0.1, (20, 3))
    seg = ImuSegments(np.repeat(np.arange(1, 6), 4).astype(np.int64), rate, f,
                      np.full(20, 0.0625))
    walk = bias_walk(seg, 0.25 * np.arange(6), nf)
    assert walk.regressor is not None and walk.regressor.shape == (5, 6, 18)
    E_a = rng.normal(0, 0.002, (3, 3))
    E_g = rng.normal(0, 0.002, (3, 3))
    w_mean, f_mean = interval_means(seg, 6)
    b = np.concatenate([f_mean @ E_a.T, w_mean @ E_g.T], axis=1)   # bias of interval k
    B = np.vstack([b, b[-1:]])                                     # B_k holds over k + 1
    m = np.r_[E_a.ravel(), E_g.ravel()]
    resid = B[1:] - B[:-1] - walk.regressor @ m
    np.testing.assert_allclose(resid, 0.0, atol=1e-15)
    # the prior: scale factor on the diagonals, misalignment off them
    np.testing.assert_allclose(walk.prior_sigma[[0, 4, 8, 9, 13, 17]], 0.002)
    np.testing.assert_allclose(walk.prior_sigma[[1, 3, 10]], math.radians(0.1))
    # the random walk: datasheet density over the spacing of the intervals' centres
    assert np.allclose(walk.sigma[:, 0], math.sqrt(nf.acc_bias_rw_psd * 0.25))
    # no figures: no scale-factor state
    assert bias_walk(seg, 0.25 * np.arange(6), noise_figures({})).regressor is None


def test_slow_error_covariance_is_the_spread_of_least_squares_under_biases() -> None:
    """Monte Carlo: constant per-satellite range biases of the given σ, solved per epoch by
    the weighted least squares the covariance describes, spread like the covariance."""
    rng = np.random.default_rng(3)
    lat, lon = math.radians(52.3), math.radians(10.5)
    r = np.asarray(ecef_from_lla(lat, lon, 100.0)).reshape(3)
    C_en = np.asarray(C_ne(lat, lon)).T
    az = np.radians([10, 80, 150, 200, 260, 320, 40])
    el = np.radians([70, 35, 20, 50, 15, 30, 60])
    u_n = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)], 1)
    rs = r + 2.2e7 * u_n @ C_en.T
    m = len(az)
    sig_w = 1.0 / np.sin(el)
    sig_slow = np.linspace(0.5, 2.0, m)
    sats = np.array([f"G{i:02d}" for i in range(m)])
    rows = PseudorangeRows(ep=np.zeros(m, dtype=np.int64), sat=sats,
                           t_gps_s=np.zeros(m), rs_e_m=rs, z_m=np.zeros(m), dts_m=np.zeros(m),
                           delay_m=np.zeros(m), sigma_m=sig_w, bias_sigma_m=sig_slow,
                           bias_id=np.full(m, -1, dtype=np.int64), el_rad=el)
    w = 1.0 / sig_w**2
    cov = slow_error_covariance(rows, 1, r[None, :], w)[0]
    h = np.concatenate([-u_n, np.ones((m, 1))], axis=1)
    b = rng.standard_normal((20000, m)) * sig_slow
    x = np.linalg.solve(h.T @ (w[:, None] * h), (h.T * w) @ b.T).T   # (draws, 4)
    emp = np.cov(x[:, :3].T)
    np.testing.assert_allclose(np.diag(cov), np.diag(emp), rtol=0.05)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    # errors common to the satellites (residual atmosphere, one scale error per epoch):
    # most goes into the clock, what maps into the position is their response summed
    a_c = 0.5 * 4.0 / np.sin(el)           # iono_frac × a 4 m zenith ionosphere
    b_c = 0.02 * 2.4 / np.sin(el)          # tropo_frac × a 2.4 m zenith troposphere
    sig_tot = np.sqrt(sig_slow**2 + a_c**2 + b_c**2)
    rows_c = dataclasses.replace(rows, bias_sigma_m=sig_tot,
                                 common_m=np.stack([a_c, b_c], axis=1))
    cov_c = slow_error_covariance(rows_c, 1, r[None, :], w)[0]
    n = 20000
    bc = (rng.standard_normal((n, m)) * sig_slow + rng.standard_normal((n, 1)) * a_c
          + rng.standard_normal((n, 1)) * b_c)
    xc = np.linalg.solve(h.T @ (w[:, None] * h), (h.T * w) @ bc.T).T
    np.testing.assert_allclose(np.diag(cov_c), np.diag(np.cov(xc[:, :3].T)), rtol=0.05)
    # taken as independent per satellite they would give another (wrong) spread
    indep = slow_error_covariance(dataclasses.replace(rows_c, common_m=None), 1, r[None, :],
                                  w)[0]
    assert not np.allclose(np.diag(indep), np.diag(cov_c), rtol=0.2)
    # an epoch with fewer than four pseudoranges takes its neighbour's
    rows2 = PseudorangeRows(ep=np.r_[np.zeros(m), np.ones(3)].astype(np.int64),
                            sat=np.r_[rows.sat, rows.sat[:3]], t_gps_s=np.zeros(m + 3),
                            rs_e_m=np.r_[rs, rs[:3]], z_m=np.zeros(m + 3), dts_m=np.zeros(m + 3),
                            delay_m=np.zeros(m + 3), sigma_m=np.r_[sig_w, sig_w[:3]],
                            bias_sigma_m=np.r_[sig_slow, sig_slow[:3]],
                            bias_id=np.full(m + 3, -1, dtype=np.int64), el_rad=np.r_[el, el[:3]])
    two = slow_error_covariance(rows2, 2, np.stack([r, r]), np.r_[w, w[:3]])
    np.testing.assert_allclose(two[1], two[0])


def test_bridge_attitude_carries_the_attitude_through_a_gap_by_the_gyros() -> None:
    """A constant turn (0.7 rad/s about z, 0.1 about x): epochs without a GNSS velocity,
    at the start and inside, get the attitude the gyros carry from the nearest valid
    epoch — the exact rotation — instead of a held or interpolated one."""
    from mavpost.fusion.smoother.seed import bridge_attitude
    from mavpost.geo.rotations import C_from_euler, C_from_rotvec
    from mavpost.log import IMU_GYRO

    rate = np.array([0.1, 0.0, 0.7])
    bias = np.array([0.01, -0.02, 0.005])
    t_imu = 0.01 * np.arange(0, 1001)
    imu = pd.DataFrame({"t_gps_s": t_imu, **{c: np.full(t_imu.size, rate[i] + bias[i])
                                            for i, c in enumerate(IMU_GYRO)}})
    t = 0.25 * np.arange(1, 40)
    C0 = C_from_euler(0.2, -0.1, 1.0)
    truth = np.stack([C0 @ C_from_rotvec(rate * tk) for tk in t])
    valid = np.ones(t.size, dtype=bool)
    valid[:5] = False            # the window starts without a velocity
    valid[20:28] = False         # a gap inside
    wrong = truth.copy()
    wrong[~valid] = np.eye(3)    # what a held course would give: anything
    out = bridge_attitude(imu, t, wrong, valid, bias)
    err = np.degrees(np.abs(attitude_error(out, truth))).max()
    assert err < 1e-6, err
    np.testing.assert_array_equal(out[valid], truth[valid])


def test_seed_clock_is_moved_onto_the_pseudoranges_by_whole_milliseconds() -> None:
    """A seed whose clock convention differs from the observations' by the receiver's
    1 ms steering step (a filter that kept its clock continuous through it) is moved by
    exactly that step; a seed within metres of the code keeps its clock."""
    from mavpost.fusion.smoother import MS_M, Seed, clock_on_code
    from mavpost.fusion.smoother.measurements import GnssRows, LocalFrame, TdcpRows
    from mavpost.gnss.models import pseudorange_kernel

    lat, lon = math.radians(52.3), math.radians(10.5)
    r = np.asarray(ecef_from_lla(lat, lon, 100.0)).reshape(3)
    C_en = np.asarray(C_ne(lat, lon)).T
    az = np.radians([10, 80, 150, 200, 260, 320])
    el = np.radians([70, 35, 20, 50, 15, 30])
    u_n = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)], 1)
    rs = r + 2.2e7 * u_n @ C_en.T
    n_ep, m = 5, len(az)
    clk_true = 120.0 + 0.3 * np.arange(n_ep)
    ep = np.repeat(np.arange(n_ep), m).astype(np.int64)
    rs_all = np.ascontiguousarray(np.tile(rs, (n_ep, 1)))
    z, _ = pseudorange_kernel(np.ascontiguousarray(np.tile(r, (n_ep * m, 1))),
                              np.ascontiguousarray(clk_true[ep]), rs_all,
                              np.zeros(n_ep * m), np.zeros(n_ep * m))
    pr = PseudorangeRows(ep=ep, sat=np.tile(np.array([f"G{i:02d}" for i in range(m)]), n_ep),
                         t_gps_s=ep * 0.25, rs_e_m=rs_all, z_m=np.asarray(z),
                         dts_m=np.zeros(n_ep * m), delay_m=np.zeros(n_ep * m),
                         sigma_m=np.ones(n_ep * m), bias_sigma_m=np.ones(n_ep * m),
                         bias_id=np.full(n_ep * m, -1, dtype=np.int64), el_rad=np.tile(el, n_ep))
    empty = TdcpRows(*(np.zeros(0, dtype=np.int64),) * 2, np.zeros(0, dtype="U3"), np.zeros(0),
                     np.zeros((0, 3)), np.zeros((0, 3)), *(np.zeros(0),) * 4)
    rows = GnssRows(0.25 * np.arange(n_ep), pr, empty, 0, np.zeros(0), 0, pd.DataFrame())
    frame = LocalFrame.at(r)
    C_nb = np.repeat(np.eye(3)[None], n_ep, axis=0)

    def seed(clk: np.ndarray) -> Seed:
        return Seed(0.25 * np.arange(n_ep), np.tile(r, (n_ep, 1)), np.zeros((n_ep, 3)), C_nb,
                    np.zeros(3), np.zeros(3), clk, np.zeros(n_ep), 0.01, 0.1, 0.0, "test")

    moved = clock_on_code(seed(clk_true + 3.0 - MS_M), rows, frame, np.zeros(3))
    np.testing.assert_allclose(moved.clk_m, clk_true + 3.0, atol=1e-6)
    near = seed(clk_true + 20.0)
    assert clock_on_code(near, rows, frame, np.zeros(3)) is near


def test_multipath_equivalent_white_noise_holds_the_information_of_the_gauss_markov_mean(
) -> None:
    """A Gauss–Markov multipath (σ, τ) sampled every Δt: the mean of N samples has the
    variance σ²/N² Σ_ij a^|i−j| (a = exp(−Δt/τ)); white rows of the equivalent σ give
    the same variance for N ≫ τ/Δt (the sum's closed form leaves 2a(1 − a^N)/(1 − a)² of
    N(1 + a)/(1 − a), i.e. under 0.3 % at N = 10⁵).  The first row of a satellite and a
    row after a gap of more than 5τ carry the full σ; shuffling the rows changes nothing."""
    from mavpost.fusion.smoother.measurements import multipath_equivalent_sigma_m

    sig, tau, dt, n = 1.5, 30.0, 0.25, 100_000
    a = math.exp(-dt / tau)
    t = dt * np.arange(n)
    eq = multipath_equivalent_sigma_m(t, np.full(n, "G05"), sig, tau)
    exact = sig**2 / n**2 * (n * (1 + a) / (1 - a) - 2 * a * (1 - a**n) / (1 - a) ** 2)
    assert eq[0] == sig
    assert math.isclose(float(np.sum(1.0 / eq[1:] ** 2)) ** -1, exact, rel_tol=3e-3)
    # two satellites, one with a gap of 6τ; rows in any order
    t2 = np.r_[dt * np.arange(10), dt * np.arange(5), 6 * tau + dt * np.arange(3)]
    sat = np.array(["G01"] * 10 + ["G02"] * 8)
    perm = np.random.default_rng(1).permutation(t2.size)
    got = np.empty(t2.size)
    got[perm] = multipath_equivalent_sigma_m(t2[perm], sat[perm], sig, tau)
    full = [0, 10, 15]
    np.testing.assert_array_equal(got[full], sig)
    rest = np.setdiff1d(np.arange(t2.size), full)
    np.testing.assert_allclose(got[rest], sig * math.sqrt((1 + a) / (1 - a)), rtol=1e-12)
    assert np.all(multipath_equivalent_sigma_m(t2, sat, 0.0, tau) == 0.0)


def test_multipath_equivalent_rows_hold_the_offset_information_of_gauss_markov_and_white(
) -> None:
    """Rows of one track with white code noise σ_w plus the Gauss–Markov multipath: the
    information about a constant offset that white rows of σ_w² + σ_eq² give is within
    a few per cent below the exact one, 1ᵀ C⁻¹ 1 with the track's full covariance C
    (conservative: it leaves out the first samples' extra information); the rows taken
    as white with σ_w² + σ_mp² would claim some hundred times more."""
    from mavpost.fusion.smoother.measurements import multipath_equivalent_sigma_m

    n, dt, tau, s_mp, s_w = 2000, 0.25, 30.0, 1.5, 1.5
    t = dt * np.arange(n)
    i = np.arange(n)
    C = s_mp**2 * np.exp(-dt / tau) ** np.abs(i[:, None] - i[None, :]) + s_w**2 * np.eye(n)
    exact = float(np.ones(n) @ np.linalg.solve(C, np.ones(n)))
    eq = multipath_equivalent_sigma_m(t, np.full(n, "G07"), s_mp, tau)
    info = float(np.sum(1.0 / (s_w**2 + eq**2)))
    assert 0.95 * exact < info <= exact
    assert n / (s_w**2 + s_mp**2) > 50 * exact
