"""MEMS IMU error model (ADXRS300/ADXL203 class, spec defaults) and IMU sampling.

Sampling.  A mavpost IMU sample is the *mean rate over the sample interval ending at
``t_gps_s``* (increment / Δt, see :data:`mavpost.log.IMU`).  :func:`ideal_imu` forms it
from the truth trajectory exactly: the composite Simpson average of the instantaneous
ω_ib^b and f_ib^b over each interval (truth rate an even multiple of the IMU rate).
The first sample covers (t0, t0 + Δt] where t0 is the first truth sample.

Error model, per sensor triad (gyro ω, accelerometer f), applied to the mean values:

    ỹ = clip( M ȳ + b(t) + w ),   M = diag(1 + s) · U,
    b(t) = b_on + b_gm(t) + k_T (T̄(t) − T_start)

* ``s`` (3,) scale-factor errors, N(0, σ_s²) each.
* ``U`` (3, 3) axis misalignment: row i is the unit sensitive axis of sensor i, body
  axis e_i tilted by the off-diagonal small angles Γ_ij ~ N(0, σ_m²), normalised
  (``U_i = (e_i + Γ_i) / |e_i + Γ_i|`` with Γ_ii = 0) — a non-orthogonal frame.
* ``b_on`` (3,) turn-on bias, N(0, σ_on²), constant for the run.
* ``b_gm`` first-order Gauss-Markov in-run bias; the spec figure is its *steady-state*
  σ: b_k = φ b_{k−1} + σ √(1 − φ²) η_k with φ = exp(−Δt/τ), started in steady state
  (b_0 ~ N(0, σ²)).  Exact discretisation, so it holds at any output rate.
* ``k_T`` (3,) temperature coefficient of bias: the spec figure with a random sign per
  axis (``temp_coeff_model="random_sign"``, default: the drift over the flight is of the
  datasheet size) or N(0, figure²) (``"normal"``).  Temperature T(t) = T_end +
  (T_start − T_end) exp(−(t − t_on)/τ_T) from power-on t_on (the first truth sample);
  T̄ is its exact mean over the sample interval; ``temp_degc`` logs T at t_gps_s as a
  digital sensor reads it: with white noise ``temp_noise_degc`` (drawn last, so the
  other errors do not depend on it), rounded to ``temp_resolution_degc``.
* ``w`` white noise; for mean-rate samples at rate f_s its σ is N·√f_s (N the density).
* Saturation: each output component is clipped to ± its range and its sat_flags bit set
  (1, 2, 4 gyro x, y, z; 8, 16, 32 acc x, y, z) exactly where |M ȳ + b + w| > range.

Random draws are made in a fixed order and always in full (a disabled term is drawn
and multiplied by zero), so enabling or disabling one term never changes the others,
and the same generator state gives identical output.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy.signal import lfilter

from mavpost.errors import ConfigError
from mavpost.log import IMU
from mavpost.sim.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]

G0_MPS2 = 9.80665
"""Standard gravity, the unit of accelerometer datasheet figures (g, mg, µg)."""
_DEG = np.pi / 180.0


@dataclass(frozen=True)
class ImuErrorConfig:
    """IMU sampling and error figures (1σ unless stated), datasheet units; spec defaults."""

    rate_hz: float = 100.0
    gyro_noise_dps_rthz: float = 0.1
    acc_noise_ug_rthz: float = 150.0
    gyro_bias_dps: float = 0.2
    acc_bias_mg: float = 20.0
    gyro_gm_sigma_dps: float = 0.01
    """Steady-state σ of the gyro in-run (Gauss-Markov) bias."""
    gyro_gm_tau_s: float = 100.0
    acc_gm_sigma_mg: float = 0.5
    """Steady-state σ of the accelerometer in-run (Gauss-Markov) bias."""
    acc_gm_tau_s: float = 300.0
    gyro_temp_coeff_dps_per_degc: float = 0.01
    acc_temp_coeff_mg_per_degc: float = 0.2
    temp_coeff_model: str = "random_sign"
    """``"random_sign"``: ±figure per axis; ``"normal"``: N(0, figure²) per axis."""
    gyro_scale_factor_pct: float = 0.2
    acc_scale_factor_pct: float = 0.2
    gyro_misalignment_deg: float = 0.1
    acc_misalignment_deg: float = 0.1
    gyro_range_dps: float = 300.0
    acc_range_g: tuple[float, float, float] = (1.5, 1.5, 8.0)
    temp_start_degc: float = 15.0
    temp_end_degc: float = 35.0
    temp_tau_s: float = 600.0
    temp_noise_degc: float = 0.1
    """White noise of the digital temperature sensor, 1σ."""
    temp_resolution_degc: float = 0.0625
    """Resolution (LSB) of the digital temperature sensor; 0: not quantised."""

    def error_free(self) -> ImuErrorConfig:
        """The same sampling and ranges with every error figure zero (ideal IMU)."""
        zero: dict[str, Any] = {f.name: 0.0 for f in dataclasses.fields(self)
                if f.name.startswith(("gyro_", "acc_")) and not f.name.endswith(
                    ("_range_dps", "_range_g", "_tau_s"))}
        return dataclasses.replace(self, **zero)

    def validate(self) -> None:
        """Raise :class:`ConfigError` for impossible values."""
        if self.rate_hz <= 0:
            raise ConfigError(f"IMU rate_hz must be positive, got {self.rate_hz}")
        for name in ("gyro_gm_tau_s", "acc_gm_tau_s", "temp_tau_s"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"IMU {name} must be positive")
        for name in ("temp_noise_degc", "temp_resolution_degc"):
            if getattr(self, name) < 0:
                raise ConfigError(f"IMU {name} must be >= 0")
        if self.temp_coeff_model not in ("random_sign", "normal"):
            raise ConfigError(f"temp_coeff_model must be 'random_sign' or 'normal', "
                              f"got {self.temp_coeff_model!r}")
        if self.gyro_range_dps <= 0 or min(self.acc_range_g) <= 0:
            raise ConfigError("IMU ranges must be positive")


@dataclass(frozen=True, eq=False)
class ImuErrorStates:
    """Truth of the IMU errors of one run (for the truth file; no processing reads it).

    Per-sample arrays are (M,) or (M, 3) at the IMU sample times; biases are the means
    over each sample interval, in the body axes of the measurement (rad/s, m/s²).
    """

    t_gps_s: FloatArray
    temp_degc: FloatArray
    gyro_bias_rps: FloatArray
    acc_bias_mps2: FloatArray
    gyro_bias_turn_on_rps: FloatArray
    acc_bias_turn_on_mps2: FloatArray
    gyro_bias_gm_rps: FloatArray
    acc_bias_gm_mps2: FloatArray
    gyro_bias_temp_rps: FloatArray
    acc_bias_temp_mps2: FloatArray
    gyro_temp_coeff_rps_per_degc: FloatArray
    acc_temp_coeff_mps2_per_degc: FloatArray
    gyro_scale_factor: FloatArray
    """(3,) scale-factor errors s (fraction, 0.002 = 0.2 %)."""
    acc_scale_factor: FloatArray
    gyro_misalignment_rad: FloatArray
    """(3, 3) off-diagonal misalignment angles Γ (zero diagonal)."""
    acc_misalignment_rad: FloatArray
    gyro_M: FloatArray
    """(3, 3) full sensitivity matrix M = diag(1 + s) U."""
    acc_M: FloatArray
    temp_ref_degc: float

    def to_table(self) -> pd.DataFrame:
        """Time series as a table: t_gps_s, temp_degc, bg_{x,y,z}_rps, ba_{x,y,z}_mps2
        (totals) and the Gauss-Markov and temperature parts."""
        cols: dict[str, Any] = {"t_gps_s": self.t_gps_s, "temp_degc": self.temp_degc}
        for pre, arr, unit in (("bg", self.gyro_bias_rps, "rps"),
                               ("ba", self.acc_bias_mps2, "mps2"),
                               ("bg_gm", self.gyro_bias_gm_rps, "rps"),
                               ("ba_gm", self.acc_bias_gm_mps2, "mps2"),
                               ("bg_temp", self.gyro_bias_temp_rps, "rps"),
                               ("ba_temp", self.acc_bias_temp_mps2, "mps2")):
            for k, ax in enumerate("xyz"):
                cols[f"{pre}_{ax}_{unit}"] = arr[:, k]
        return pd.DataFrame(cols)

    def constants(self) -> dict[str, Any]:
        """The run-constant error parameters as plain lists (JSON/TOML friendly)."""
        out: dict[str, Any] = {"temp_ref_degc": self.temp_ref_degc}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray) and v.shape in ((3,), (3, 3)):
                out[f.name] = v.tolist()
        return out


def ideal_imu(traj: Trajectory, rate_hz: float = 100.0
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Error-free IMU samples: the exact mean of ω_ib^b and f_ib^b over each interval.

    Args:
        traj: truth trajectory; its rate must be an even integer multiple of ``rate_hz``.
        rate_hz: IMU sample rate.
    Returns:
        t_gps_s (M,) interval end times; omega_ib_b (M, 3) rad/s; f_ib_b (M, 3) m/s².
    Raises:
        ConfigError: the rates do not fit.
    """
    ratio_f = traj.rate_hz / rate_hz
    r = round(ratio_f)
    if abs(ratio_f - r) > 1e-6 * r or r < 2 or r % 2:
        raise ConfigError(f"truth rate {traj.rate_hz:g} Hz must be an even multiple of "
                          f"the IMU rate {rate_hz:g} Hz")
    m = (len(traj) - 1) // r

    def simpson_mean(y: FloatArray) -> FloatArray:
        a = y[: m * r].reshape(m, r, 3)
        end = y[r: m * r + 1: r]
        return (a[:, 0] + end + 4.0 * a[:, 1::2].sum(axis=1)
                + 2.0 * a[:, 2::2].sum(axis=1)) / (3.0 * r)

    t = traj.t_gps_s[r: m * r + 1: r]
    return t.copy(), simpson_mean(traj.omega_ib_b), simpson_mean(traj.f_ib_b)


def sensing_frame(M: npt.ArrayLike) -> FloatArray:
    """The orthonormal frame s a triad with sensitivity matrix ``M`` (3, 3) realises, as
    ``C_sb`` (body/case → sensing frame): the rotation factor of the polar decomposition
    ``M = C_sb P`` (P symmetric positive definite: scale factors and non-orthogonality).

    A triad reads ``ỹ = M y_b = C_sb (P y_b)``: the components of the vector in the
    frame s, distorted by P.  The rotation part C_sb cannot be observed from the triad's
    own data; a navigation solution whose attitude is integrated from the gyros realises
    the gyro triad's s (``C_ns = C_nb C_sbᵀ``), so a reference mounted with ``C_br`` is
    seen at ``C_sr = C_sb C_br``.  To first order C_sb is ``I + (Γ − Γᵀ)/2`` with Γ the
    off-diagonal misalignment angles.  For checking against the truth only.
    """
    U, _, Vt = np.linalg.svd(np.asarray(M, dtype=np.float64))
    C = U @ Vt
    if np.linalg.det(C) < 0:
        raise ValueError("a sensitivity matrix with a negative determinant has no sensing frame")
    return np.asarray(C, dtype=np.float64)


def _misalignment_matrix(gamma: FloatArray) -> FloatArray:
    """U with rows (e_i + Γ_i)/|e_i + Γ_i|; Γ (3, 3) with zero diagonal."""
    u = np.eye(3) + gamma
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _gauss_markov(eta: FloatArray, sigma: float, tau_s: float, dt_s: float) -> FloatArray:
    """Stationary first-order Gauss-Markov series from standard normals eta (M, 3)."""
    phi = np.exp(-dt_s / tau_s)
    e = sigma * np.sqrt(1.0 - phi * phi) * eta
    e[0] = sigma * eta[0]
    return lfilter([1.0], [1.0, -phi], e, axis=0)


def temperature_degc(t_since_power_on_s: npt.ArrayLike, cfg: ImuErrorConfig) -> FloatArray:
    """Board temperature T(t) = T_end + (T_start − T_end) exp(−t/τ_T), °C."""
    t = np.asarray(t_since_power_on_s, dtype=np.float64)
    return cfg.temp_end_degc + (cfg.temp_start_degc - cfg.temp_end_degc) * np.exp(
        -np.maximum(t, 0.0) / cfg.temp_tau_s)


def temperature_reading_degc(temp_degc: FloatArray, z: FloatArray,
                             cfg: ImuErrorConfig) -> FloatArray:
    """What the digital sensor logs: T + N(0, σ²) (σ = ``temp_noise_degc``, from the
    standard normals ``z``), rounded to its resolution ``temp_resolution_degc``."""
    reading = temp_degc + cfg.temp_noise_degc * z
    res = cfg.temp_resolution_degc
    return np.round(reading / res) * res if res > 0 else reading


def _temperature_mean(t_end: FloatArray, dt: float, cfg: ImuErrorConfig) -> FloatArray:
    """Exact mean of T over (t_end − dt, t_end] (times since power-on, ≥ dt)."""
    tau = cfg.temp_tau_s
    d = cfg.temp_start_degc - cfg.temp_end_degc
    return cfg.temp_end_degc + d * tau / dt * (np.exp(-(t_end - dt) / tau)
                                               - np.exp(-t_end / tau))


def apply_imu_errors(t_gps_s: FloatArray, omega_ib_b: FloatArray, f_ib_b: FloatArray,
                     cfg: ImuErrorConfig, rng: np.random.Generator,
                     power_on_gps_s: float | None = None
                     ) -> tuple[pd.DataFrame, ImuErrorStates]:
    """Apply the error model to ideal mean-rate samples.

    Args:
        t_gps_s: (M,) sample (interval end) times, uniform at ``cfg.rate_hz``.
        omega_ib_b: (M, 3) ideal mean angular rate, rad/s, body frame.
        f_ib_b: (M, 3) ideal mean specific force, m/s², body frame.
        cfg: error figures.
        rng: the random generator (consumed in a fixed order).
        power_on_gps_s: start of the temperature warm-up; default the start of the
            first sample interval, t_gps_s[0] − 1/rate.
    Returns:
        The IMU table (:data:`mavpost.log.IMU` columns, with temp_degc and sat_flags)
        and the truth :class:`ImuErrorStates`.
    """
    cfg.validate()
    t = np.asarray(t_gps_s, dtype=np.float64)
    w = np.asarray(omega_ib_b, dtype=np.float64)
    f = np.asarray(f_ib_b, dtype=np.float64)
    m = len(t)
    if w.shape != (m, 3) or f.shape != (m, 3):
        raise ValueError(f"omega_ib_b and f_ib_b must be ({m}, 3), got {w.shape}, {f.shape}")
    dt = 1.0 / cfg.rate_hz
    t_on = t[0] - dt if power_on_gps_s is None else float(power_on_gps_s)
    mg = 1e-3 * G0_MPS2

    # Fixed draw order (see the module docstring).
    z_on = rng.standard_normal((2, 3))
    z_sf = rng.standard_normal((2, 3))
    z_mis = rng.standard_normal((2, 3, 3))
    z_tc = rng.standard_normal((2, 3))
    z_gm_g = rng.standard_normal((m, 3))
    z_gm_a = rng.standard_normal((m, 3))
    z_w_g = rng.standard_normal((m, 3))
    z_w_a = rng.standard_normal((m, 3))
    z_temp = rng.standard_normal(m)

    off = 1.0 - np.eye(3)
    b_on_g = cfg.gyro_bias_dps * _DEG * z_on[0]
    b_on_a = cfg.acc_bias_mg * mg * z_on[1]
    sf_g = cfg.gyro_scale_factor_pct * 1e-2 * z_sf[0]
    sf_a = cfg.acc_scale_factor_pct * 1e-2 * z_sf[1]
    mis_g = cfg.gyro_misalignment_deg * _DEG * z_mis[0] * off
    mis_a = cfg.acc_misalignment_deg * _DEG * z_mis[1] * off
    M_g = (1.0 + sf_g)[:, None] * _misalignment_matrix(mis_g)
    M_a = (1.0 + sf_a)[:, None] * _misalignment_matrix(mis_a)
    tc_shape = np.sign(z_tc) if cfg.temp_coeff_model == "random_sign" else z_tc
    tc_g = cfg.gyro_temp_coeff_dps_per_degc * _DEG * tc_shape[0]
    tc_a = cfg.acc_temp_coeff_mg_per_degc * mg * tc_shape[1]

    gm_g = _gauss_markov(z_gm_g, cfg.gyro_gm_sigma_dps * _DEG, cfg.gyro_gm_tau_s, dt)
    gm_a = _gauss_markov(z_gm_a, cfg.acc_gm_sigma_mg * mg, cfg.acc_gm_tau_s, dt)
    t_rel = t - t_on
    temp_mean = _temperature_mean(t_rel, dt, cfg) - cfg.temp_start_degc
    temp_b_g = temp_mean[:, None] * tc_g
    temp_b_a = temp_mean[:, None] * tc_a
    bias_g = b_on_g + gm_g + temp_b_g
    bias_a = b_on_a + gm_a + temp_b_a
    sig_w_g = cfg.gyro_noise_dps_rthz * _DEG * np.sqrt(cfg.rate_hz)
    sig_w_a = cfg.acc_noise_ug_rthz * 1e-6 * G0_MPS2 * np.sqrt(cfg.rate_hz)

    yg = w @ M_g.T + bias_g + sig_w_g * z_w_g
    ya = f @ M_a.T + bias_a + sig_w_a * z_w_a
    rg = np.full(3, cfg.gyro_range_dps * _DEG)
    ra = np.asarray(cfg.acc_range_g, dtype=np.float64) * G0_MPS2
    sat_g = np.abs(yg) > rg
    sat_a = np.abs(ya) > ra
    yg = np.clip(yg, -rg, rg)
    ya = np.clip(ya, -ra, ra)
    bits = np.array([1, 2, 4], dtype=np.uint8)
    flags = (sat_g * bits).sum(axis=1) + (sat_a * (bits * 8)).sum(axis=1)

    table = IMU.make({
        "t_gps_s": t,
        "gyro_x_rps": yg[:, 0], "gyro_y_rps": yg[:, 1], "gyro_z_rps": yg[:, 2],
        "acc_x_mps2": ya[:, 0], "acc_y_mps2": ya[:, 1], "acc_z_mps2": ya[:, 2],
        "temp_degc": temperature_reading_degc(temperature_degc(t_rel, cfg), z_temp, cfg),
        "sat_flags": flags.astype(np.uint8),
    })
    states = ImuErrorStates(
        t_gps_s=t.copy(), temp_degc=temperature_degc(t_rel, cfg),
        gyro_bias_rps=bias_g, acc_bias_mps2=bias_a,
        gyro_bias_turn_on_rps=b_on_g, acc_bias_turn_on_mps2=b_on_a,
        gyro_bias_gm_rps=gm_g, acc_bias_gm_mps2=gm_a,
        gyro_bias_temp_rps=temp_b_g, acc_bias_temp_mps2=temp_b_a,
        gyro_temp_coeff_rps_per_degc=tc_g, acc_temp_coeff_mps2_per_degc=tc_a,
        gyro_scale_factor=sf_g, acc_scale_factor=sf_a,
        gyro_misalignment_rad=mis_g, acc_misalignment_rad=mis_a,
        gyro_M=M_g, acc_M=M_a, temp_ref_degc=cfg.temp_start_degc,
    )
    return table, states


def simulate_imu(traj: Trajectory, cfg: ImuErrorConfig | None,
                 rng: np.random.Generator) -> tuple[pd.DataFrame, ImuErrorStates]:
    """Sample the trajectory with the IMU and apply the error model.

    Args:
        traj: truth trajectory (rate an even multiple of ``cfg.rate_hz``).
        cfg: error figures (None: the spec defaults).
        rng: random generator, e.g. ``numpy.random.default_rng(seed)``.
    Returns:
        (IMU table per :data:`mavpost.log.IMU`, truth :class:`ImuErrorStates`); power-on
        (start of the temperature warm-up) is the first truth sample.
    """
    cfg = cfg or ImuErrorConfig()
    t, w, f = ideal_imu(traj, cfg.rate_hz)
    return apply_imu_errors(t, w, f, cfg, rng, power_on_gps_s=float(traj.t_gps_s[0]))
