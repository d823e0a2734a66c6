"""The parts of the smoother's 1σ that the graph cannot hold as states: the
scale-factor/misalignment bias change and the slowly varying range errors."""

from __future__ import annotations

import math

import numpy as np

from mavpost.fusion.smoother.config import noise_figures
from mavpost.fusion.smoother.graph import ImuSegments, rate_change_variance
from mavpost.fusion.smoother.measurements import PseudorangeRows, slow_error_covariance
from mavpost.geo.frames import C_ne, ecef_from_lla


def test_scale_factor_and_misalignment_come_from_the_datasheet() -> None:
    nf = noise_figures({"imu.gyro_scale_factor_pct": 0.2, "imu.acc_misalignment_deg": 0.1})
    assert math.isclose(nf.gyro_scale_factor, 0.002)
    assert math.isclose(nf.acc_misalignment_rad, math.radians(0.1))
    assert nf.acc_scale_factor == 0.0 and nf.gyro_misalignment_rad == 0.0


def test_rate_change_variance_follows_the_rate_steps() -> None:
    # 3 epoch intervals of 4 samples: rate 0, then 0.7 rad/s about x, then held
    rate = np.repeat([[0.0, 0.0, 0.0], [0.7, 0.0, 0.0], [0.7, 0.0, 0.0]], 4, axis=0)
    seg = ImuSegments(np.repeat([1, 2, 3], 4).astype(np.int64), rate, np.zeros_like(rate),
                      np.full(12, 0.0625))
    sf, mis = 0.002, math.radians(0.1)
    v = rate_change_variance(seg, 4, sf, mis, "gyro")
    assert v.shape == (3, 3)
    assert np.all(v[0] == 0.0) and np.all(v[2] == 0.0)      # no change: no bias change
    np.testing.assert_allclose(v[1], [(sf * 0.7) ** 2, (mis * 0.7) ** 2, (mis * 0.7) ** 2],
                               rtol=1e-12)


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
    # an epoch with fewer than four pseudoranges takes its neighbour's
    rows2 = PseudorangeRows(ep=np.r_[np.zeros(m), np.ones(3)].astype(np.int64),
                            sat=np.r_[rows.sat, rows.sat[:3]], t_gps_s=np.zeros(m + 3),
                            rs_e_m=np.r_[rs, rs[:3]], z_m=np.zeros(m + 3), dts_m=np.zeros(m + 3),
                            delay_m=np.zeros(m + 3), sigma_m=np.r_[sig_w, sig_w[:3]],
                            bias_sigma_m=np.r_[sig_slow, sig_slow[:3]],
                            bias_id=np.full(m + 3, -1, dtype=np.int64), el_rad=np.r_[el, el[:3]])
    two = slow_error_covariance(rows2, 2, np.stack([r, r]), np.r_[w, w[:3]])
    np.testing.assert_allclose(two[1], two[0])
