"""One GNSS measurement-model configuration for every estimator (:class:`GnssModelConfig`).

SPP, TDCP/Doppler velocity and the integrated filters embed the same object, so the
choice of systems and signals, the masks, the atmosphere models and the σ model are
stated once and mean the same thing everywhere.  Values are validated on construction:
a bad value raises :class:`~mavpost.errors.ConfigError` with a message in the user's
terms.

**Signals** are chosen by band and tracking attribute (RINEX 3: band digit +
attribute letter).  Per system the configuration lists the bands in order of
preference and the tracking attributes in order of preference (``X`` is the combined
data + pilot tracking, ``I``/``Q`` the data or pilot component, ``C`` the civil
code).  The band used for a system is the first listed band with code observations of
one of the listed attributes; each satellite then uses the first listed attribute it
has on that band (the attributes of one band share the carrier and the broadcast group
delay).  Only bands with a broadcast group delay for single-frequency code use are
accepted (GPS/QZSS L1, L2; Galileo E1, E5a, E5b; BeiDou B1I, B2I, B3I).

**Ionosphere**: ``"auto"`` (default) uses the broadcast Klobuchar model when the log
holds the GPS coefficients and none otherwise (with a warning in the solution's
metadata); see :meth:`GnssModelConfig.resolve_iono`.

**σ model** (1σ of one observation):

* code: σ² = σ_meas² + σ_orbit² + (iono_frac · I)² + (tropo_frac · T)² (the
  troposphere's and the share ``iono_common_share`` of the ionosphere's variance are
  common to the satellites of an epoch: see the attributes), σ_meas from
  the elevation model a² + b²/sin²el (or SIGMA-ε C/N0, or equal), σ_orbit the broadcast
  signal-in-space range error (``sisre_m`` per system, or the broadcast URA scaled by
  ``ura_scale``);
* one carrier phase: a² + b²/sin²el (m); a TDCP observation adds the unmodelled change
  rate² Δt² / sin²el + (iono_frac ΔI)² + (tropo_frac ΔT)² (ΔI, ΔT the models' change
  over the interval), shared by consecutive intervals of a satellite;
* Doppler (as range rate −λD): a² + b²/sin²el ((m/s)²).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields, replace

from mavpost.errors import ConfigError

SIGNAL_BANDS: tuple[tuple[str, str, str], ...] = (
    ("G", "1", "C"),
    ("J", "1", "C"),
    ("E", "1", "CXB"),
    ("C", "276", "IXQ"),
)
"""Default (system, bands in preference order, attributes in preference order)."""

CODE_BANDS: dict[str, str] = {"G": "12", "J": "12", "E": "157", "C": "276"}
"""Bands with a broadcast group delay for single-frequency code use, per system
(see :func:`~mavpost.gnss.ephemeris.group_delay_s`)."""

SISRE_M: tuple[tuple[str, float], ...] = (("G", 0.6), ("J", 0.6), ("E", 0.3), ("C", 1.0))
"""Broadcast orbit and clock error (signal-in-space range error, 1σ) per system, m:
published global averages of the 2020s (GPS ≈ 0.5–0.7 m, Galileo ≈ 0.2–0.3 m,
BeiDou-3 ≈ 0.6–1 m; Montenbruck et al. 2018, GPS Solutions 22:52)."""

IONO_MODELS = ("auto", "klobuchar", "none")
TROPO_MODELS = ("saastamoinen", "none")
TROPO_MAPPINGS = ("sin", "niell")
CODE_SIGMA_MODELS = ("elevation", "cn0", "equal")
GALILEO_MESSAGES = ("inav", "fnav", "any")


def _positive(name: str, value: float, what: str, allow_zero: bool = True) -> None:
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = "zero or positive" if allow_zero else "positive"
        raise ConfigError(f"{what} ({name}) is {value}: it must be {bound}")


@dataclass(frozen=True)
class GnssModelConfig:
    """The GNSS measurement model shared by SPP, velocity and the filters.

    Attributes:
        systems: constellations to use, e.g. ``("G",)``, ``("G", "E", "C")``.
        signals: per system ``(system, bands, attributes)`` in order of preference
            (see the module docstring), e.g. ``("C", "276", "IXQ")``.
        elev_mask_deg: elevation mask, degrees, 0 ≤ mask < 90.
        min_cn0_dbhz: observations with a lower C/N0 are not used (0: all).
        iono: ``"auto"``, ``"klobuchar"`` or ``"none"``.
        tropo: ``"saastamoinen"`` or ``"none"``.
        tropo_mapping: ``"sin"`` (Saastamoinen's own 1/sin el, as RTKLIB) or
            ``"niell"``.
        humidity: relative humidity of the standard atmosphere, 0..1.
        galileo: Galileo ephemeris message preference ``"inav"``, ``"fnav"``, ``"any"``.
        code_sigma: code σ model ``"elevation"``, ``"cn0"`` or ``"equal"``.
        code_a_m, code_b_m: elevation-model coefficients of the code, m (default
            0.3 + 0.3/sin el: RTKLIB's default code/phase error ratio 100 on its 3 mm
            phase figures; a receiver datasheet's figure replaces them in the filters).
        sisre_m: per system the broadcast orbit + clock range error, m (1σ).
        ura_scale: > 0: use the broadcast URA/SISA × this instead of ``sisre_m``.
        iono_frac, tropo_frac: the error of the applied ionosphere and troposphere
            corrections as a share of each row's correction.  Ionosphere 0.29:
            measured, not fitted to a benchmark — the dual-frequency (L1/L2 levelled
            geometry-free) slant delays of the IGS station NYA1 (2024-05-03, solar
            maximum, 79° N) give the position error the Klobuchar model's own error
            causes; a common scale error of 0.29 of the model projects to the same
            vertical error (``benchmarks/bench_gnss_iono.py``); checked on EPN ESBC
            (2020, solar minimum, 56° N): 0.31.  Within the published range
            of the broadcast model (it removes 50–70 % of the delay RMS: Klobuchar
            1987, IEEE TAES 23(3); Misra & Enge, GPS, ch. 5; the earlier default was
            the textbook 0.5).  Troposphere 0.02: a standard-atmosphere zenith delay
            without weather data is good to about 5 cm of 2.4 m (UNB3/UNB3m, Collins
            & Langley 1998, Leandro et al. 2006).  The troposphere's error is one
            error of the epoch's model, common to its satellites, and so is the share
            ``iono_common_share`` of the ionosphere's (see
            :func:`~mavpost.gnss.spp.solution_cov_m2`): each row's σ holds both in
            full, SPP's covariance takes the correlation into account.
        iono_common_share: the share of the residual ionosphere's variance
            (``iono_frac`` · I)² that is one error of the epoch's model, common to its
            satellites (a scale error of the broadcast vertical delay); the rest,
            1 − share, is each satellite's own (the gradients the model misses between
            pierce points), 0..1.  SPP's and the velocity's covariances, the forward
            filter's common ionosphere state and the smoother all split the error with
            it.  0.75: measured, not fitted to a benchmark — with the L1/L2 slant delays
            of NYA1 (2024) and ESBC (2020) the Klobuchar model's own error moves the
            SPP positions horizontally by 0.24 m RMS on both; a common scale error
            alone would give 0.05 m, independent errors alone 0.46–0.55 m; the share
            that gives the measured horizontal is 0.72 on NYA1 and 0.81 on ESBC
            (``benchmarks/bench_gnss_iono.py``).  No published figure splits the two.
        phase_a_m, phase_b_m: elevation model of one carrier phase, m (default
            3 mm + 3 mm/sin el, RTKLIB's default phase error factors).
        phase_rate_mps: unmodelled change of the phase range per second (mapped
            with 1/sin el) added to a TDCP observation's variance.  Not a published
            figure: 2e-4 m/s lies between the zenith-equivalent rates of the residual
            ionosphere measured with L1/L2 on ESBC (0.07 mm/s, 2020) and on the polar
            NYA1 (0.42 mm/s, 2024; ``benchmarks/bench_gnss_iono.py``).  Where the data
            say the rate is higher, the velocity's covariance takes the a-posteriori
            variance factor of the neighbouring intervals (``VelocityConfig``'s
            ``variance_window``).
        doppler_a_mps, doppler_b_mps: elevation model of −λD, m/s (default 0.03 +
            0.03/sin el: a typical receiver's range-rate noise; the filters take the
            datasheet's ``doppler_sigma_mps``).
    """

    systems: tuple[str, ...] = ("G",)
    signals: tuple[tuple[str, str, str], ...] = SIGNAL_BANDS
    elev_mask_deg: float = 10.0
    min_cn0_dbhz: float = 0.0
    iono: str = "auto"
    tropo: str = "saastamoinen"
    tropo_mapping: str = "sin"
    humidity: float = 0.7
    galileo: str = "inav"
    code_sigma: str = "elevation"
    code_a_m: float = 0.3
    code_b_m: float = 0.3
    sisre_m: tuple[tuple[str, float], ...] = SISRE_M
    ura_scale: float = 0.0
    iono_frac: float = 0.29
    tropo_frac: float = 0.02
    iono_common_share: float = 0.75
    phase_a_m: float = 0.003
    phase_b_m: float = 0.003
    phase_rate_mps: float = 2e-4
    doppler_a_mps: float = 0.03
    doppler_b_mps: float = 0.03

    def __post_init__(self) -> None:
        known = [s for s, _, _ in self.signals]
        if not self.systems:
            raise ConfigError("no GNSS system chosen: give at least one, e.g. G or GE")
        bad = [s for s in self.systems if s not in known]
        if bad:
            raise ConfigError(f"GNSS system(s) {''.join(bad)} not supported: use letters of "
                              f"{''.join(known)} (G GPS, E Galileo, C BeiDou, J QZSS)")
        if len(set(self.systems)) != len(self.systems):
            raise ConfigError(f"GNSS systems {''.join(self.systems)}: each system once")
        for s, bands, attrs in self.signals:
            if not bands or not attrs:
                raise ConfigError(f"signals of system {s}: give at least one band and one "
                                  "tracking attribute")
            no_tgd = [b for b in bands if b not in CODE_BANDS.get(s, "")]
            if no_tgd:
                raise ConfigError(
                    f"signals of system {s}: band(s) {','.join(no_tgd)} have no broadcast "
                    f"group delay for single-frequency use; use bands of "
                    f"{','.join(CODE_BANDS.get(s, '')) or 'none'}")
        if not (math.isfinite(self.elev_mask_deg) and 0.0 <= self.elev_mask_deg < 90.0):
            raise ConfigError(f"elevation mask {self.elev_mask_deg}°: give a value from 0 to "
                              "below 90 degrees (10 is usual)")
        if not (math.isfinite(self.min_cn0_dbhz) and 0.0 <= self.min_cn0_dbhz <= 70.0):
            raise ConfigError(f"C/N0 mask {self.min_cn0_dbhz} dB-Hz: give a value from 0 "
                              "to 70 dB-Hz")
        for name, value, allowed in (
                ("ionosphere model", self.iono, IONO_MODELS),
                ("troposphere model", self.tropo, TROPO_MODELS),
                ("troposphere mapping", self.tropo_mapping, TROPO_MAPPINGS),
                ("code σ model", self.code_sigma, CODE_SIGMA_MODELS),
                ("Galileo message", self.galileo, GALILEO_MESSAGES)):
            if value not in allowed:
                raise ConfigError(f"{name} {value!r}: use one of {', '.join(allowed)}")
        if not 0.0 <= self.humidity <= 1.0:
            raise ConfigError(f"relative humidity {self.humidity}: give a value from 0 to 1")
        for name in ("code_a_m", "code_b_m", "ura_scale", "iono_frac", "tropo_frac",
                     "phase_a_m", "phase_b_m", "phase_rate_mps", "doppler_a_mps",
                     "doppler_b_mps"):
            _positive(name, float(getattr(self, name)), "a σ-model coefficient")
        if not (math.isfinite(self.iono_common_share) and 0.0 <= self.iono_common_share <= 1.0):
            raise ConfigError(f"ionosphere common share {self.iono_common_share} "
                              "(iono_common_share): give a share between 0 and 1")
        for s, v in self.sisre_m:
            _positive(f"sisre_m[{s}]", float(v), "a broadcast range error")
        if self.code_a_m == 0.0 and self.code_b_m == 0.0 and self.code_sigma != "cn0":
            raise ConfigError("code σ model: code_a_m and code_b_m are both 0; give a "
                              "positive noise level")

    # --- derived views -------------------------------------------------------------

    def bands(self, system: str) -> str:
        """The band digits of ``system`` in order of preference."""
        return {s: b for s, b, _ in self.signals}[system]

    def attributes(self, system: str) -> str:
        """The tracking attributes of ``system`` in order of preference."""
        return {s: a for s, _, a in self.signals}[system]

    def sisre(self, system: str) -> float:
        """Broadcast range error (1σ) of ``system``, m (0 when not listed)."""
        return float(dict(self.sisre_m).get(system, 0.0))

    def with_iono(self, iono: str) -> GnssModelConfig:
        """A copy with another ionosphere model."""
        return replace(self, iono=iono)

    def resolve_iono(self, coeffs: Mapping[str, Sequence[float]] | None
                     ) -> tuple[GnssModelConfig, str]:
        """Decide the ionosphere model for a log's broadcast coefficients, before work.

        ``"auto"`` becomes ``"klobuchar"`` when ``coeffs`` hold 4 + 4 GPS values
        (``gps_alpha``, ``gps_beta``) and ``"none"`` otherwise, with a warning (else "").
        An explicit ``"klobuchar"`` without coefficients raises
        :class:`~mavpost.errors.ConfigError`.
        """
        has = has_klobuchar(coeffs)
        if self.iono == "auto":
            if has:
                return self.with_iono("klobuchar"), ""
            return self.with_iono("none"), (
                "no GPS broadcast ionosphere coefficients in the navigation data: the "
                "ionosphere is not modelled (errors of several metres by day)")
        if self.iono == "klobuchar" and not has:
            raise ConfigError(
                "the Klobuchar ionosphere model needs the GPS broadcast ionosphere "
                "coefficients (RINEX navigation header ION ALPHA/BETA or GPSA/GPSB, or a "
                "u-blox log long enough to hold them), but the navigation data hold none: "
                "give such a navigation file, or choose the ionosphere model auto or none")
        return self, ""


GNSS_MODEL_FIELDS: frozenset[str] = frozenset(f.name for f in fields(GnssModelConfig))
"""The names of :class:`GnssModelConfig`'s settings."""


def has_klobuchar(coeffs: Mapping[str, Sequence[float]] | None) -> bool:
    """True when ``coeffs`` hold the 4 + 4 GPS Klobuchar coefficients."""
    if not coeffs:
        return False
    a, b = coeffs.get("gps_alpha"), coeffs.get("gps_beta")
    return a is not None and b is not None and len(a) == 4 and len(b) == 4


def parse_systems(text: str) -> tuple[str, ...]:
    """System letters of a user string (``"GEC"``, ``"G,E"``), each once, upper case."""
    letters = [c for c in text.upper() if not c.isspace() and c != ","]
    if not letters:
        raise ConfigError("no GNSS system given: give e.g. G, GE or GEC")
    return tuple(dict.fromkeys(letters))


def systems_in(sats: Iterable[str], wanted: Sequence[str]) -> tuple[str, ...]:
    """The systems of ``wanted`` (in its order) that satellite names ``sats``
    (``"G05"``, ``"E11"`` ...) contain."""
    have = {str(s)[:1] for s in set(sats)}
    return tuple(s for s in wanted if s in have)
