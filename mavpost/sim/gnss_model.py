"""Single-frequency GPS L1 C/A receiver: raw pseudorange, carrier phase, Doppler, C/N0.

Satellites come from a real broadcast ephemeris: one record per satellite (the healthy
record whose toe is nearest the middle of the flight, :func:`truth_ephemeris`), written
unchanged to the flight's navigation file.  The satellites do *not* fly exactly these
records: their true orbits and clocks differ from the broadcast ones by the errors of
:func:`orbit_clock_errors` (signal-in-space range error ``sisre_sigma_m``, first-order
Gauss-Markov, τ = ``sisre_tau_s``), so the receiver's broadcast correction leaves the
SISRE in every pseudorange, as it does in a real receiver.

Observation equations (L1, λ = c / 1575.42 MHz), for the epoch with time tag t_tag
(receiver time, whole 1/rate s) sampled at the true GPS time t = t_tag − δt_r:

    P = ρ + c (δt_r − δt_s) + I + T + m_P + ε_P,               ε_P ~ N(0, (σ_P / sin el)²)
    Φ λ = ρ + c (δt_r − δt_s) − I + T + m_Φ + ε_Φ + N λ + w λ,  ε_Φ ~ N(0, σ_Φ²)
    D λ = −(ρ̇ + c (ȳ_r − δṫ_s) − İ + Ṫ + ẇ λ) + ε_D,              ε_D ~ N(0, σ_D²)

* ρ: geometric range from the satellite's *true* position at transmission (light-time
  iteration on the broadcast orbit, :func:`mavpost.gnss.ephemeris.satellite_states`,
  plus the orbit error) to the antenna at reception, in the ECEF frame at reception
  (the Sagnac effect is in it); ρ̇ its rate, the central difference of the same range
  over ±0.5 s with the antenna moved along its velocity (so Doppler and phase agree to
  < 1 mm/s).  δt_s: the true satellite clock (broadcast polynomial + relativistic term −
  TGD + the clock error).
* w: carrier-phase wind-up of the RHCP antenna turning with the airframe, cycles
  (:mod:`mavpost.sim.windup`, Wu et al. 1993; ``phase_windup``); ẇ its rate (central
  difference over the epochs).
* Antenna: IMU position plus ``C_en C_nb l_ba_b`` (lever arm ``lever_arm_ba_b_m``).
* δt_r: receiver clock (:mod:`mavpost.sim.clock`), steered by 1 ms jumps that move
  P and Φ by c·1 ms together (time tags stay on the grid).  ȳ_r in the Doppler is
  the clock's mean frequency over the epoch interval ending at the epoch,
  (δt_r(t_k) − δt_r(t_{k−1})) / Δt of the free-running oscillator
  (:meth:`~mavpost.sim.clock.ClockTruth.interval_frequency_sps`; epoch 0 takes the
  first interval's): the Doppler comes from the same carrier NCO as the phase, so it
  holds the same white-frequency noise (h0) as the phase's rate over that interval,
  and −D λ − ΔΦ λ / Δt has no receiver-clock part (steering jumps are no frequency).
  The averaging time is the epoch interval (no parameter); the geometric and
  atmospheric rates are the instantaneous ones at the epoch, so −D λ − ΔΦ λ / Δt keeps
  a per-satellite geometric part ≈ ρ̈ Δt / 2 besides the noise.
* I: L1 ionospheric group delay = Klobuchar(broadcast α, β) × (``iono_klobuchar_scale``
  + g(t)), g a slow, smooth second-order Gauss-Markov process per satellite
  (``iono_random_rel_sigma``, ``iono_random_tau_s``; smooth so that it changes the
  ionosphere by ~σ/τ per second, not by a random walk); the code is delayed, the phase
  advanced by I.
* T: troposphere = Saastamoinen (Niell mapping) × ``tropo_scale``.
* m_P, m_Φ: multipath, first-order Gauss-Markov per satellite.
* N: integer ambiguity, new at each lock (the receiver starts the phase within a
  random integer of the code, as many do), changed by cycle slips: a Poisson process
  (``slip_rate_per_s`` per satellite) plus one at every re-acquisition, each a random
  non-zero integer within ±``slip_max_cycles``; the loss-of-lock indicator (LLI bit 1)
  is set on a random ``lli_probability`` share of the slips only.  A satellite's first
  lock after the log start (a rising satellite, or one first lifted above the antenna
  mask) is an *acquisition*: a new lock with its own ambiguity, not a slip, so it sets
  no LLI (there is no previous observation to have lost lock since).  ``forced_slips``
  adds in-lock slips without LLI at chosen times (test flights).

Tracking (airframe masking)
    The antenna frame is the body frame (antenna on top of the fuselage, boresight −z_b).
    A satellite is visible when its elevation is ≥ ``elev_mask_local_deg`` above the
    local horizon and ≥ ``elev_mask_antenna_deg`` above the antenna's (tilted) horizon.
    In a bank the antenna tilts towards the low wing, so the satellites lost are those
    low on the *high* wing's side (the outside of the turn).
    Satellites visible at the first epoch are tracked from it (the receiver was on
    before the log starts); one that comes into view is tracked only after it has been
    visible for ``reacq_delay_s``, with a new ambiguity.

C/N0 (antenna gain pattern and fading)
    C/N0 = ``cn0_zenith_dbhz`` − ``cn0_horizon_loss_db`` · (1 − sin el_a) + f(t) + N(0,
    ``cn0_sigma_dbhz``²), with el_a the elevation in the antenna frame (a smooth
    patch-antenna pattern losing 12 dB from zenith to the antenna horizon: 47 dB-Hz at
    the antenna zenith, 37.1 dB-Hz at the 10° mask) and f a per-satellite fading term,
    first-order Gauss-Markov (``cn0_fading_sigma_db``, ``cn0_fading_tau_s``), so that
    C/N0 is no clean attitude sensor.  SSI = clip(⌊C/N0 / 6⌋, 1, 9) (RINEX 3).

Every noise process has its own random stream (named children of the GNSS generator),
drawn on the full epoch × PRN grid, so the noise does not depend on what is tracked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import ConfigError, DataError
from mavpost.geo.frames import C_ne, ecef_from_lla, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS, OMEGA_IE_RPS
from mavpost.gnss.atmosphere import klobuchar_delay, saastamoinen_delay
from mavpost.gnss.ephemeris import (
    F_L1_HZ,
    SatStates,
    group_delay_s,
    sat_pos_vel_clk,
    satellite_states,
    select_ephemeris,
)
from mavpost.log import EPOCHS, GNSS_OBS, LLI_LOSS_OF_LOCK
from mavpost.sim._config_io import check
from mavpost.sim.clock import ClockTruth
from mavpost.sim.streams import child_rng, gauss_markov, gauss_markov2
from mavpost.sim.trajectory import Trajectory
from mavpost.sim.windup import phase_windup_cyc

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

LAMBDA_L1_M = C_MPS / F_L1_HZ
"""L1 carrier wavelength, m (0.1903 m)."""
SIGNAL = "1C"
RANGE_RATE_STEP_S = 0.5
"""Half step of the central difference giving the range rate, s: long enough that the
0.24 µs resolution of float64 GPS seconds (≤ 0.1 mm of range) costs < 0.2 mm/s, short
enough that the satellite's range jerk costs < 0.1 mm/s."""
DEFAULT_NAV = "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_GN.rnx.gz"


@dataclass(frozen=True)
class GnssConfig:
    """GPS receiver figures; defaults are the sample-flight specification.

    Attributes:
        nav_path: broadcast navigation file (RINEX 3) with the satellites' orbits;
            a relative path is looked up from the working directory, then in the
            shared data folder (``$MAVPOST_SHARED_DATA``, or ``../shared/data`` beside
            the source checkout).
        prns: GPS PRNs the receiver may track (slots of the noise grid).
        rate_hz: measurement rate.
        lever_arm_ba_b_m: IMU → antenna lever arm l_ba_b, body frame, m.
        elev_mask_local_deg: minimum elevation above the local horizon.
        elev_mask_antenna_deg: minimum elevation in the antenna (body) frame.
        reacq_delay_s: visibility needed before a (re)acquired satellite is tracked.
        code_sigma_zenith_m: code white noise at zenith (× 1/sin el), 1σ.
        code_mp_sigma_m, code_mp_tau_s: code multipath (Gauss-Markov).
        phase_sigma_m: carrier-phase white noise, 1σ.
        phase_mp_sigma_m, phase_mp_tau_s: carrier-phase multipath (Gauss-Markov).
        doppler_sigma_mps: Doppler white noise (range-rate units), 1σ.
        slip_rate_per_s: Poisson rate of cycle slips per tracked satellite.
        lli_probability: share of slips that set the loss-of-lock indicator.
        slip_max_cycles: slips are uniform non-zero integers within ± this.
        ambiguity_offset_max_cyc: at lock, the phase starts within ± this integer of
            the code (in cycles).
        iono_klobuchar_scale: true ionosphere / Klobuchar model.
        iono_random_rel_sigma: slow random part, relative to Klobuchar, 1σ.
        iono_random_tau_s: its correlation time (second-order Gauss-Markov, 1/β).
        tropo_scale: true troposphere / Saastamoinen model.
        cn0_zenith_dbhz, cn0_horizon_loss_db, cn0_sigma_dbhz: C/N0 model (gain
            pattern, white noise).
        cn0_fading_sigma_db, cn0_fading_tau_s: per-satellite C/N0 fading
            (first-order Gauss-Markov).
        sisre_sigma_m, sisre_tau_s: broadcast-minus-true orbit and clock error, as the
            signal-in-space range error of each satellite (1σ, first-order
            Gauss-Markov), see :func:`orbit_clock_errors`.
        orbit_along_cross_ratio: along- and cross-track orbit error σ / radial σ.
        phase_windup: add the carrier-phase wind-up of the antenna turning with the
            airframe (:mod:`mavpost.sim.windup`).
        forced_slips: extra in-lock cycle slips without LLI, each (seconds after the
            first epoch, PRN, cycles): applied at the first epoch at or after that
            time at which the satellite is tracked and was tracked at the epoch
            before (for test flights; the sample flight has none).
        marker, receiver, antenna: RINEX header names.
    """

    nav_path: str = DEFAULT_NAV
    prns: tuple[int, ...] = tuple(range(1, 33))
    rate_hz: float = 4.0
    lever_arm_ba_b_m: tuple[float, float, float] = (0.10, 0.00, -0.15)
    elev_mask_local_deg: float = 5.0
    elev_mask_antenna_deg: float = 10.0
    reacq_delay_s: float = 1.0
    code_sigma_zenith_m: float = 1.0
    code_mp_sigma_m: float = 1.5
    code_mp_tau_s: float = 30.0
    phase_sigma_m: float = 0.003
    phase_mp_sigma_m: float = 0.005
    phase_mp_tau_s: float = 10.0
    doppler_sigma_mps: float = 0.05
    slip_rate_per_s: float = 1.0 / 600.0
    lli_probability: float = 0.8
    slip_max_cycles: int = 20
    ambiguity_offset_max_cyc: int = 100
    iono_klobuchar_scale: float = 1.3
    iono_random_rel_sigma: float = 0.1
    iono_random_tau_s: float = 1800.0
    tropo_scale: float = 1.05
    cn0_zenith_dbhz: float = 47.0
    cn0_horizon_loss_db: float = 12.0
    cn0_sigma_dbhz: float = 0.5
    cn0_fading_sigma_db: float = 2.0
    cn0_fading_tau_s: float = 5.0
    sisre_sigma_m: float = 0.6
    sisre_tau_s: float = 3600.0
    orbit_along_cross_ratio: float = 3.0
    phase_windup: bool = True
    forced_slips: tuple[tuple[float, int, int], ...] = ()
    marker: str = "MAVPOST-SIM"
    receiver: str = "MAVPOST SIM L1"
    antenna: str = "MAVPOST SIM PATCH"

    def __post_init__(self) -> None:
        check(self, "gnss", positive=("rate_hz", "code_mp_tau_s", "phase_mp_tau_s",
                                      "iono_random_tau_s", "slip_max_cycles",
                                      "cn0_fading_tau_s", "sisre_tau_s"),
              non_negative=("reacq_delay_s", "code_sigma_zenith_m", "code_mp_sigma_m",
                            "phase_sigma_m", "phase_mp_sigma_m", "doppler_sigma_mps",
                            "slip_rate_per_s", "ambiguity_offset_max_cyc",
                            "iono_klobuchar_scale", "iono_random_rel_sigma", "tropo_scale",
                            "cn0_sigma_dbhz", "cn0_fading_sigma_db", "sisre_sigma_m",
                            "orbit_along_cross_ratio"),
              unit_interval=("lli_probability",))
        for i, fs in enumerate(self.forced_slips):
            if fs[0] < 0 or fs[1] not in self.prns or fs[2] == 0:
                raise ConfigError(f"gnss.forced_slips[{i}] = {list(fs)}: needs a time >= 0 s, "
                                  "a PRN of gnss.prns and a non-zero number of cycles")


@dataclass(frozen=True)
class AntennaMotion:
    """The antenna's true motion at the epochs' true reception times.

    Attributes:
        t_gps_s: (E,) true reception times, GPS s.
        r_ea_e_m: (E, 3) antenna position, ECEF, m.
        v_ea_e_mps: (E, 3) antenna velocity relative to ECEF, resolved in ECEF, m/s.
        C_nb: (E, 3, 3) body attitude (the antenna frame's).
        lat_rad, lon_rad, h_m: (E,) antenna geodetic position.
    """

    t_gps_s: FloatArray
    r_ea_e_m: FloatArray
    v_ea_e_mps: FloatArray
    C_nb: FloatArray
    lat_rad: FloatArray
    lon_rad: FloatArray
    h_m: FloatArray


def antenna_motion(traj: Trajectory, lever_arm_ba_b_m: npt.ArrayLike) -> AntennaMotion:
    """The antenna's motion at the samples of ``traj`` (e.g. ``trajectory.at(t_true)``).

    r_ea_e = r_eb_e + C_en C_nb l_ba_b and its velocity
    (:meth:`~mavpost.sim.trajectory.Trajectory.lever_arm_ecef`).
    """
    r, v = traj.lever_arm_ecef(lever_arm_ba_b_m)
    la, lo, ha = lla_from_ecef(r)
    return AntennaMotion(np.asarray(traj.t_gps_s, dtype=np.float64), r, v, traj.C_nb,
                         np.atleast_1d(la), np.atleast_1d(lo), np.atleast_1d(ha))


@dataclass(frozen=True)
class GnssTruth:
    """What the GNSS simulation knows and the observation files do not.

    Per-observation arrays are aligned with the rows of the observation table.

    Attributes:
        epoch_t_tag_s: (E,) epoch time tags; epoch_t_true_s: (E,) true reception times.
        sats: (S,) satellite ids of the grid columns (``"G01"``..).
        tracked: (E, S) tracked mask.  visible: (E, S) visible mask (before the
            re-acquisition delay).
        elev_rad, el_antenna_rad: (E, S) local and antenna-frame elevations (NaN
            without ephemeris).
        obs_*: per observation row: ``range_m`` geometric range ρ, ``range_rate_mps``,
            ``iono_m`` (L1 group delay I), ``tropo_m``, ``mp_code_m``, ``mp_phase_m``,
            ``amb_cyc`` (N), ``sat_clk_s`` (true δt_s incl. relativity and TGD),
            ``windup_cyc`` (w), ``sisre_range_m`` (broadcast-minus-true range error:
            (ρ_broadcast − c δt_s,broadcast) − (ρ − c δt_s)), ``sat_r_e_m`` (true
            satellite position at transmission, ECEF at reception), ``cn0_fading_db``,
            ``epoch`` (index), ``col`` (satellite column).
        slips: table of cycle slips and lock starts: t_gps_s (tag), sat, cycles (the
            ambiguity's jump; 0 for a new lock, which has a new ambiguity), lli (bool:
            whether the LLI bit was set), kind: ``"poisson"`` (a slip within a lock),
            ``"reacquisition"`` (a new lock after a loss of lock: a slip) or
            ``"acquisition"`` (the satellite's first lock after the log start: a new
            lock, not a slip; LLI never set) or ``"forced"`` (``forced_slips``: in
            lock, no LLI).
        eph_rows: (S,) row of the broadcast ephemeris used per column (−1: none).
        orbit_clock: the satellites' orbit and clock errors.
    """

    epoch_t_tag_s: FloatArray
    epoch_t_true_s: FloatArray
    sats: tuple[str, ...]
    tracked: BoolArray
    visible: BoolArray
    elev_rad: FloatArray
    el_antenna_rad: FloatArray
    obs_range_m: FloatArray
    obs_range_rate_mps: FloatArray
    obs_iono_m: FloatArray
    obs_tropo_m: FloatArray
    obs_mp_code_m: FloatArray
    obs_mp_phase_m: FloatArray
    obs_amb_cyc: IntArray
    obs_sat_clk_s: FloatArray
    obs_windup_cyc: FloatArray
    obs_sisre_range_m: FloatArray
    obs_sat_r_e_m: FloatArray
    obs_cn0_fading_db: FloatArray
    obs_epoch: IntArray
    obs_col: IntArray
    slips: pd.DataFrame
    eph_rows: IntArray
    orbit_clock: OrbitClockErrors


# --- ephemeris ---------------------------------------------------------------------------


def truth_ephemeris(eph: pd.DataFrame, prns: tuple[int, ...], t_start_gps_s: float,
                    t_end_gps_s: float) -> pd.DataFrame:
    """One healthy GPS record per satellite: the one valid over the flight with the toe
    nearest its middle (:func:`~mavpost.gnss.ephemeris.select_ephemeris` at the middle,
    kept only if it is also valid at both ends).  Returns the records, sorted by sat."""
    sats = np.array([f"G{p:02d}" for p in prns])
    t_mid = 0.5 * (t_start_gps_s + t_end_gps_s)
    rows = select_ephemeris(eph, sats, t_mid)
    ok = rows >= 0
    for t_end in (t_start_gps_s, t_end_gps_s):
        r_end = select_ephemeris(eph.iloc[rows[ok]].reset_index(drop=True), sats[ok], t_end)
        ok[np.flatnonzero(ok)[r_end < 0]] = False
    if not ok.any():
        raise DataError(
            f"no valid GPS ephemeris covers the flight ({t_start_gps_s:.0f}–{t_end_gps_s:.0f} "
            "GPS s): choose a start time within the navigation file's day "
            "(profile start time) or another gnss.nav_path")
    return eph.iloc[rows[ok]].sort_values("sat", kind="stable").reset_index(drop=True)


# --- broadcast orbit and clock errors ----------------------------------------------------

SISRE_KNOT_S = 30.0
"""Spacing of the orbit and clock error process's samples, s; a cubic spline between."""
SISRE_WEIGHT_RADIAL = 0.98
"""Weight of the radial orbit error in the global-average SISRE of GPS."""
SISRE_WEIGHT_ALONG_CROSS = 1.0 / 7.0
"""Weight of the along- and cross-track orbit errors (rms over the Earth's disc)."""


@dataclass(frozen=True)
class OrbitClockErrors:
    """True-minus-broadcast orbit and clock errors of the satellites, on knots.

    The satellites fly r_true = r_broadcast + δr (δr from radial, along- and
    cross-track components) with clock δt_true = δt_broadcast + δclk / c.  A user's
    broadcast-minus-true range error is ≈ δclk − u·δr (u: unit vector to the satellite);
    its global average over the Earth, the SISRE, is
    √((0.98 δR − δclk)² + (δA² + δC²) / 49).

    Attributes:
        t_gps_s: (K,) knot times, every :data:`SISRE_KNOT_S`.
        rac_m: (K, S, 3) radial, along-track, cross-track orbit errors, m.
        clk_m: (K, S) clock error times c, m.
    """

    t_gps_s: FloatArray
    rac_m: FloatArray
    clk_m: FloatArray

    def at(self, t_gps_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Cubic-spline interpolation at (E,) times (through the knots, continuous rate
        and acceleration): (E, S, 3) RAC errors and (E, S) clock, m."""
        from scipy.interpolate import CubicSpline

        t = np.asarray(t_gps_s, dtype=np.float64) - self.t_gps_s[0]
        tk = self.t_gps_s - self.t_gps_s[0]
        return (CubicSpline(tk, self.rac_m, axis=0)(t),
                CubicSpline(tk, self.clk_m, axis=0)(t))

    def sisre_m(self) -> FloatArray:
        """(K, S) global-average SISRE, √((0.98 δR − δclk)² + (δA² + δC²) / 49), m
        (its mean square is ``sisre_sigma_m²``)."""
        r, a, c = self.rac_m[..., 0], self.rac_m[..., 1], self.rac_m[..., 2]
        return np.sqrt((SISRE_WEIGHT_RADIAL * r - self.clk_m) ** 2
                       + SISRE_WEIGHT_ALONG_CROSS**2 * (a**2 + c**2))


def orbit_clock_errors(t_start_gps_s: float, t_end_gps_s: float, n_sat: int,
                       cfg: GnssConfig, rng: np.random.Generator) -> OrbitClockErrors:
    """Broadcast orbit and clock errors over [start, end] for ``n_sat`` satellites.

    Radial, along-track, cross-track and clock components are independent first-order
    Gauss-Markov processes with τ = ``sisre_tau_s``, sampled exactly at knots
    :data:`SISRE_KNOT_S` apart and interpolated by a cubic spline, so the errors are as
    smooth
    as broadcast orbits and clocks are (a first-order process at the 4 Hz epochs would
    put 0.6·√(2·0.25/3600) = 7 mm of white increments into every time-differenced
    phase).  σ_A = σ_C = ``orbit_along_cross_ratio`` σ_R, σ_clk = σ_R, and σ_R is set so
    that the SISRE of :meth:`OrbitClockErrors.sisre_m` has rms ``sisre_sigma_m``:
    σ_R = σ / √(0.98² + 1 + 2 ratio² / 49).
    """
    k0 = np.floor(t_start_gps_s / SISRE_KNOT_S) - 1
    k1 = np.ceil(t_end_gps_s / SISRE_KNOT_S) + 1
    t = SISRE_KNOT_S * np.arange(k0, k1 + 1)
    ratio = cfg.orbit_along_cross_ratio
    s_r = cfg.sisre_sigma_m / np.sqrt(SISRE_WEIGHT_RADIAL**2 + 1.0
                                      + 2.0 * (SISRE_WEIGHT_ALONG_CROSS * ratio) ** 2)
    comp = [gauss_markov(child_rng(rng, name), t.size, SISRE_KNOT_S, s, cfg.sisre_tau_s,
                         n_sat)
            for name, s in (("orbit_radial", s_r), ("orbit_along", ratio * s_r),
                            ("orbit_cross", ratio * s_r), ("clock", s_r))]
    return OrbitClockErrors(t, np.stack(comp[:3], axis=-1), comp[3])


def rac_to_ecef(r_e_m: FloatArray, v_e_mps: FloatArray, rac: FloatArray) -> FloatArray:
    """Radial / along-track / cross-track vectors (N, 3) of satellites at ECEF position
    and ECEF-relative velocity (N, 3) as ECEF vectors (the inertial velocity sets the
    orbit plane)."""
    v_i = v_e_mps + np.cross(np.array([0.0, 0.0, OMEGA_IE_RPS]), r_e_m)
    e_r = r_e_m / np.linalg.norm(r_e_m, axis=-1, keepdims=True)
    e_c = np.cross(r_e_m, v_i)
    e_c /= np.linalg.norm(e_c, axis=-1, keepdims=True)
    e_a = np.cross(e_c, e_r)
    return rac[:, :1] * e_r + rac[:, 1:2] * e_a + rac[:, 2:] * e_c


# --- geometry --------------------------------------------------------------------------


def _elevations(motion: AntennaMotion, r_s: FloatArray) -> tuple[FloatArray, ...]:
    """(E, S) local elevation, azimuth and antenna-frame elevation, rad."""
    d = r_s - motion.r_ea_e_m[:, None, :]
    u_e = d / np.linalg.norm(d, axis=-1, keepdims=True)
    u_n = np.einsum("eij,esj->esi", C_ne(motion.lat_rad, motion.lon_rad), u_e)
    el = np.arcsin(np.clip(-u_n[..., 2], -1.0, 1.0))
    az = np.mod(np.arctan2(u_n[..., 1], u_n[..., 0]), 2.0 * np.pi)
    u_b = np.einsum("eji,esj->esi", motion.C_nb, u_n)
    el_a = np.arcsin(np.clip(-u_b[..., 2], -1.0, 1.0))
    return el, az, el_a


def visible_mask(el_rad: npt.ArrayLike, el_antenna_rad: npt.ArrayLike,
                 cfg: GnssConfig) -> BoolArray:
    """Airframe masking: visible where both elevations clear their masks (NaN: not)."""
    el = np.asarray(el_rad)
    ea = np.asarray(el_antenna_rad)
    with np.errstate(invalid="ignore"):
        return np.asarray((el >= np.deg2rad(cfg.elev_mask_local_deg))
                          & (ea >= np.deg2rad(cfg.elev_mask_antenna_deg)))


def track_mask(visible: npt.ArrayLike, delay_epochs: int) -> BoolArray:
    """Tracked epochs from visibility: a run of visible epochs starting at k > 0 is
    tracked from k + delay_epochs on; a run starting at epoch 0 from 0.  (E, S) bool."""
    vis = np.asarray(visible, dtype=bool)
    e = vis.shape[0]
    # epochs since the start of the current visible run (0 at its first epoch)
    idx = np.arange(e)[:, None]
    start = np.where(vis & ~np.vstack([np.zeros((1, *vis.shape[1:]), bool), vis[:-1]]), idx, -1)
    start = np.maximum.accumulate(np.where(vis, start, -1), axis=0)
    run_start = np.where(vis, start, -1)
    # runs that began at epoch 0 are tracked at once
    age = idx - run_start
    return np.asarray(vis & ((run_start == 0) | (age >= delay_epochs)))


# --- the simulation --------------------------------------------------------------------


def simulate_gnss(clock: ClockTruth, motion: AntennaMotion, eph: pd.DataFrame,
                  iono_alpha: npt.ArrayLike, iono_beta: npt.ArrayLike, cfg: GnssConfig,
                  rng: np.random.Generator) -> tuple[pd.DataFrame, pd.DataFrame, GnssTruth]:
    """Raw L1 C/A observations of a moving receiver.

    Args:
        clock: the receiver clock on the epoch grid (its ``t_tag_s`` are the tags).
        motion: the antenna's motion at the true times ``t_tag_s − bias_s``.
        eph: the truth ephemeris (:func:`truth_ephemeris`: one record per satellite).
        iono_alpha, iono_beta: (4,) broadcast Klobuchar coefficients.
        cfg: receiver figures.
        rng: the GNSS generator (children are drawn from it by name).
    Returns:
        (obs, epochs, truth): :data:`~mavpost.log.GNSS_OBS` rows sorted by (time, sat),
        :data:`~mavpost.log.EPOCHS` rows (one per epoch, also those without satellites),
        and :class:`GnssTruth`.
    """
    t_tag = clock.t_tag_s
    t_true = motion.t_gps_s
    n_e = t_tag.size
    sats = tuple(f"G{p:02d}" for p in cfg.prns)
    n_s = len(sats)
    dt = 1.0 / cfg.rate_hz

    # satellite states on the (E, S) grid
    eph_sats = eph["sat"].astype(str).to_numpy()
    col_row = np.array([int(np.flatnonzero(eph_sats == s)[0]) if s in eph_sats else -1
                        for s in sats], dtype=np.int64)
    has = col_row >= 0
    r_s = np.full((n_e, n_s, 3), np.nan)
    clk = np.full((n_e, n_s), np.nan)
    clk_dot = np.full((n_e, n_s), np.nan)
    cols = np.flatnonzero(has)
    rho = np.full((n_e, n_s), np.nan)
    rho_dot = np.full((n_e, n_s), np.nan)
    sisre_range = np.full((n_e, n_s), np.nan)   # broadcast-minus-true range error
    h = RANGE_RATE_STEP_S
    errors = orbit_clock_errors(float(t_true.min()) - h, float(t_true.max()) + h, n_s, cfg,
                                child_rng(rng, "orbit_clock"))
    if cols.size:
        q_sat = np.repeat(np.array(sats)[cols][None, :], n_e, axis=0).ravel()
        q_t = np.repeat(t_true[:, None], cols.size, axis=1).ravel()
        q_r = np.repeat(motion.r_ea_e_m[:, None, :], cols.size, axis=1).reshape(-1, 3)
        q_v = np.repeat(motion.v_ea_e_mps[:, None, :], cols.size, axis=1).reshape(-1, 3)
        q_rows = np.repeat(col_row[cols][None, :], n_e, axis=0).ravel()

        def true_states(dt_s: float) -> tuple[SatStates, FloatArray, FloatArray, FloatArray]:
            """Broadcast state at transmission for reception at t_true + dt_s (receiver
            moved along its velocity), the true position (broadcast + orbit error), the
            receiver position and the clock error (m)."""
            r_q = q_r + dt_s * q_v
            st_q = satellite_states(eph, q_sat, q_t + dt_s, r_q, rows=q_rows)
            rac, dclk = errors.at(t_true + dt_s)
            dr = rac_to_ecef(st_q.r_e_m, st_q.v_e_mps, rac[:, cols].reshape(-1, 3))
            return st_q, st_q.r_e_m + dr, r_q, dclk[:, cols].ravel()

        st, r_tr, _, dclk_m = true_states(0.0)
        r_bc = st.r_e_m
        tgd = group_delay_s(eph, q_rows, SIGNAL)
        r_s[:, cols] = r_tr.reshape(n_e, cols.size, 3)
        clk[:, cols] = (st.clk_s - tgd + dclk_m / C_MPS).reshape(n_e, cols.size)
        rho_bc = np.linalg.norm(r_bc - q_r, axis=1)
        rho[:, cols] = np.linalg.norm(r_tr - q_r, axis=1).reshape(n_e, cols.size)
        sisre_range[:, cols] = (rho_bc + dclk_m).reshape(n_e, cols.size) - rho[:, cols]
        # range rate: central difference of the light-time range over ±h (the receiver
        # moved along its velocity), consistent with ρ to ~1e-6 m/s; the satellite
        # clock rate likewise (its error process is linear between knots)
        ranges, clks = [], []
        for sgn in (1.0, -1.0):
            _, r_tr_h, r_h, dclk_h = true_states(sgn * h)
            ranges.append(np.linalg.norm(r_tr_h - r_h, axis=1))
            clks.append(dclk_h)
        rho_dot[:, cols] = ((ranges[0] - ranges[1]) / (2.0 * h)).reshape(n_e, cols.size)
        clk_dot[:, cols] = (st.clk_drift_sps + (clks[0] - clks[1]) / (2.0 * h * C_MPS)
                            ).reshape(n_e, cols.size)
    with np.errstate(invalid="ignore"):
        el, az, el_a = _elevations(motion, r_s)

    visible = visible_mask(el, el_a, cfg) & has[None, :]
    delay = int(np.ceil(cfg.reacq_delay_s * cfg.rate_hz - 1e-9))
    tracked = track_mask(visible, delay)

    # atmosphere (defined above −10° elevation; NaN below)
    lat = motion.lat_rad[:, None]
    with np.errstate(invalid="ignore"):
        up = el > np.deg2rad(-10.0)
    el_c = np.where(up, el, np.deg2rad(10.0))
    klob = klobuchar_delay(iono_alpha, iono_beta, lat, motion.lon_rad[:, None], el_c,
                           np.where(up, az, 0.0), t_true[:, None])
    g_iono = gauss_markov2(child_rng(rng, "iono"), n_e, dt, cfg.iono_random_rel_sigma,
                           cfg.iono_random_tau_s, n_s)
    iono = np.where(up, klob * (cfg.iono_klobuchar_scale + g_iono), np.nan)
    tropo = np.where(up, cfg.tropo_scale * saastamoinen_delay(
        lat, motion.h_m[:, None], el_c, t_gps_s=t_true[:, None]), np.nan)
    iono_dot = np.gradient(iono, dt, axis=0) if n_e > 1 else np.zeros_like(iono)
    # carrier-phase wind-up of the antenna turning with the airframe, and its rate
    windup = np.zeros((n_e, n_s))
    if cfg.phase_windup and cols.size:
        windup[:, cols] = phase_windup_cyc(r_s[:, cols], motion.r_ea_e_m, t_true,
                                           motion.C_nb, motion.lat_rad, motion.lon_rad)
    windup_dot: FloatArray = (np.asarray(np.gradient(windup, dt, axis=0)) if n_e > 1
                              else np.zeros_like(windup))
    tropo_dot = np.gradient(tropo, dt, axis=0) if n_e > 1 else np.zeros_like(tropo)

    # noise processes, each on its own stream, on the full grid
    mp_code = gauss_markov(child_rng(rng, "mp_code"), n_e, dt, cfg.code_mp_sigma_m,
                           cfg.code_mp_tau_s, n_s)
    mp_phase = gauss_markov(child_rng(rng, "mp_phase"), n_e, dt, cfg.phase_mp_sigma_m,
                            cfg.phase_mp_tau_s, n_s)
    w_code = child_rng(rng, "code_noise").standard_normal((n_e, n_s))
    w_phase = child_rng(rng, "phase_noise").standard_normal((n_e, n_s))
    w_dop = child_rng(rng, "doppler_noise").standard_normal((n_e, n_s))
    w_cn0 = child_rng(rng, "cn0_noise").standard_normal((n_e, n_s))
    cn0_fading = gauss_markov(child_rng(rng, "cn0_fading"), n_e, dt, cfg.cn0_fading_sigma_db,
                              cfg.cn0_fading_tau_s, n_s)
    r_slip = child_rng(rng, "slips")
    slip_n = r_slip.poisson(cfg.slip_rate_per_s * dt, (n_e, n_s))
    mag = r_slip.integers(1, cfg.slip_max_cycles + 1, (n_e, n_s))
    sign = np.where(r_slip.random((n_e, n_s)) < 0.5, -1, 1)
    slip_cyc = mag * sign
    lli_draw = child_rng(rng, "lli").random((n_e, n_s)) < cfg.lli_probability
    amb_off = child_rng(rng, "ambiguity").integers(
        -cfg.ambiguity_offset_max_cyc, cfg.ambiguity_offset_max_cyc + 1, (n_e, n_s))

    with np.errstate(invalid="ignore"):
        sin_el = np.sin(np.maximum(el, np.deg2rad(1.0)))
    c_clk = C_MPS * (clock.bias_s[:, None] - clk)
    common = rho + c_clk + tropo
    pr = common + iono + mp_code + cfg.code_sigma_zenith_m / sin_el * w_code
    phase_m = common - iono + mp_phase + cfg.phase_sigma_m * w_phase + LAMBDA_L1_M * windup
    f_rcv = clock.interval_frequency_sps()[:, None]   # what the carrier NCO saw
    dop_mps = -(rho_dot + C_MPS * (f_rcv - clk_dot) - iono_dot + tropo_dot
                + LAMBDA_L1_M * windup_dot) + cfg.doppler_sigma_mps * w_dop

    # locks, ambiguities and slips (a Python loop over satellites and their locks only)
    amb = np.zeros((n_e, n_s), dtype=np.int64)
    lli = np.zeros((n_e, n_s), dtype=np.uint8)
    slip_rows: list[tuple[float, str, int, bool, str]] = []
    for j in range(n_s):
        tr = tracked[:, j]
        if not tr.any():
            continue
        starts = np.flatnonzero(tr & ~np.concatenate([[False], tr[:-1]]))
        ends = np.flatnonzero(tr & ~np.concatenate([tr[1:], [False]])) + 1
        for i, (s, e) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
            # start the phase at the (noise-free) code, within a random integer
            n0 = int(np.rint(2.0 * iono[s, j] / LAMBDA_L1_M)) + int(amb_off[s, j])
            steps = np.zeros(e - s, dtype=np.int64)
            ev = slip_n[s + 1:e, j] > 0
            steps[1:] = np.where(ev, slip_cyc[s + 1:e, j], 0)
            amb[s:e, j] = n0 + np.cumsum(steps)
            if s > 0 and i == 0:  # first lock after the start: a new lock, no slip
                slip_rows.append((float(t_tag[s]), sats[j], 0, False, "acquisition"))
            elif s > 0:  # re-acquisition after a loss of lock: a slip by definition
                slip_rows.append((float(t_tag[s]), sats[j], 0, bool(lli_draw[s, j]),
                                  "reacquisition"))
                lli[s, j] |= LLI_LOSS_OF_LOCK if lli_draw[s, j] else 0
            for k in (np.flatnonzero(ev) + s + 1).tolist():
                slip_rows.append((float(t_tag[k]), sats[j], int(slip_cyc[k, j]),
                                  bool(lli_draw[k, j]), "poisson"))
                if lli_draw[k, j]:
                    lli[k, j] |= LLI_LOSS_OF_LOCK
    for i, (t_rel, prn, cyc) in enumerate(cfg.forced_slips):
        j = cfg.prns.index(prn)
        tr = tracked[:, j]
        k_ok = np.flatnonzero((t_tag >= t_tag[0] + t_rel - 1e-9) & tr
                              & np.concatenate([[False], tr[:-1]]))
        if not k_ok.size:
            raise ConfigError(f"gnss.forced_slips[{i}]: {sats[j]} is not tracked in lock at "
                              f"or after {t_rel:g} s; choose another time or satellite")
        k = int(k_ok[0])
        end = k + int(np.argmin(np.concatenate([tr[k:], [False]])))
        amb[k:end, j] += int(cyc)
        slip_rows.append((float(t_tag[k]), sats[j], int(cyc), False, "forced"))
    cp_cyc = phase_m / LAMBDA_L1_M + amb

    cn0 = cfg.cn0_zenith_dbhz - cfg.cn0_horizon_loss_db * (1.0 - np.sin(
        np.where(np.isfinite(el_a), el_a, 0.0))) + cn0_fading + cfg.cn0_sigma_dbhz * w_cn0

    ee, ss = np.nonzero(tracked)            # row-major: sorted by epoch, then PRN
    obs = GNSS_OBS.make({
        "t_gps_s": t_tag[ee],
        "sat": np.array(sats)[ss],
        "signal": np.full(ee.size, SIGNAL),
        "pr_m": pr[ee, ss],
        "cp_cyc": cp_cyc[ee, ss],
        "dop_hz": dop_mps[ee, ss] / LAMBDA_L1_M,
        "cn0_dbhz": cn0[ee, ss],
        "lli": lli[ee, ss],
        "ssi": np.clip(np.floor(cn0[ee, ss] / 6.0), 1, 9).astype(np.uint8),
        "freq_hz": np.full(ee.size, F_L1_HZ),
    })
    epochs = EPOCHS.make({
        "t_gps_s": t_tag,
        "flag": np.zeros(n_e, dtype=np.uint8),
        "n_sat": tracked.sum(axis=1).astype(np.int32),
    })
    slips = pd.DataFrame(slip_rows, columns=["t_gps_s", "sat", "cycles", "lli", "kind"])
    slips = slips.sort_values(["t_gps_s", "sat"], kind="stable").reset_index(drop=True)
    truth = GnssTruth(
        epoch_t_tag_s=t_tag, epoch_t_true_s=t_true, sats=sats, tracked=tracked,
        visible=visible, elev_rad=el, el_antenna_rad=el_a,
        obs_range_m=rho[ee, ss], obs_range_rate_mps=rho_dot[ee, ss], obs_iono_m=iono[ee, ss],
        obs_tropo_m=tropo[ee, ss], obs_mp_code_m=mp_code[ee, ss],
        obs_mp_phase_m=mp_phase[ee, ss], obs_amb_cyc=amb[ee, ss], obs_sat_clk_s=clk[ee, ss],
        obs_windup_cyc=windup[ee, ss], obs_sisre_range_m=sisre_range[ee, ss],
        obs_sat_r_e_m=r_s[ee, ss], obs_cn0_fading_db=cn0_fading[ee, ss],
        obs_epoch=ee.astype(np.int64), obs_col=ss.astype(np.int64), slips=slips,
        eph_rows=col_row, orbit_clock=errors)
    return obs, epochs, truth


def epoch_grid(t_start_gps_s: float, t_end_gps_s: float, rate_hz: float,
               margin_s: float = 0.002) -> FloatArray:
    """Receiver epoch tags: whole multiples of 1/rate with [start + margin, end − margin]
    (the margin keeps the true sampling instants, ≤ 1 ms off, inside the trajectory)."""
    k0 = int(np.ceil((t_start_gps_s + margin_s) * rate_hz - 1e-9))
    k1 = int(np.floor((t_end_gps_s - margin_s) * rate_hz + 1e-9))
    return np.arange(k0, k1 + 1, dtype=np.float64) / rate_hz


# --- start-time search ------------------------------------------------------------------


@dataclass(frozen=True)
class VisibilityScan:
    """Satellites visible and tracked along a flight for many candidate start times.

    Attributes:
        start_gps_s: (K,) candidate start times.
        t_rel_s: (J,) flight sample times relative to the start (regular).
        n_visible: (K, J) satellites visible (airframe masking).
        n_tracked: (K, J) satellites tracked (visibility with the re-acquisition delay
            of :func:`track_mask`, rounded up to the sample spacing).
    """

    start_gps_s: FloatArray
    t_rel_s: FloatArray
    n_visible: IntArray
    n_tracked: IntArray


def scan_start_times(eph: pd.DataFrame, t_rel_s: npt.ArrayLike, lat_rad: npt.ArrayLike,
                     lon_rad: npt.ArrayLike, h_m: npt.ArrayLike, C_nb: npt.ArrayLike,
                     start_gps_s: npt.ArrayLike, cfg: GnssConfig) -> VisibilityScan:
    """Count visible and tracked satellites along a flight shifted to each start time.

    The flight's shape does not depend on its start time, so one trajectory, sampled at
    ``t_rel_s`` (regular), is moved through the day.  Satellites are evaluated once on
    the union of all sample times when the candidates are a whole number of sample
    spacings apart (else per candidate); no light time (a 70 ms shift moves elevations
    by < 0.001°); the ephemeris is selected per time as a receiver would.

    Args:
        eph: broadcast ephemeris (all records of the day).
        t_rel_s: (J,) flight sample times from the start, s, regular (e.g. 2 Hz).
        lat_rad, lon_rad, h_m: (J,) IMU position (the lever arm is negligible here).
        C_nb: (J, 3, 3) attitude.
        start_gps_s: (K,) candidate start times, GPS s.
        cfg: receiver figures (PRNs, masks, re-acquisition delay).
    """
    t_rel = np.asarray(t_rel_s, dtype=np.float64)
    starts = np.asarray(start_gps_s, dtype=np.float64)
    step = float(t_rel[1] - t_rel[0]) if t_rel.size > 1 else 1.0
    t0 = float(starts.min() + t_rel.min())
    n_grid = int(np.ceil((starts.max() + t_rel.max() - t0) / step)) + 1
    grid = t0 + step * np.arange(n_grid)
    sats = np.array([f"G{p:02d}" for p in cfg.prns])
    r_sat = np.full((grid.size, sats.size, 3), np.nan)
    for j, s in enumerate(sats):
        rows = select_ephemeris(eph, np.full(grid.size, s), grid)
        r_sat[:, j] = sat_pos_vel_clk(eph, rows, grid).r_e_m
    r_rcv = ecef_from_lla(lat_rad, lon_rad, h_m)                      # (J, 3)
    C_ne_j = C_ne(lat_rad, lon_rad)                                    # (J, 3, 3)
    C_bn_j = np.swapaxes(np.asarray(C_nb, dtype=np.float64), -1, -2)
    C_be = np.einsum("jik,jkl->jil", C_bn_j, C_ne_j)
    m_loc = np.sin(np.deg2rad(cfg.elev_mask_local_deg))
    m_ant = np.sin(np.deg2rad(cfg.elev_mask_antenna_deg))
    delay = int(np.ceil(cfg.reacq_delay_s / step - 1e-9))
    n_vis = np.zeros((starts.size, t_rel.size), dtype=np.int64)
    n_trk = np.zeros((starts.size, t_rel.size), dtype=np.int64)
    for k, t_s in enumerate(starts):
        gi = np.rint((t_s + t_rel - t0) / step).astype(np.int64)
        if np.max(np.abs(grid[gi] - (t_s + t_rel))) > 1e-6:
            rs = np.stack([sat_pos_vel_clk(eph, select_ephemeris(
                eph, np.full(t_rel.size, s), t_s + t_rel), t_s + t_rel).r_e_m
                for s in sats], axis=1)
        else:
            rs = r_sat[gi]
        d = rs - r_rcv[:, None, :]                                    # (J, S, 3)
        u = d / np.linalg.norm(d, axis=-1, keepdims=True)
        up_n = -np.einsum("ji,jsi->js", C_ne_j[:, 2, :], u)
        up_b = -np.einsum("ji,jsi->js", C_be[:, 2, :], u)
        with np.errstate(invalid="ignore"):
            vis = (up_n >= m_loc) & (up_b >= m_ant)
        n_vis[k] = vis.sum(axis=1)
        n_trk[k] = track_mask(vis, delay).sum(axis=1)
    return VisibilityScan(starts, t_rel, n_vis, n_trk)
