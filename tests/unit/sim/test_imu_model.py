"""The IMU error model: noise figures recovered by Allan deviation, saturation flags,
scale factor and misalignment as documented, reproducibility."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from mavpost.errors import ConfigError
from mavpost.ins.allan import allan_deviation, avar_gauss_markov, cluster_sizes
from mavpost.log import IMU, IMU_ACC, IMU_GYRO
from mavpost.sim.imu_model import (
    G0_MPS2,
    ImuErrorConfig,
    apply_imu_errors,
    ideal_imu,
    simulate_imu,
    temperature_degc,
)
from mavpost.sim.trajectory import Trajectory

DEG = np.pi / 180.0
CFG = ImuErrorConfig()
N_G = CFG.gyro_noise_dps_rthz * DEG
N_A = CFG.acc_noise_ug_rthz * 1e-6 * G0_MPS2
S_G = CFG.gyro_gm_sigma_dps * DEG
S_A = CFG.acc_gm_sigma_mg * 1e-3 * G0_MPS2
T0 = 1398765600.0


def _static(cfg: ImuErrorConfig, hours: float, seed: int) -> tuple[np.ndarray, object]:
    """Static samples (ω = Earth-rate-free zero, f = −g) with the full error model;
    returns (M, 6) outputs with the temperature-driven bias removed via the truth."""
    m = round(hours * 3600 * cfg.rate_hz)
    t = T0 + np.arange(1, m + 1) / cfg.rate_hz
    w = np.zeros((m, 3))
    f = np.tile([0.0, 0.0, -9.81], (m, 1))
    df, st = apply_imu_errors(t, w, f, cfg, np.random.default_rng(seed))
    y = df[IMU_GYRO + IMU_ACC].to_numpy()
    return y - np.hstack([st.gyro_bias_temp_rps, st.acc_bias_temp_mps2]), st


def test_angle_and_velocity_random_walk_from_static_hour() -> None:
    # The full default model for one hour at 100 Hz (360,000 samples); the temperature
    # ramp is removed with the truth states, turn-on bias and Gauss-Markov stay in.
    y, _ = _static(CFG, 1.0, seed=11)
    res = allan_deviation(y, 0.01, m=[1, 2, 5, 10, 20, 50, 100])
    at_1s = res.adev[-1] / np.array([N_G] * 3 + [N_A] * 3)
    assert np.all(np.abs(at_1s - 1.0) < 0.10), at_1s
    slope = np.polyfit(np.log(res.tau_s), np.log(res.adev), 1)[0]
    np.testing.assert_allclose(slope, -0.5, atol=0.03)


def test_white_noise_and_gauss_markov_fit_of_long_record() -> None:
    # 100 hours at a 1 Hz output rate (the Gauss-Markov discretisation is exact at any
    # rate; the white noise density keeps its meaning).  Weighted least squares of the
    # Allan variance on N²/τ + σ² g(τ/T_c) with the spec's T_c recovers N and σ.
    cfg = dataclasses.replace(CFG, rate_hz=1.0)
    y, _ = _static(cfg, 100.0, seed=5)
    ms = cluster_sizes(len(y), 8)
    ms = ms[ms <= len(y) // 10]
    res = allan_deviation(y, 1.0, m=ms)
    for c in range(6):
        gyro = c < 3
        n0, s0 = (N_G, S_G) if gyro else (N_A, S_A)
        tc = cfg.gyro_gm_tau_s if gyro else cfg.acc_gm_tau_s
        a = np.stack([1.0 / res.tau_s, avar_gauss_markov(1.0, tc, res.tau_s)], axis=1)
        # relative σ of an overlapping Allan variance ≈ sqrt(τ / T)
        wts = 1.0 / ((a @ [n0 * n0, s0 * s0]) * np.sqrt(res.tau_s / len(y)))
        n2, s2 = np.linalg.lstsq(a * wts[:, None], res.avar[:, c] * wts, rcond=None)[0]
        assert np.sqrt(n2) / n0 == pytest.approx(1.0, abs=0.10), c
        assert np.sqrt(max(s2, 0.0)) / s0 == pytest.approx(1.0, abs=0.10), c


def test_white_noise_sigma_per_sample() -> None:
    only_noise = dataclasses.replace(CFG.error_free(), gyro_noise_dps_rthz=0.1,
                                     acc_noise_ug_rthz=150.0)
    y, _ = _static(only_noise, 0.5, seed=3)
    sd = (y - np.array([0, 0, 0, 0, 0, -9.81])).std(axis=0)
    np.testing.assert_allclose(sd[:3], 1.0 * DEG, rtol=0.02)  # 0.1 °/s/√Hz · √100 Hz
    np.testing.assert_allclose(sd[3:], 1.5e-3 * G0_MPS2, rtol=0.02)  # 150 µg · 10


def _sweep(m: int = 4000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ideal signals sweeping through ± the ranges on every axis."""
    s = np.linspace(-1.0, 1.0, m)
    t = T0 + np.arange(1, m + 1) / 100.0
    w = np.stack([400 * s, -350 * s, 310 * np.sin(7 * s)], axis=1) * DEG
    f = np.stack([2.0 * s, -1.6 * s, 9.0 * np.sin(5 * s)], axis=1) * G0_MPS2
    return t, w, f


def test_saturation_flags_exactly_where_the_signal_exceeds_the_range() -> None:
    t, w, f = _sweep()
    rng_g = 300 * DEG
    rng_a = np.array([1.5, 1.5, 8.0]) * G0_MPS2
    bits = np.array([1, 2, 4, 8, 16, 32])
    # error free: the ideal signal itself
    df, _ = apply_imu_errors(t, w, f, CFG.error_free(), np.random.default_rng(0))
    over = np.hstack([np.abs(w) > rng_g, np.abs(f) > rng_a])
    assert over.any(axis=0).all() and not over.all(axis=0).any()
    np.testing.assert_array_equal(df["sat_flags"].to_numpy(), (over * bits).sum(axis=1))
    out = df[IMU_GYRO + IMU_ACC].to_numpy()
    ideal = np.hstack([w, f])
    lim = np.concatenate([[rng_g] * 3, rng_a])
    np.testing.assert_array_equal(out[~over], ideal[~over])
    np.testing.assert_array_equal(np.abs(out[over]), np.broadcast_to(lim, out.shape)[over])
    # with deterministic errors on: the flags follow M ȳ + b, which the truth gives
    no_noise = dataclasses.replace(CFG, gyro_noise_dps_rthz=0.0, acc_noise_ug_rthz=0.0)
    df, st = apply_imu_errors(t, w, f, no_noise, np.random.default_rng(1))
    pre = np.hstack([w @ st.gyro_M.T + st.gyro_bias_rps, f @ st.acc_M.T + st.acc_bias_mps2])
    over = np.abs(pre) > lim
    np.testing.assert_array_equal(df["sat_flags"].to_numpy(), (over * bits).sum(axis=1))


def test_same_seed_same_output_and_terms_independent() -> None:
    t, w, f = _sweep(500)
    a = apply_imu_errors(t, w, f, CFG, np.random.default_rng(42))
    b = apply_imu_errors(t, w, f, CFG, np.random.default_rng(42))
    c = apply_imu_errors(t, w, f, CFG, np.random.default_rng(43))
    pd.testing.assert_frame_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1].gyro_bias_rps, b[1].gyro_bias_rps)
    assert not np.array_equal(a[0]["gyro_x_rps"], c[0]["gyro_x_rps"])
    # switching the white noise off leaves every other realisation unchanged
    quiet = dataclasses.replace(CFG, gyro_noise_dps_rthz=0.0, acc_noise_ug_rthz=0.0)
    d = apply_imu_errors(t, w, f, quiet, np.random.default_rng(42))
    np.testing.assert_array_equal(a[1].gyro_bias_rps, d[1].gyro_bias_rps)
    np.testing.assert_array_equal(a[1].acc_M, d[1].acc_M)


def test_scale_factor_and_misalignment_as_documented() -> None:
    t, w, f = _sweep(200)
    w, f = w * 0.5, f * 0.5  # inside the ranges
    only = dataclasses.replace(CFG.error_free(), gyro_scale_factor_pct=0.2,
                               acc_scale_factor_pct=0.2, gyro_misalignment_deg=0.1,
                               acc_misalignment_deg=0.1)
    df, st = apply_imu_errors(t, w, f, only, np.random.default_rng(7))
    np.testing.assert_allclose(df[IMU_GYRO].to_numpy(), w @ st.gyro_M.T, rtol=0, atol=1e-15)
    np.testing.assert_allclose(df[IMU_ACC].to_numpy(), f @ st.acc_M.T, rtol=0, atol=1e-13)
    for M, s, gam in ((st.gyro_M, st.gyro_scale_factor, st.gyro_misalignment_rad),
                      (st.acc_M, st.acc_scale_factor, st.acc_misalignment_rad)):
        assert np.all(np.diag(gam) == 0.0)
        u = np.eye(3) + gam
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        np.testing.assert_allclose(M, (1.0 + s)[:, None] * u, rtol=0, atol=1e-16)
        off = ~np.eye(3, dtype=bool)  # small angles: U = I + Γ + O(Γ²)
        np.testing.assert_allclose((M / (1.0 + s)[:, None])[off], gam[off], atol=1e-7)
    # statistics over many runs: 1σ of s and Γ as configured
    s_all, g_all, on_all = [], [], []
    for seed in range(300):
        _, st = apply_imu_errors(t[:2], w[:2], f[:2], CFG, np.random.default_rng(seed))
        s_all.append(np.concatenate([st.gyro_scale_factor, st.acc_scale_factor]))
        off = ~np.eye(3, dtype=bool)
        g_all.append(np.concatenate([st.gyro_misalignment_rad[off],
                                     st.acc_misalignment_rad[off]]))
        on_all.append(np.concatenate([st.gyro_bias_turn_on_rps / (0.2 * DEG),
                                      st.acc_bias_turn_on_mps2 / (20e-3 * G0_MPS2)]))
    assert np.std(s_all) == pytest.approx(0.002, rel=0.1)
    assert np.std(g_all) == pytest.approx(0.1 * DEG, rel=0.1)
    assert np.std(on_all) == pytest.approx(1.0, rel=0.1)


def test_temperature_and_its_bias() -> None:
    m = 100 * 800
    t = T0 + np.arange(1, m + 1) / 100.0
    w = np.zeros((m, 3))
    f = np.tile([0.0, 0.0, -9.81], (m, 1))
    _, st = apply_imu_errors(t, w, f, CFG, np.random.default_rng(2))
    temp = st.temp_degc                                   # the true board temperature
    assert temp[0] == pytest.approx(15.0, abs=0.01)
    k600 = 600 * 100 - 1
    assert temp[k600] == pytest.approx(35.0 - 20.0 * np.exp(-1.0), abs=1e-9)
    assert np.all(np.diff(temp) > 0.0)
    np.testing.assert_allclose(temperature_degc(600.0, CFG), temp[k600])
    np.testing.assert_allclose(np.abs(st.gyro_temp_coeff_rps_per_degc), 0.01 * DEG)
    np.testing.assert_allclose(np.abs(st.acc_temp_coeff_mps2_per_degc), 0.2e-3 * G0_MPS2)
    # bias change over the flight of the datasheet size: k_T · ΔT
    dT = temp[-1] - 15.0
    np.testing.assert_allclose(np.abs(st.gyro_bias_temp_rps[-1]), 0.01 * DEG * dT, rtol=1e-3)
    np.testing.assert_allclose(
        st.gyro_bias_rps,
        st.gyro_bias_turn_on_rps + st.gyro_bias_gm_rps + st.gyro_bias_temp_rps, atol=1e-18)
    normal = dataclasses.replace(CFG, temp_coeff_model="normal")
    _, st_n = apply_imu_errors(t[:2], w[:2], f[:2], normal, np.random.default_rng(2))
    assert not np.allclose(np.abs(st_n.gyro_temp_coeff_rps_per_degc), 0.01 * DEG)
    assert set(st.to_table().columns) >= {"t_gps_s", "temp_degc", "bg_x_rps", "ba_z_mps2"}
    assert len(st.constants()["gyro_M"]) == 3


def _poly_traj(rate: float = 1000.0, n: int = 1001) -> Trajectory:
    t = np.arange(n) / rate
    tt = t[:, None]
    w = 0.1 + 0.3 * tt - 0.7 * tt**2 + 0.9 * tt**3 + np.array([0.0, 0.1, 0.2])
    f = -9.8 + 2.0 * tt**3 - tt**2 + np.array([0.0, 0.5, 1.0])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    z = np.zeros(n)
    return Trajectory(T0 + t, z + 0.9, z, z, np.zeros((n, 3)), q, w, f, z.astype(np.int8))


def test_ideal_imu_is_the_exact_interval_mean() -> None:
    tr = _poly_traj()
    t, w, f = ideal_imu(tr, 100.0)
    assert len(t) == 100
    b = (np.arange(1, 101) / 100.0)[:, None]  # interval ends, exact
    a = b - 0.01

    def mean(c0: float, c1: float, c2: float, c3: float) -> np.ndarray:
        def prim(x: np.ndarray) -> np.ndarray:
            return c0 * x + c1 * x**2 / 2 + c2 * x**3 / 3 + c3 * x**4 / 4

        return (prim(b) - prim(a)) / 0.01

    off_w, off_f = np.array([0.0, 0.1, 0.2]), np.array([0.0, 0.5, 1.0])
    np.testing.assert_allclose(w, mean(0.1, 0.3, -0.7, 0.9) + off_w, atol=1e-12)
    np.testing.assert_allclose(f, mean(-9.8, 0.0, -1.0, 2.0) + off_f, atol=1e-12)
    np.testing.assert_allclose(t - T0, np.arange(1, 101) / 100.0, atol=1e-6)


def test_simulate_imu_error_free_gives_the_ideal_samples() -> None:
    tr = _poly_traj()
    df, st = simulate_imu(tr, CFG.error_free(), np.random.default_rng(0))
    _, w, f = ideal_imu(tr, 100.0)
    assert list(df.columns) == IMU.names
    np.testing.assert_array_equal(df[IMU_GYRO].to_numpy(), w)
    np.testing.assert_array_equal(df[IMU_ACC].to_numpy(), f)
    assert (df["sat_flags"] == 0).all()
    assert np.all(st.gyro_bias_rps == 0.0)


@pytest.mark.parametrize("rate", [300.0, 200.0])
def test_rates_that_do_not_fit_raise(rate: float) -> None:
    with pytest.raises(ConfigError):
        ideal_imu(_poly_traj(), rate)


def test_invalid_config_raises() -> None:
    t, w, f = _sweep(10)
    bad = dataclasses.replace(CFG, temp_coeff_model="linear")
    with pytest.raises(ConfigError):
        apply_imu_errors(t, w, f, bad, np.random.default_rng(0))


def test_temperature_sensor_noise_and_resolution() -> None:
    """The logged temperature is the true one plus 0.1 °C white noise, read with a
    0.0625 °C resolution: readings are whole LSBs, and reading − truth has the variance
    of the noise plus the quantisation's, σ² + q²/12 (the noise spans many LSBs), mean 0,
    and no correlation between neighbouring samples."""
    m = 100 * 300
    t = T0 + np.arange(1, m + 1) / 100.0
    w = np.zeros((m, 3))
    f = np.tile([0.0, 0.0, -9.81], (m, 1))
    assert (CFG.temp_noise_degc, CFG.temp_resolution_degc) == (0.1, 0.0625)
    df, st = apply_imu_errors(t, w, f, CFG, np.random.default_rng(5))
    reading = df["temp_degc"].to_numpy()
    lsb = reading / 0.0625
    np.testing.assert_array_equal(lsb, np.round(lsb))
    e = reading - st.temp_degc
    sigma = np.sqrt(0.1**2 + 0.0625**2 / 12.0)
    assert e.std() == pytest.approx(sigma, rel=0.03)
    assert abs(e.mean()) < 4.0 * sigma / np.sqrt(m)
    assert abs(np.corrcoef(e[1:], e[:-1])[0, 1]) < 4.0 / np.sqrt(m)
    # the noise is drawn last: the IMU errors do not depend on the temperature sensor
    quiet = dataclasses.replace(CFG, temp_noise_degc=0.0, temp_resolution_degc=0.0)
    df0, _ = apply_imu_errors(t, w, f, quiet, np.random.default_rng(5))
    np.testing.assert_array_equal(df0["gyro_x_rps"], df["gyro_x_rps"])
    np.testing.assert_array_equal(df0["temp_degc"], st.temp_degc)


def test_sensing_frame_is_the_rotation_factor_of_the_sensitivity_matrix() -> None:
    """M = diag(1 + s) C (scale factors on a rotated triad) realises exactly C; a
    symmetric M (scale and non-orthogonality only) realises the case; to first order
    the frame is I + (Γ − Γᵀ)/2 of the misalignment angles Γ."""
    from mavpost.geo.rotations import C_from_euler
    from mavpost.sim.imu_model import sensing_frame

    C = np.asarray(C_from_euler(0.01, -0.02, 0.03))
    D = np.diag([1.003, 0.998, 1.001])
    S = np.array([[1.002, 0.001, -0.002], [0.001, 0.997, 0.0005], [-0.002, 0.0005, 1.0]])
    np.testing.assert_allclose(sensing_frame(S), np.eye(3), atol=1e-15)
    # D C: the triad reads C y, each axis scaled -> its frame is C
    np.testing.assert_allclose(sensing_frame(D @ C), C, atol=1e-14)
    g = np.array([[0.0, 5e-4, -7e-4], [2e-3, 0.0, -9e-4], [-1.5e-3, 2.8e-3, 0.0]])
    U = np.eye(3) + g
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    np.testing.assert_allclose(sensing_frame(U), np.eye(3) + (g - g.T) / 2, atol=2e-5)
