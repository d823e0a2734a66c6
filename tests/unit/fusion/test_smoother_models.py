"""The smoother's building blocks: datasheet noise, gtsam's factors on known data,
the GNSS model Jacobians against finite differences."""

from __future__ import annotations

import dataclasses
import itertools
import math

import gtsam
import numpy as np
import pandas as pd
import pytest

from mavpost.errors import ConfigError
from mavpost.fusion.smoother.config import noise_figures
from mavpost.fusion.smoother.graph import imu_params, imu_segments, preintegrate, robust_weights
from mavpost.fusion.smoother.measurements import (
    LocalFrame,
    PseudorangeRows,
    TdcpRows,
    pseudorange_model,
    tdcp_model,
)
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.geo.rotations import C_from_euler, C_from_rotvec
from mavpost.geo.wgs84 import gravity_e, omega_ie_e
from mavpost.gnss.ephemeris import geometric_range
from mavpost.ins.strapdown import NavState, mechanise
from mavpost.log import IMU_ACC, IMU_GYRO


def test_noise_figures_come_from_the_datasheet_keys() -> None:
    specs = {"imu.gyro_noise_dps_rthz": 0.2, "imu.acc_noise_ug_rthz": 100.0,
             "imu.gyro_gm_sigma_dps": 0.01, "imu.gyro_gm_tau_s": 100.0,
             "imu.gyro_temp_coeff_dps_per_degc": 0.01, "gnss.code_mp_sigma_m": 99.0}
    nf = noise_figures(specs, temp_span_degc=10.0, duration_s=500.0)
    assert nf.gyro_psd == pytest.approx(math.radians(0.2) ** 2)
    assert nf.acc_psd == pytest.approx((100e-6 * 9.80665) ** 2)
    gm = 2 * math.radians(0.01) ** 2 / 100.0
    temp = (math.radians(0.01) * 10.0) ** 2 / 500.0
    assert nf.gyro_bias_rw_psd == pytest.approx(gm + temp)
    assert "gnss.code_mp_sigma_m" not in nf.specs  # an environment figure is never used
    with pytest.raises(ConfigError, match="unknown"):
        noise_figures(specs, overrides={"imu.gyro_noise": 1.0})


def test_gtsam_pseudorange_factor_has_the_sagnac_term() -> None:
    """gtsam 4.3's PseudorangeFactor agrees with mavpost's range with the Sagnac term
    (and not with the plain distance) on a known geometry."""
    rr = np.asarray(ecef_from_lla(math.radians(52.3), math.radians(10.5), 100.0)).reshape(3)
    rs = np.array([1.5e7, -1.0e7, 2.0e7])
    f = gtsam.PseudorangeFactor(1, 2, 0.0, rs, 0.0, gtsam.noiseModel.Isotropic.Sigma(1, 1.0))
    v = gtsam.Values()
    v.insert(1, gtsam.Point3(*rr))
    v.insert(2, 0.0)
    err = float(f.unwhitenedError(v)[0])
    sagnac = float(geometric_range(rs, rr)) - float(np.linalg.norm(rs - rr))
    assert abs(sagnac) > 10.0
    assert err == pytest.approx(float(geometric_range(rs, rr)), abs=1e-6)


def _ideal_flight(duration_s: float = 10.0):
    """An error-free 100 Hz IMU (constant rates) and the strapdown's states."""
    n = int(duration_s * 100)
    t0 = 1.4e9
    t = t0 + 0.01 * np.arange(1, n + 1)
    w = np.tile([0.02, -0.01, 0.25], (n, 1))
    f = np.tile([0.3, 0.0, -9.9], (n, 1))
    init = NavState.from_euler(t0, math.radians(52.3), math.radians(10.5), 150.0,
                               [20.0, 10.0, 0.0], 0.1, 0.05, 0.3)
    nav = mechanise((t, w, f), init)
    return t, w, f, nav


@pytest.mark.parametrize("coriolis", [True, False])
def test_combined_imu_factor_with_earth_rate_is_exact_on_ideal_data(coriolis: bool) -> None:
    """The smoother's preintegration (rotation-compensated specific force, Earth rate as
    Coriolis) reproduces the strapdown's exact solution of constant rates."""
    t, w, f, nav = _ideal_flight()
    r_e = np.asarray(ecef_from_lla(nav.lat_rad, nav.lon_rad, nav.h_m)).reshape(-1, 3)
    frame = LocalFrame.at(r_e[0])
    C_wn = np.swapaxes(frame.C_nw(r_e), 1, 2)
    p_w, C_wb = frame.to_w(r_e), C_wn @ nav.C_nb
    v_w = np.einsum("eij,ej->ei", C_wn, nav.v_eb_n)
    nf = noise_figures({})
    w_ie = frame.C_we @ omega_ie_e() if coriolis else np.zeros(3)
    zero = gtsam.imuBias.ConstantBias()
    rows = np.arange(0, len(t) - 24, 25)  # 4 Hz epochs: rows of nav (row 0 = t0)
    t_nav = np.r_[t[0] - 0.01, t]
    t_ep = t_nav[rows]
    # a sample at t0 marks the start (the one at t_j covers (t_j−1, t_j])
    imu = pd.DataFrame({"t_gps_s": t_nav, **{c: np.r_[w[:1, i], w[:, i]] for i, c in
                                            enumerate(IMU_GYRO)},
                        **{c: np.r_[f[:1, i], f[:, i]] for i, c in enumerate(IMU_ACC)}})
    seg = imu_segments(imu, t_ep)
    params = [imu_params(nf, frame.C_we @ np.asarray(gravity_e(0.5 * (r_e[a] + r_e[b])))
                         .reshape(3), w_ie) for a, b in itertools.pairwise(rows)]
    pims = preintegrate(seg, len(rows), params, [zero] * (len(rows) - 1))
    errs = []
    for (k0, k1), pim in zip(itertools.pairwise(rows), pims, strict=True):
        fac = gtsam.ImuFactor(1, 2, 3, 4, 5, pim)
        v = gtsam.Values()
        v.insert(1, gtsam.Pose3(gtsam.Rot3(C_wb[k0]), p_w[k0]))
        v.insert(2, v_w[k0])
        v.insert(3, gtsam.Pose3(gtsam.Rot3(C_wb[k1]), p_w[k1]))
        v.insert(4, v_w[k1])
        v.insert(5, zero)
        errs.append(fac.unwhitenedError(v))
    e = np.abs(np.asarray(errs))
    rot, pos, vel = e[:, 0:3].max(), e[:, 3:6].max(), e[:, 6:9].max()
    # Coriolis over 0.25 s at 22 m/s: 2Ω×v ≈ 3e-3 m/s² → 8e-4 m/s, 1e-4 m.  Without the
    # rotation compensation gtsam's first-order step leaves ½ Δt ω×f (here 3.4e-4 m/s
    # per interval); with it what remains is second order in Δt (4e-7 m/s; the bounds
    # are 1/70 and 1/30 of the uncompensated error, 1/150 of the factor's own velocity
    # noise, 7.4e-4 m/s).
    if coriolis:
        assert rot < 1e-9 and vel < 5e-6 and pos < 1e-6, (rot, vel, pos)
    else:
        assert rot > 1e-6 and vel > 5e-4 and pos > 5e-5, (rot, vel, pos)


def _poses(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    C = C_from_euler(rng.uniform(-0.8, 0.8, n), rng.uniform(-0.3, 0.3, n),
                     rng.uniform(-3, 3, n))
    p = rng.normal(0.0, 500.0, (n, 3))
    return np.asarray(C), p


def test_gnss_model_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(3)
    frame = LocalFrame.at(ecef_from_lla(math.radians(52.3), math.radians(10.5), 90.0))
    n_ep = 3
    C, p = _poses(n_ep, rng)
    clk = rng.normal(0, 1e3, n_ep)
    l_ba = np.array([0.3, -0.1, -0.4])
    up = np.asarray(C_ne(frame.lat0_rad, frame.lon0_rad)).T @ np.array([0.0, 0.0, -1.0])
    rs = frame.r0_e_m + 2.2e7 * (up + rng.normal(0, 0.4, (6, 3)))
    pr = PseudorangeRows(ep=np.array([0, 0, 1, 1, 2, 2]), sat=np.array(["G01"] * 6),
                         t_gps_s=np.zeros(6), rs_e_m=rs, z_m=np.zeros(6), dts_m=np.ones(6),
                         delay_m=np.full(6, 2.0), sigma_m=np.ones(6), bias_sigma_m=np.ones(6),
                         bias_id=np.array([0, 1, 0, 1, 0, -1]), el_rad=np.ones(6))
    bias = np.array([1.5, -2.0])
    r0, h = pseudorange_model(pr, frame, C, p, clk, bias, l_ba)
    td = TdcpRows(ep0=np.array([0, 1]), ep1=np.array([1, 2]), sat=np.array(["G01"] * 2),
                  t_gps_s=np.zeros(2), rs0_e_m=rs[:2], rs1_e_m=rs[2:4] + 10.0, z_m=np.zeros(2),
                  ddts_m=np.ones(2), ddelay_m=np.ones(2), sigma_m=np.ones(2))
    _, h0, h1 = tdcp_model(td, frame, C, p, clk, l_ba, windup=False)
    eps = 3e-3  # central: truncation ≈ eps²/6·|l| ≈ 1e-6, rounding of ρ (4e-9 m) / 2eps ≈ 1e-6

    def shifted(ep: int, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        C2, p2 = C.copy(), p.copy()
        C2[ep] = C[ep] @ C_from_rotvec(d[:3])  # gtsam Pose3 retract
        p2[ep] = p[ep] + C[ep] @ d[3:]
        return C2, p2

    for i in range(6):
        for ep in range(n_ep):
            d = np.zeros(6)
            d[i] = eps
            Cp, pp = shifted(ep, d)
            Cm, pm = shifted(ep, -d)
            num = (pseudorange_model(pr, frame, Cp, pp, clk, bias, l_ba)[0]
                   - pseudorange_model(pr, frame, Cm, pm, clk, bias, l_ba)[0]) / (2 * eps)
            ana = np.where(pr.ep == ep, h[:, i], 0.0)
            np.testing.assert_allclose(num, ana, atol=1e-5, err_msg=f"pr i={i} ep={ep}")
            num_t = (tdcp_model(td, frame, Cp, pp, clk, l_ba, windup=False)[0]
                     - tdcp_model(td, frame, Cm, pm, clk, l_ba, windup=False)[0]) / (2 * eps)
            ana_t = np.where(td.ep0 == ep, h0[:, i], 0.0) + np.where(td.ep1 == ep, h1[:, i], 0.0)
            np.testing.assert_allclose(num_t, ana_t, atol=1e-5, err_msg=f"td i={i} ep={ep}")
            # the wind-up left out of the Jacobian: at most λ/2π per radian (documented)
            num_w = (tdcp_model(td, frame, Cp, pp, clk, l_ba)[0]
                     - tdcp_model(td, frame, Cm, pm, clk, l_ba)[0]) / (2 * eps)
            assert np.all(np.abs(num_w - num_t) <= 299792458.0 / 1575.42e6 / (2 * np.pi) + 1e-6)
    # clock and range bias enter with unit coefficients
    r_c = pseudorange_model(pr, frame, C, p, clk + 1.0, bias, l_ba)[0]
    np.testing.assert_allclose(r_c - r0, 1.0, atol=1e-6)
    r_b = pseudorange_model(pr, frame, C, p, clk, bias + np.array([1.0, 0.0]), l_ba)[0]
    np.testing.assert_allclose(r_b - r0, (pr.bias_id == 0).astype(float), atol=1e-6)
    # the common residual-ionosphere scale α enters with the broadcast delay I (the
    # graph's column); without I in the rows it has no effect
    iono = np.array([2.0, 5.5, 1.2, 3.3, 7.0, 0.4])
    pr_i = dataclasses.replace(pr, iono_m=iono)
    np.testing.assert_allclose(pseudorange_model(pr_i, frame, C, p, clk, bias, l_ba)[0], r0,
                               atol=1e-9)
    r_a = pseudorange_model(pr_i, frame, C, p, clk, bias, l_ba, iono_scale=0.3)[0]
    np.testing.assert_allclose(r_a - r0, 0.3 * iono, atol=1e-6)
    np.testing.assert_array_equal(
        pseudorange_model(pr, frame, C, p, clk, bias, l_ba, iono_scale=0.3)[0], r0)


def test_robust_weights_down_weight_and_reject() -> None:
    r = np.array([0.5, -2.0, 4.0, 10.0])
    w, rho = robust_weights(r, "huber", 2.5, 6.0)
    np.testing.assert_allclose(w, [1.0, 1.0, 2.5 / 4.0, 0.0])
    assert rho[0] == pytest.approx(0.125) and rho[3] == pytest.approx(2.5 * 6 - 0.5 * 6.25)
    wc, _ = robust_weights(r, "cauchy", 2.5, 6.0)
    assert 0 < wc[2] < wc[1] < wc[0] <= 1 and wc[3] == 0.0


def test_tdcp_windup_agrees_with_the_simulators_model() -> None:
    """The smoother's wind-up change over a yaw turn of the airframe against the
    simulator's independent wind-up model (same physics, other code)."""
    from mavpost.fusion.smoother.measurements import tdcp_windup_m
    from mavpost.sim.windup import phase_windup_cyc

    lat, lon = math.radians(52.3), math.radians(10.5)
    frame = LocalFrame.at(ecef_from_lla(lat, lon, 90.0))
    n = 12
    yaw = np.radians(np.arange(n) * 15.0)
    C_nb = C_from_euler(np.full(n, 0.3), np.zeros(n), yaw)   # banked, turning
    up = np.asarray(C_ne(lat, lon)).T @ np.array([0.3, 0.5, -1.0])
    rs = np.broadcast_to(frame.r0_e_m + 2.2e7 * up / np.linalg.norm(up), (n, 3))
    r_a = np.broadcast_to(frame.r0_e_m, (n, 3))
    t = 1.4e9 + 0.25 * np.arange(n)
    td = TdcpRows(ep0=np.arange(n - 1), ep1=np.arange(1, n), sat=np.array(["G01"] * (n - 1)),
                  t_gps_s=t[1:], rs0_e_m=rs[:-1], rs1_e_m=rs[1:], z_m=np.zeros(n - 1),
                  ddts_m=np.zeros(n - 1), ddelay_m=np.zeros(n - 1), sigma_m=np.ones(n - 1))
    ours = tdcp_windup_m(td, frame, C_nb, r_a[:-1], r_a[1:])  # w = n at the origin
    sim = phase_windup_cyc(rs[:, None, :], r_a, t, C_nb, np.full(n, lat), np.full(n, lon))[:, 0]
    lam = 299792458.0 / 1575.42e6
    np.testing.assert_allclose(ours, lam * np.diff(sim), atol=1e-6)
    assert np.all(np.abs(ours) > 1e-3)  # 15° of turn is ~1/24 cycle (8 mm)


def test_gnss_rows_follow_the_filter_gnss_model() -> None:
    """The smoother's pseudorange rows come from the GNSS model it is given (the
    filter's ``FilterConfig.gnss``): its mask, its white code σ and its residual
    atmosphere as the part common to an epoch's satellites."""
    from dataclasses import replace

    from mavpost.formats.registry import open_log
    from mavpost.fusion.config import filter_gnss_model
    from mavpost.fusion.smoother.measurements import gnss_rows
    from mavpost.gnss.corrected import code_sigma_m
    from mavpost.gnss.pipeline import gnss_solution
    from mavpost.sample_data import sample_data_dir

    d = sample_data_dir()
    log = open_log([d / "flight.obs", d / "flight.nav"])
    obs = log.gnss_obs
    t = obs["t_gps_s"].to_numpy()
    obs = obs.loc[t < t[0] + 10.0].reset_index(drop=True)
    sol = gnss_solution(log.replace(gnss_obs=obs)).table
    ok = np.isfinite(sol["lat_rad"].to_numpy())
    r = np.asarray(ecef_from_lla(sol["lat_rad"].to_numpy()[ok], sol["lon_rad"].to_numpy()[ok],
                                 sol["h_m"].to_numpy()[ok])).reshape(-1, 3)
    ts = sol["t_gps_s"].to_numpy()[ok]
    model = filter_gnss_model({"code_sigma_zenith_m": 1.0, "phase_sigma_m": 0.003})
    rows = {}
    for mask in (10.0, 30.0):
        m = replace(model, elev_mask_deg=mask)
        rows[mask] = gnss_rows(obs, log.ephemeris, log.iono, ts, r, np.zeros(len(ts)),
                               model=m, block_s=0.0)
    low, high = rows[10.0].pr, rows[30.0].pr
    assert len(high) < len(low)
    assert np.degrees(high.el_rad).min() >= 30.0 - 1e-6 > np.degrees(low.el_rad).min()
    # the white part is the model's code σ; the common part its residual atmosphere
    white = code_sigma_m(model, low.el_rad)
    np.testing.assert_allclose(white, 1.0 / np.sin(low.el_rad), rtol=1e-12)
    assert low.common_m is not None
    assert np.all(low.common_m[:, 0] > 0.0) and np.all(low.common_m[:, 1] > 0.0)
    assert np.all(low.sigma_m**2 + 1e-9 >= white**2 + np.sum(low.common_m**2, axis=1))
