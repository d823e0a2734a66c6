"""Configuration of the factor-graph smoother and its noise figures from a datasheet.

Every covariance of the graph comes from the sensors' datasheet figures, read from the
log's ``Metadata.sensor_specs`` (keys below) or given by the user; never from a
simulation's truth or its environment figures (multipath, ionosphere scale, ...).

IMU (continuous-time densities, as gtsam's preintegration wants them):

* gyro white noise ``imu.gyro_noise_dps_rthz`` → (σ_g)² in (rad/s)²/Hz;
* accelerometer white noise ``imu.acc_noise_ug_rthz`` → (σ_a)² in (m/s²)²/Hz;
* bias random walk: the in-run instability (first-order Gauss-Markov σ, τ:
  ``imu.gyro_gm_sigma_dps``/``imu.gyro_gm_tau_s``, ``imu.acc_gm_sigma_mg``/
  ``imu.acc_gm_tau_s``) as its random-walk equivalent 2σ²/τ, plus the
  temperature-driven bias change the datasheet's temperature coefficient
  (``imu.gyro_temp_coeff_dps_per_degc``, ``imu.acc_temp_coeff_mg_per_degc``) allows
  over the logged temperature span ΔT of the flight, spread as a random walk over its
  duration T: (k ΔT)² / T.  A random walk of that density makes a ramp of the full
  size k·ΔT a 1σ excursion, so the temperature drift of an uncalibrated MEMS IMU is
  followed without extra drift states (see the package docstring for the measurement
  that supports this choice);
* scale factor and axis misalignment (``imu.gyro_scale_factor_pct``,
  ``imu.gyro_misalignment_deg``, ``imu.acc_scale_factor_pct``,
  ``imu.acc_misalignment_deg``): an error δω = E ω (E = S + M), constant for the
  flight.  It acts as a bias that changes whenever the rate (specific force) changes,
  from one epoch interval to the next by E Δω̄; the graph holds the 18 elements of E_g
  and E_a as one variable with the datasheet's 1σ as prior and puts E Δx̄ into the bias
  process (:class:`~mavpost.fusion.smoother.graph.BiasWalk`), so the same error returns
  with the same rate.  In a 60° turn (40 °/s, 2 g) the 0.2 % / 0.1° of the sample
  flight's datasheet are 0.08 °/s and 6 mg, eight and twelve times its in-run bias
  instability;
* turn-on bias ``imu.gyro_bias_dps``, ``imu.acc_bias_mg``: 1σ of the bias prior.

GNSS: the σ of the pseudoranges and carrier phases come from the forward filter's GNSS
measurement model (``FilterConfig.gnss``: the datasheet's white noise at zenith, the
broadcast orbit/clock error and the residual ionosphere/troposphere fractions), one
configuration for the filter and the smoother.  Receiver clock oscillator:
``clock.h0``, ``clock.h_minus2`` (Allan parameters, s²/s and s²/s³) and frequency
offset bound ``clock.freq_offset_max``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from mavpost.errors import ConfigError

G0_MPS2 = 9.80665
"""Standard gravity, for datasheet figures in g (mg, µg)."""

DEFAULT_SPECS: dict[str, float] = {
    "imu.gyro_noise_dps_rthz": 0.1,
    "imu.acc_noise_ug_rthz": 150.0,
    "imu.gyro_gm_sigma_dps": 0.01,
    "imu.gyro_gm_tau_s": 100.0,
    "imu.acc_gm_sigma_mg": 0.5,
    "imu.acc_gm_tau_s": 300.0,
    "imu.gyro_bias_dps": 0.2,
    "imu.acc_bias_mg": 20.0,
    "imu.gyro_temp_coeff_dps_per_degc": 0.0,
    "imu.acc_temp_coeff_mg_per_degc": 0.0,
    "imu.gyro_scale_factor_pct": 0.0,
    "imu.acc_scale_factor_pct": 0.0,
    "imu.gyro_misalignment_deg": 0.0,
    "imu.acc_misalignment_deg": 0.0,
    "clock.h0": 2e-19,
    "clock.h_minus2": 2e-20,
    "clock.freq_offset_max": 1e-7,
}
"""Figures of a generic MEMS IMU and TCXO, used for a key the log lacks
(a figure the datasheet does not give is 0 for the temperature coefficients, scale
factors and misalignments)."""


@dataclass(frozen=True)
class NoiseFigures:
    """The graph's noise densities, SI units (see the module docstring).

    Attributes:
        gyro_psd: gyro white noise density², (rad/s)²/Hz.
        acc_psd: accelerometer white noise density², (m/s²)²/Hz.
        gyro_bias_rw_psd: gyro bias random-walk density, (rad/s)²/s.
        acc_bias_rw_psd: accelerometer bias random-walk density, (m/s²)²/s.
        gyro_bias_sigma_rps: 1σ of the gyro bias prior, rad/s.
        acc_bias_sigma_mps2: 1σ of the accelerometer bias prior, m/s².
        clock_sf: clock phase noise density c²·h0/2, m²/s.
        clock_sg: clock frequency noise density c²·2π²·h₋₂, m²/s³.
        clock_drift_sigma_mps: 1σ of the clock drift prior, m/s.
        gyro_scale_factor, acc_scale_factor: 1σ scale-factor errors (fractions).
        gyro_misalignment_rad, acc_misalignment_rad: 1σ axis misalignments, rad.
        specs: the datasheet figures used (key → value), echoed into the solution.
    """

    gyro_psd: float
    acc_psd: float
    gyro_bias_rw_psd: float
    acc_bias_rw_psd: float
    gyro_bias_sigma_rps: float
    acc_bias_sigma_mps2: float
    clock_sf: float
    clock_sg: float
    clock_drift_sigma_mps: float
    gyro_scale_factor: float = 0.0
    acc_scale_factor: float = 0.0
    gyro_misalignment_rad: float = 0.0
    acc_misalignment_rad: float = 0.0
    specs: Mapping[str, float] = field(default_factory=dict)


def noise_figures(sensor_specs: Mapping[str, float], temp_span_degc: float = 0.0,
                  duration_s: float = 0.0, overrides: Mapping[str, float] | None = None
                  ) -> NoiseFigures:
    """Noise densities from datasheet figures.

    Args:
        sensor_specs: the log's ``Metadata.sensor_specs`` (missing keys: :data:`DEFAULT_SPECS`).
        temp_span_degc: logged IMU temperature span of the flight, °C (0: none logged).
        duration_s: duration of the flight, s (for the temperature random walk).
        overrides: figures given by the user, by the same keys (win over the log's).
    Raises:
        ConfigError: an unknown key in ``overrides``, or a figure that is negative or
            not finite.
    """
    specs = dict(DEFAULT_SPECS)
    for k, v in sensor_specs.items():
        if k in DEFAULT_SPECS and v is not None and math.isfinite(float(v)):
            specs[k] = float(v)
    for k, v in (overrides or {}).items():
        if k not in DEFAULT_SPECS:
            raise ConfigError(f"smoother noise figure {k!r} is unknown; known figures: "
                              f"{', '.join(sorted(DEFAULT_SPECS))}")
        specs[k] = float(v)
    bad = [k for k, v in specs.items() if not (math.isfinite(v) and v >= 0.0)]
    if bad:
        raise ConfigError(f"smoother noise figures {bad} must be finite and ≥ 0")
    d2r = math.pi / 180.0
    mg = 1e-3 * G0_MPS2
    t_span = max(duration_s, 1.0)
    temp_g = (specs["imu.gyro_temp_coeff_dps_per_degc"] * d2r * temp_span_degc) ** 2 / t_span
    temp_a = (specs["imu.acc_temp_coeff_mg_per_degc"] * mg * temp_span_degc) ** 2 / t_span
    gm_g = 2.0 * (specs["imu.gyro_gm_sigma_dps"] * d2r) ** 2 / max(specs["imu.gyro_gm_tau_s"], 1e-3)
    gm_a = 2.0 * (specs["imu.acc_gm_sigma_mg"] * mg) ** 2 / max(specs["imu.acc_gm_tau_s"], 1e-3)
    c = 299792458.0
    return NoiseFigures(
        gyro_psd=(specs["imu.gyro_noise_dps_rthz"] * d2r) ** 2,
        acc_psd=(specs["imu.acc_noise_ug_rthz"] * 1e-6 * G0_MPS2) ** 2,
        gyro_bias_rw_psd=gm_g + temp_g,
        acc_bias_rw_psd=gm_a + temp_a,
        gyro_bias_sigma_rps=specs["imu.gyro_bias_dps"] * d2r,
        acc_bias_sigma_mps2=specs["imu.acc_bias_mg"] * mg,
        clock_sf=c * c * specs["clock.h0"] / 2.0,
        clock_sg=c * c * 2.0 * math.pi**2 * specs["clock.h_minus2"],
        clock_drift_sigma_mps=c * specs["clock.freq_offset_max"],
        gyro_scale_factor=specs["imu.gyro_scale_factor_pct"] / 100.0,
        acc_scale_factor=specs["imu.acc_scale_factor_pct"] / 100.0,
        gyro_misalignment_rad=specs["imu.gyro_misalignment_deg"] * d2r,
        acc_misalignment_rad=specs["imu.acc_misalignment_deg"] * d2r,
        specs=specs,
    )


def clock_process(dt_s: float | np.ndarray, sf: float, sg: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Transition Φ and covariance Q of the two-state clock (bias m, drift m/s) over dt.

    x_k = Φ x_{k−1} + w, Φ = [[1, Δt], [0, 1]],
    Q = [[S_f Δt + S_g Δt³/3, S_g Δt²/2], [S_g Δt²/2, S_g Δt]].
    Returns (…, 2, 2) Φ and Q for scalar or (N,) dt.
    """
    dt = np.asarray(dt_s, dtype=np.float64)
    phi = np.zeros((*dt.shape, 2, 2))
    phi[..., 0, 0] = 1.0
    phi[..., 1, 1] = 1.0
    phi[..., 0, 1] = dt
    q = np.empty((*dt.shape, 2, 2))
    q[..., 0, 0] = sf * dt + sg * dt**3 / 3.0
    q[..., 0, 1] = q[..., 1, 0] = sg * dt**2 / 2.0
    q[..., 1, 1] = sg * dt
    return phi, q


SOLVERS = ("batch", "window")
KERNELS = ("huber", "cauchy", "none")


@dataclass(frozen=True)
class SmootherConfig:
    """Options of :func:`~mavpost.fusion.smoother.run_smoother`.

    Attributes:
        solver: ``"batch"`` (Levenberg-Marquardt over the whole flight) or
            ``"window"`` (sliding windows of ``window_s`` overlapping by
            ``overlap_s``, each a batch problem whose first epoch is held by the
            previous window's marginals: memory bounded by the window, for long flights).
        window_s, overlap_s: window length and overlap of the ``"window"`` solver, s.
        max_iter: Levenberg-Marquardt iterations of the batch solver.
        rel_tol: stop when the cost decreases by less than this fraction.
        kernel: robust kernel of the GNSS factors: ``"huber"``, ``"cauchy"`` or ``"none"``.
        kernel_k: kernel threshold, in σ of the measurement.
        reject_k: a measurement whose residual exceeds this many σ at the solution
            is rejected (weight 0); between ``kernel_k`` and ``reject_k`` it is
            down-weighted by the kernel.
        use_tdcp: add time-differenced carrier-phase factors.
        use_pseudorange: add pseudorange factors.
        phase_windup: the TDCP model includes the carrier-phase wind-up of the antenna
            turning with the airframe (2 cm/s of range rate in a 60° turn).
        range_bias_block_s: the slowly varying part of each satellite's range error
            (orbit/clock, residual ionosphere and troposphere) is one bias per
            satellite over blocks of this length, with the GNSS layer's σ as prior
            (the forward filter's per-satellite state; with its ``orbit_error_tau_s``
            of 2 h the error's correlation over the default half hour is
            exp(−1/4) = 0.78); 0: no range-bias variables, the whole σ of the GNSS
            layer is taken as white and the position's 1σ gets the consider
            covariance of it.
        code_multipath: the pseudoranges' code multipath is the forward filter's
            Gauss–Markov process per satellite (``code_multipath_sigma_m`` — measured
            from the log's code minus carrier where it can be — and
            ``code_multipath_tau_s``), weighted by its equivalent white noise at the
            epoch rate (:func:`~mavpost.fusion.smoother.measurements.multipath_equivalent_sigma_m`);
            False: pseudorange errors other than the slow model error are white.
        iono_scale: with range biases, the share of the residual ionosphere common to
            all satellites (the filter's ``iono_common_share``) is one scale α of the
            broadcast slant delay, estimated with the filter's prior; False: it stays
            in each satellite's bias.
        marginals: compute marginal covariances for the 1σ columns.
        seed: where the initial trajectory comes from when none is given:
            ``"filter"`` (a run of the forward filter, ``tdcp20``) or ``"gnss"``
            (SPP + TDCP velocity, levelling, course over ground).
        noise_overrides: datasheet figures given by the user (keys of
            :data:`DEFAULT_SPECS`), winning over the log's.
    """

    solver: str = "batch"
    window_s: float = 300.0
    overlap_s: float = 60.0
    max_iter: int = 12
    rel_tol: float = 1e-5
    kernel: str = "huber"
    kernel_k: float = 2.5
    reject_k: float = 6.0
    use_tdcp: bool = True
    use_pseudorange: bool = True
    phase_windup: bool = True
    range_bias_block_s: float = 1800.0
    code_multipath: bool = True
    iono_scale: bool = True
    marginals: bool = True
    seed: str = "filter"
    noise_overrides: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ConfigError(f"smoother solver {self.solver!r}: use one of {SOLVERS}")
        if self.seed not in ("filter", "gnss"):
            raise ConfigError(f"smoother seed {self.seed!r}: use 'filter' or 'gnss'")
        if self.kernel not in KERNELS:
            raise ConfigError(f"smoother kernel {self.kernel!r}: use one of {KERNELS}")
        if not (0.0 < self.kernel_k <= self.reject_k):
            raise ConfigError("smoother kernel_k must be > 0 and ≤ reject_k "
                              f"(got {self.kernel_k}, {self.reject_k})")
        if not (0.0 < self.overlap_s < self.window_s) or self.range_bias_block_s < 0.0 \
                or self.max_iter < 1:
            raise ConfigError("smoother windows need 0 < overlap_s < window_s, "
                              "range_bias_block_s ≥ 0 and max_iter ≥ 1")
