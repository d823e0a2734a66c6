"""Filter configuration: the sensors' datasheet figures and the few filter choices.

Where the figures come from, in order: a TOML profile given by the user
(``--config FILE.toml``), then the log's own ``Metadata.sensor_specs`` (the sample
flight carries its datasheet there), then the defaults below for the figures that are
not on a sensor datasheet.  A datasheet figure found nowhere is an error that names
the key.  Never from a simulated truth.

TOML keys (every key; an unknown key is an error):

``[imu]`` — the IMU datasheet, per axis:
  ``gyro_noise_dps_rthz`` (angle random walk, °/s/√Hz), ``acc_noise_ug_rthz``
  (velocity random walk, µg/√Hz), ``gyro_bias_dps`` and ``acc_bias_mg`` (turn-on bias,
  1σ), ``gyro_gm_sigma_dps``/``gyro_gm_tau_s`` and ``acc_gm_sigma_mg``/``acc_gm_tau_s``
  (in-run bias instability as a Gauss–Markov process), ``gyro_temp_coeff_dps_per_degc``
  and ``acc_temp_coeff_mg_per_degc`` (bias temperature coefficient),
  ``gyro_scale_factor_pct``, ``acc_scale_factor_pct``, ``gyro_misalignment_deg``,
  ``rate_hz``.
``[gnss]`` — the receiver datasheet: ``code_sigma_zenith_m``, ``phase_sigma_m``,
  ``doppler_sigma_mps``; and the GNSS model's choices: ``systems`` (text, e.g. ``"G"``),
  ``iono`` (``"auto"``, ``"klobuchar"``, ``"none"``) and ``iono_common_share`` [0.75]:
  the share of the residual ionosphere's variance (``iono_frac`` · I)² common to the
  satellites of an epoch (:class:`~mavpost.gnss.config.GnssModelConfig`; in the
  tightly-coupled filters it is carried by the common ionosphere state, the rest by each
  satellite's orbit/clock state; benchmarks/bench_filter_consistency.py shows the
  sensitivity).
``[filter]`` — choices that are not datasheet figures (defaults in brackets):
  ``code_multipath_sigma_m`` [1.0] and ``code_multipath_tau_s`` [30.0]: the code
  multipath, a Gauss–Markov state per satellite in the tightly-coupled filters
  (:mod:`mavpost.fusion.rangebias`; a patch antenna's C/A-code multipath is of the order
  of a metre and decorrelates within tens of seconds on a moving vehicle);
  ``code_multipath_from_log`` [true; false once the profile gives
  ``code_multipath_sigma_m``]: the tightly-coupled filters measure the multipath σ
  from the log's own code-minus-carrier along each carrier track
  (:func:`mavpost.fusion.rangebias.multipath_from_log`) and use
  ``code_multipath_sigma_m`` only when the log has too few long tracks;
  ``orbit_error_tau_s`` [7200.0]: correlation time of each satellite's broadcast
  orbit/clock and residual troposphere error (a state per satellite, σ from the GNSS
  layer's SISRE/URA term; broadcast ephemerides are renewed every 2 h);
  ``iono_residual_tau_s`` [1800.0]: correlation time of the residual ionosphere, one
  state common to all satellites as a relative error of the Klobuchar delay (σ the GNSS
  layer's ``iono_frac``);
  of that state the share ``gnss.iono_common_share`` of the residual variance;
  ``code_bias_tau_s`` [120.0]: the ``loose`` and ``gnss`` variants, which inflate
  the variance of their correlated code errors by 2τ/Δt instead, use this τ for the
  model errors (broadcast orbit and clock, residual atmosphere);
  ``clock_h0`` [2e-19] and ``clock_h_minus2`` [2e-20]: Allan-variance coefficients of
  the receiver oscillator (textbook TCXO figures, Brown & Hwang);
  ``temp_rate_degc_per_s`` [0.02]: largest rate of change of the IMU temperature,
  used only when the log has no temperature column;
  ``heading_speed_mps`` [5.0]: ground speed from which the course over ground gives
  the heading; ``heading_sigma_deg`` [3.0]: its 1σ (sideslip, wind);
  ``gate_probability`` [0.001]: false-alarm probability of the innovation test;
  ``elev_mask_deg`` [10.0].

``FilterConfig.phase_windup`` [True] (a library switch, not a profile key): the forward
filter's TDCP model includes the carrier-phase wind-up of the antenna (boresight up
along −z_b) at its own attitude of both epochs (:mod:`mavpost.gnss.windup`).

The GNSS measurement model is one :class:`~mavpost.gnss.config.GnssModelConfig`,
``FilterConfig.gnss``, the same kind of object SPP and the velocity use: systems, mask
and ionosphere from the command line (``--systems``, ``--elev-mask``, ``--iono``), else
the profile, else the defaults; its σ model is the datasheet's white noise
(code σ = ``code_sigma_zenith_m``/sin el, phase ``phase_sigma_m``/sin el, Doppler
``doppler_sigma_mps``/sin el [0.05 m/s when not given]) plus the layer's broadcast-orbit
and residual-atmosphere terms on the code.  The inertial filters estimate one receiver
clock and no inter-system bias, so they take exactly one system (GPS by default);
several systems are refused with a :class:`~mavpost.errors.ConfigError`.

How the figures become the filter's noise (see also README):
  * white noise: PSD = density² on velocity (accelerometer) and attitude (gyro);
  * bias states, 17 states: random walk with PSD 2σ_gm²/τ_gm (the Gauss–Markov
    process seen over times shorter than τ); the accelerometer's (in both variants)
    plus (k_T Ṫ)² τ_gm for the temperature-driven change at the largest logged
    heating rate Ṫ; the 17-state gyro bias has no temperature term (it does not know
    the drift: that is what the 20 states add);
  * 20 states: the gyro bias random walk keeps 2σ_gm²/τ_gm, and the gyro drift
    (bias rate) starts at σ = k_T Ṫ and walks with PSD (k_T Ṫ)² / T_log (it may change
    by its own size over the log);
  * turn-on biases set the initial σ of the bias states;
  * scale factor and misalignment are not states: they act as white noise over
    τ = 1 s whose PSD follows the motion, (s |ω̂|)² · 1 s on the attitude and
    (s (|f̂| − g))² · 1 s on the velocity (s² = scale factor² + misalignment², rad);
    a steady 40 °/s turn with 0.2 % and 0.1° adds about the gyro's own white noise.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from mavpost.errors import ConfigError
from mavpost.gnss.config import GnssModelConfig, parse_systems

G0_MPS2 = 9.80665
VARIANTS = ("tdcp20", "tdcp17", "doppler20", "doppler17", "loose", "gnss")
ONE_CLOCK_VARIANTS = ("tdcp20", "tdcp17", "doppler20", "doppler17", "gnss")
"""Variants with one receiver clock state and no inter-system bias: one GNSS system."""
DEFAULT_DOPPLER_SIGMA_MPS = 0.05
"""Doppler white noise at zenith when the datasheet gives none, m/s (a typical
single-frequency receiver's range-rate noise at 1 Hz loop bandwidth)."""
_GNSS_TEXT_KEYS = ("systems", "iono")
_GNSS_MODEL_NUMBER_KEYS = ("iono_common_share",)
"""Numeric ``[gnss]`` keys of the GNSS model itself (not datasheet figures)."""

_IMU_KEYS = {
    "gyro_noise_dps_rthz": "gyro_noise_rps_rthz",
    "acc_noise_ug_rthz": "acc_noise_mps2_rthz",
    "gyro_bias_dps": "gyro_bias_rps",
    "acc_bias_mg": "acc_bias_mps2",
    "gyro_gm_sigma_dps": "gyro_gm_sigma_rps",
    "gyro_gm_tau_s": "gyro_gm_tau_s",
    "acc_gm_sigma_mg": "acc_gm_sigma_mps2",
    "acc_gm_tau_s": "acc_gm_tau_s",
    "gyro_temp_coeff_dps_per_degc": "gyro_temp_coeff_rps_per_degc",
    "acc_temp_coeff_mg_per_degc": "acc_temp_coeff_mps2_per_degc",
    "gyro_scale_factor_pct": "gyro_scale_factor",
    "acc_scale_factor_pct": "acc_scale_factor",
    "gyro_misalignment_deg": "gyro_misalignment_rad",
    "rate_hz": "imu_rate_hz",
}
_GNSS_KEYS = {
    "code_sigma_zenith_m": "code_sigma_zenith_m",
    "phase_sigma_m": "phase_sigma_m",
    "doppler_sigma_mps": "doppler_sigma_mps",
}
_FILTER_KEYS = ("code_multipath_sigma_m", "code_multipath_tau_s", "code_bias_tau_s",
                "orbit_error_tau_s", "iono_residual_tau_s",
                "clock_h0", "clock_h_minus2",
                "temp_rate_degc_per_s", "heading_speed_mps", "heading_sigma_deg",
                "gate_probability", "elev_mask_deg")
_FILTER_BOOL_KEYS = ("code_multipath_from_log",)
_MODEL_KEYS = ("elev_mask_deg", "systems", "iono", *_GNSS_MODEL_NUMBER_KEYS)
_OPTIONAL_DATASHEET = {"gyro_scale_factor_pct", "acc_scale_factor_pct", "gyro_misalignment_deg",
                       "rate_hz", "doppler_sigma_mps"}


def _unit(key: str, value: float) -> float:
    """A datasheet figure in the filter's SI unit."""
    d2r = math.pi / 180.0
    if key.endswith("_dps") or key.endswith("_dps_rthz") or key.endswith("_dps_per_degc"):
        return value * d2r
    if key.endswith("_ug_rthz"):
        return value * 1e-6 * G0_MPS2
    if key.endswith("_mg") or key.endswith("_mg_per_degc"):
        return value * 1e-3 * G0_MPS2
    if key.endswith("_pct"):
        return value * 1e-2
    if key.endswith("_deg"):
        return value * d2r
    return value


@dataclass(frozen=True)
class FilterConfig:
    """Everything the filter is tuned with (SI units; see the module docstring)."""

    variant: str = "tdcp20"
    gyro_noise_rps_rthz: float = math.nan
    acc_noise_mps2_rthz: float = math.nan
    gyro_bias_rps: float = math.nan
    acc_bias_mps2: float = math.nan
    gyro_gm_sigma_rps: float = math.nan
    gyro_gm_tau_s: float = math.nan
    acc_gm_sigma_mps2: float = math.nan
    acc_gm_tau_s: float = math.nan
    gyro_temp_coeff_rps_per_degc: float = math.nan
    acc_temp_coeff_mps2_per_degc: float = math.nan
    gyro_scale_factor: float = 0.0
    acc_scale_factor: float = 0.0
    gyro_misalignment_rad: float = 0.0
    imu_rate_hz: float = math.nan
    code_sigma_zenith_m: float = math.nan
    phase_sigma_m: float = math.nan
    doppler_sigma_mps: float = math.nan
    code_multipath_sigma_m: float = 1.0
    code_multipath_tau_s: float = 30.0
    code_bias_tau_s: float = 120.0
    orbit_error_tau_s: float = 7200.0
    iono_residual_tau_s: float = 1800.0
    clock_h0: float = 2e-19
    clock_h_minus2: float = 2e-20
    temp_rate_degc_per_s: float = 0.02
    heading_speed_mps: float = 5.0
    heading_sigma_deg: float = 3.0
    gate_probability: float = 1e-3
    phase_windup: bool = True
    code_multipath_from_log: bool = True
    gnss: GnssModelConfig = field(default_factory=GnssModelConfig)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ConfigError(f"filter {self.variant!r} is not known; use one of "
                              f"{', '.join(VARIANTS)}")
        for name in ("code_multipath_tau_s", "orbit_error_tau_s", "iono_residual_tau_s",
                     "code_bias_tau_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"filter.{name} = {getattr(self, name)}: a correlation "
                                  "time must be a positive number of seconds")
        if self.variant in ONE_CLOCK_VARIANTS and len(self.gnss.systems) != 1:
            raise ConfigError(
                f"the {self.variant} filter estimates one receiver clock and no bias "
                f"between systems, so it takes one GNSS system, not "
                f"{''.join(self.gnss.systems)}: give --systems G (or one other letter)")

    @property
    def iono_common_share(self) -> float:
        """The GNSS model's common share of the residual ionosphere (``gnss.iono_common_share``)."""
        return self.gnss.iono_common_share

    @property
    def elev_mask_deg(self) -> float:
        """The GNSS model's elevation mask, degrees (``gnss.elev_mask_deg``)."""
        return self.gnss.elev_mask_deg

    @property
    def n_states(self) -> int:
        """17 or 20 (inertial variants)."""
        return 17 if self.variant.endswith("17") else 20

    def echo(self) -> dict[str, Any]:
        """The configuration as a plain dict (for the solution's header)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["gnss"] = asdict(self.gnss)
        return out


def filter_gnss_model(values: Mapping[str, Any]) -> GnssModelConfig:
    """The filter's GNSS model from the datasheet's white-noise figures (SI) and the
    model choices ``systems``, ``iono``, ``elev_mask_deg``, ``iono_common_share``
    (defaults where absent)."""
    code = float(values.get("code_sigma_zenith_m", math.nan))
    phase = float(values.get("phase_sigma_m", math.nan))
    dop = float(values.get("doppler_sigma_mps", math.nan))
    base = GnssModelConfig()
    kw: dict[str, Any] = {}
    if math.isfinite(code):
        kw.update(code_a_m=0.0, code_b_m=code)
    if math.isfinite(phase):
        kw.update(phase_a_m=0.0, phase_b_m=phase)
    kw.update(doppler_a_mps=0.0,
              doppler_b_mps=dop if math.isfinite(dop) else DEFAULT_DOPPLER_SIGMA_MPS)
    return replace(base, systems=tuple(values.get("systems", base.systems)),
                   iono=str(values.get("iono", base.iono)),
                   elev_mask_deg=float(values.get("elev_mask_deg", base.elev_mask_deg)),
                   iono_common_share=float(values.get("iono_common_share",
                                                      base.iono_common_share)),
                   **kw)


def load_config(variant: str, sensor_specs: Mapping[str, float] | None = None,
                toml_path: str | Path | None = None, *,
                systems: str | None = None, elev_mask_deg: float | None = None,
                iono: str | None = None) -> FilterConfig:
    """The filter configuration from a TOML profile, the log's datasheet and defaults.

    ``systems`` (e.g. ``"G"``), ``elev_mask_deg`` and ``iono`` (the command line's
    ``--systems``, ``--elev-mask``, ``--iono``) override the profile's; None keeps it.

    Raises:
        ConfigError: unreadable TOML, unknown key, non-numeric value, a datasheet
            figure found neither in the TOML nor in the log, or a GNSS model choice
            that is not valid (several systems for a one-clock filter, bad mask, ...).
    """
    values: dict[str, Any] = {}
    where: dict[str, str] = {}
    for key, v in (sensor_specs or {}).items():
        sect, _, name = key.partition(".")
        table = _IMU_KEYS if sect == "imu" else _GNSS_KEYS if sect == "gnss" else {}
        if name in table and v is not None and math.isfinite(float(v)):
            values[table[name]] = _unit(name, float(v))
            where[table[name]] = "log"
    if toml_path is not None:
        p = Path(toml_path)
        try:
            doc = tomllib.loads(p.read_text(encoding="utf-8"))
        except OSError as err:
            raise ConfigError(f"{p}: cannot read the filter profile ({err.strerror})") from err
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{p}: not valid TOML ({err}); fix the file") from err
        for sect, body in doc.items():
            if sect not in ("imu", "gnss", "filter") or not isinstance(body, dict):
                raise ConfigError(f"{p}: unknown section [{sect}]; the profile has the "
                                  "sections [imu], [gnss] and [filter]")
            for name, v in body.items():
                if sect == "gnss" and name in _GNSS_TEXT_KEYS:
                    if not isinstance(v, str):
                        raise ConfigError(f"{p}: gnss.{name} = {v!r} is not text; give e.g. "
                                          + ('"G"' if name == "systems" else '"auto"'))
                    values[name] = parse_systems(v) if name == "systems" else v
                    where[name] = str(p)
                    continue
                if sect == "filter" and name in _FILTER_BOOL_KEYS:
                    if not isinstance(v, bool):
                        raise ConfigError(f"{p}: filter.{name} = {v!r}: give true or false")
                    values[name] = v
                    where[name] = str(p)
                    continue
                if sect == "filter" and name in _GNSS_MODEL_NUMBER_KEYS:
                    raise ConfigError(f"{p}: filter.{name} is a key of the GNSS model: "
                                      f"move it into the [gnss] section")
                if sect == "filter" or (sect == "gnss" and name in _GNSS_MODEL_NUMBER_KEYS):
                    ok, target = name in _FILTER_KEYS + _GNSS_MODEL_NUMBER_KEYS, name
                else:
                    table = _IMU_KEYS if sect == "imu" else _GNSS_KEYS
                    ok, target = name in table, table.get(name, "")
                if not ok:
                    raise ConfigError(f"{p}: unknown key {sect}.{name}; see the filter "
                                      "profile keys in the README")
                if isinstance(v, bool) or not isinstance(v, int | float):
                    raise ConfigError(f"{p}: {sect}.{name} = {v!r} is not a number")
                values[target] = (float(v) if target in _FILTER_KEYS + _GNSS_MODEL_NUMBER_KEYS
                                  else _unit(name, float(v)))
                where[target] = str(p)
    missing = [f"imu.{k}" for k, t in _IMU_KEYS.items()
               if t not in values and k not in _OPTIONAL_DATASHEET]
    missing += [f"gnss.{k}" for k, t in _GNSS_KEYS.items()
                if t not in values and k not in _OPTIONAL_DATASHEET]
    if variant != "gnss" and missing:
        raise ConfigError(f"the log carries no datasheet figures for {', '.join(missing)}; "
                          "give them in a profile with --config FILE.toml (see README)")
    if "code_multipath_sigma_m" in values and "code_multipath_from_log" not in values:
        values["code_multipath_from_log"] = False  # the user's figure wins over the estimate
    if systems is not None:
        values["systems"] = parse_systems(systems)
    if elev_mask_deg is not None:
        values["elev_mask_deg"] = float(elev_mask_deg)
    if iono is not None:
        values["iono"] = iono
    model = filter_gnss_model(values)
    rest = {k: v for k, v in values.items() if k not in _MODEL_KEYS}
    return FilterConfig(variant=variant, gnss=model, **rest)
