"""The loosely-coupled GNSS/INS filter (``--filter loose``): :func:`run_loose`.

The same error-state INS core as the tightly-coupled filter (compiled propagation of
:mod:`mavpost.fusion.errormodel`, scalar Joseph updates with χ² gating of
:mod:`mavpost.fusion.closedloop`, closed-loop feedback), aided by a receiver's
position/velocity solution instead of the raw ranges.

**States.**  The 20-state layout of :mod:`mavpost.fusion.states` *without its clock
states*: a receiver solution has its clock solved already, so CLK and DRIFT carry no
variance and no process noise and stay zero — 18 estimated states (position, velocity,
attitude, gyro and accelerometer biases, gyro drift).  The solution has no clock
columns.

**Aiding**, in this order (:func:`receiver_fixes`): an RTKLIB ``.pos`` given among the
inputs (the reader puts it in ``log.reference``; its ``sdn/sde/sdu`` and velocity σ
columns), the receiver solution the readers put in ``log.receiver_pvt`` (PX4
``vehicle_gps_position``/``sensor_gps``, ArduPilot GPS, ROS NavSatFix, u-blox NAV-PVT;
σ from its ``h_acc_m``/``v_acc_m`` fields), or, when only raw measurements exist,
mavpost's own SPP with TDCP (or Doppler) velocity (:func:`mavpost.gnss.pipeline.
gnss_solution`, with its σ; each epoch carries the carrier-phase velocity of the
interval that ends there, the *mean* over that interval).  Where a source gives no
accuracy the documented defaults below are used: a standalone single-frequency
receiver's 2.5 m horizontal and 5 m vertical position 1σ and 0.2 m/s horizontal,
0.3 m/s vertical velocity 1σ (typical receiver datasheet figures, CEP 2.5 m).

**Measurements**: the antenna position (three NED components, lever arm through the
attitude: δr_a = δr + δψ × l_n + δv Δt_x, :func:`mavpost.fusion.measurements.
antenna_rows`) and, where given, the antenna velocity v + Ĉ(ω × l) (δv + δψ × v_l,
:func:`mavpost.fusion.measurements.velocity_rows`).  A receiver's position error is
correlated over tens of seconds (multipath, atmosphere), so the position updates
inflate the variance by 2τ/Δt (τ = ``code_multipath_tau_s``, Δt the interval of the
solutions) like the tightly-coupled filter's code; the gate uses the single-epoch
variance, so a jump of a few σ is still rejected.  Velocities are treated as white.
An interval's mean velocity (mavpost's own carrier-phase velocity) is compared with the
INS's mean velocity over the same interval (the stored samples, carried forward by the
closed-loop corrections made since), not with the velocity at the epoch: a walker's
steps or an accelerating aircraft make the two differ by a·Δt/2, several times the
measurement's σ.  **Re-opening:** an axis the gate has rejected for ``RELOCK_S`` = 2 s
without a break means the filter, not the receiver, is off (a gate never lets a filter
that has drifted come back): that block's covariance is re-opened to the misfit, the
measurement used, and the echo counts it (``relocks``).
**Unobservable yaw.**  A yaw error shows in the aiding only through a horizontal
acceleration the aiding resolves and that exceeds the filter's own specific-force
uncertainty (:func:`_yaw_observable`); in hover, at rest or in straight flight the
linearised model would still turn the tilt's and the accelerometer bias's misfit into
yaw corrections and shrink the yaw σ while the yaw drifts with the z gyro's bias.  There
the updates *consider* the yaw and the z gyro bias (Schmidt: zero gain, Joseph form), so
their σ grows as the propagation says, up to 20° (beyond it the small-angle model fails
and the yaw is updated again); the echo counts those epochs
(``yaw_unobservable_epochs``).

**Alignment** (:func:`align_loose`). A rest period at the start (median aided speed of 5
solutions below 0.5 m/s for at least 2 s): levelling and gyro biases from it (the bias
1σ from the scatter of the period's 1 s rate means, which holds a hand's motion); the
heading is unknown and kept out of the covariance (horizontal aiding weighted as if off
by the speed) until it is found by matching the INS's horizontal velocity changes,
integrated over windows of 1 s, with the receiver's: the heading error δ is the angle
that turns Σ Δv_ins onto Σ Δv_gnss (atan2 of the summed cross and dot products), taken
once |Σ Δv_ins·Δv_gnss| exceeds 5 m²/s², with 1σ σ_Δv / √(Σ |Δv_ins|²) (at least 2°),
σ_Δv the larger of the receiver's and the scatter of the matched changes about the fit
(the INS's tilt errors and a handheld's sway are in it); velocity and position then
restart from that solution, and the tilt σ widens by the accelerometer's turn-on bias /
g (the tilt took up part of the misfit meanwhile). This needs horizontal accelerations,
not a forward-looking body axis, so it holds for copters flying sideways and IMUs
mounted any way about the vertical. A log without such manoeuvres keeps no heading (yaw
NaN): roll, pitch, velocity and position are still estimated; but from the start of
motion until the heading is found the solution gives no horizontal velocity (it follows
a guessed yaw, aided only as well as the speed). Without a rest period the filter starts
at the first solution above that speed: the IMU's mean specific force is matched to the
one the receiver's acceleration implies (f_n = a_n − g_n; a bank in a coordinated turn
and any mounting of the IMU come out of it), and the body x axis is turned as near to
the course as that allows. Positions without velocity (ROS NavSatFix) give the speed and
course by a straight-line fit over ±2 s.

**Outages** (``outages``, s from the log start) withhold the aiding as in the
tightly-coupled filter (``aiding`` column 0).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy.special import chdtri

from mavpost.errors import DataError
from mavpost.fusion import errormodel as em
from mavpost.fusion.closedloop import (
    GatedOutcome,
    Records,
    apply_correction,
    gated_updates,
    heating_rate_degc_per_s,
    process_noise,
    rate_noise,
    solution_table,
)
from mavpost.fusion.config import FilterConfig
from mavpost.fusion.filter import COV_DT_S, FilterResult
from mavpost.fusion.measurements import antenna_rows, velocity_rows
from mavpost.fusion.states import ATT, BA, BG, CLK, DRIFT, GDRIFT, POS, VEL, StateLayout
from mavpost.geo.frames import C_ne as C_ne_of
from mavpost.geo.frames import ecef_from_lla, lla_from_ecef
from mavpost.geo.rotations import C_from_euler, C_from_quat, euler_from_quat, quat_from_C
from mavpost.ins import strapdown as sd
from mavpost.ins.alignment import level
from mavpost.log import IMU_ACC, IMU_GYRO, FlightLog, NavSolution

FloatArray = npt.NDArray[np.float64]

DEFAULT_POS_SIGMA_M = (2.5, 2.5, 5.0)
"""N, E, D position 1σ of a receiver solution that gives no accuracy, m."""
DEFAULT_VEL_SIGMA_MPS = (0.2, 0.2, 0.3)
"""N, E, D velocity 1σ of a receiver solution that gives none, m/s."""
REST_SPEED_MPS = 0.5
MIN_REST_S = 2.0
AIDING_SOURCES = ("auto", "pos", "receiver", "spp")
HEADING_WINDOW_S = 1.0
"""Velocity changes are matched over windows of at least this length."""
HEADING_MATCH_M2PS2 = 5.0
"""|Σ Δv_ins · Δv_gnss| (m²/s²) of matched velocity changes before the heading is
taken: its 1σ is then about σ_Δv / √5, 7° with 0.2 m/s receiver velocities."""
MIN_HEADING_SIGMA_DEG = 2.0
PRE_HEADING_S = 2.0
"""Before the heading is known, positions are weighted as if off by speed × 2 s."""
RELOCK_S = 2.0
"""A position or velocity axis the gate has rejected for this long without a break means
the filter, not the receiver, is off: that block's covariance is re-opened to the misfit
and the measurement used (counted in the echo as ``relocks``)."""


@dataclass(frozen=True, eq=False)
class ReceiverFixes:
    """Receiver position/velocity solutions of the antenna, one row per epoch.

    Attributes:
        t_gps_s: (K,) solution times, GPS time.
        r_e_m: (K, 3) antenna position, ECEF, m.
        v_n_mps: (K, 3) antenna velocity, NED, m/s; NaN where the source gives none.
        pos_sigma_m: (K, 3) position 1σ north, east, down, m.
        vel_sigma_mps: (K, 3) velocity 1σ, m/s.
        source: what the solutions are (for the echo and messages).
        sigma_from: where the σ came from.
        vel_t0_s: (K,) where the velocity of a row is the mean over [vel_t0_s, t]
            (mavpost's carrier-phase velocity of the interval that ends at the epoch);
            None for instantaneous velocities.
    """

    t_gps_s: FloatArray
    r_e_m: FloatArray
    v_n_mps: FloatArray
    pos_sigma_m: FloatArray
    vel_sigma_mps: FloatArray
    source: str
    sigma_from: str
    vel_t0_s: FloatArray | None = None

    def speed_course(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(K,) horizontal speed m/s, course rad and (K, 3) velocity NED: the logged
        velocity, else a straight-line fit of the positions over ±2 s."""
        v = self.v_n_mps.copy()
        miss = ~np.all(np.isfinite(v), axis=1)
        if miss.any() and self.t_gps_s.size >= 3:
            r0 = self.r_e_m[0]
            C = C_ne_of(*[float(a) for a in lla_from_ecef(r0)[:2]])
            p_n = (self.r_e_m - r0) @ C.T
            t = self.t_gps_s
            for k in np.flatnonzero(miss):
                near = np.abs(t - t[k]) <= 2.0
                if near.sum() >= 3:
                    tt = t[near] - t[k]
                    A = np.stack([tt, np.ones_like(tt)], axis=1)
                    v[k] = np.linalg.lstsq(A, p_n[near], rcond=None)[0][0]
        return np.hypot(v[:, 0], v[:, 1]), np.arctan2(v[:, 1], v[:, 0]), v


def _fixes_from_table(t: FloatArray, lat: FloatArray, lon: FloatArray, h: FloatArray,
                      v: FloatArray, s_pos: FloatArray, s_vel: FloatArray, source: str,
                      sigma_from: str) -> ReceiverFixes:
    ok = np.isfinite(t) & np.isfinite(lat) & np.isfinite(lon) & np.isfinite(h)
    order = np.argsort(t[ok], kind="stable")
    r = np.asarray(ecef_from_lla(lat[ok], lon[ok], h[ok])).reshape(-1, 3)
    s_pos = np.where(np.isfinite(s_pos) & (s_pos > 0), s_pos, np.asarray(DEFAULT_POS_SIGMA_M))
    s_vel = np.where(np.isfinite(s_vel) & (s_vel > 0), s_vel,
                     np.asarray(DEFAULT_VEL_SIGMA_MPS))
    t_ok = t[ok][order]
    keep = np.concatenate([[True], np.diff(t_ok) > 1e-4]) if t_ok.size else np.ones(0, bool)
    pick = order[keep]
    return ReceiverFixes(t_ok[keep], r[pick], v[ok][pick], s_pos[ok][pick], s_vel[ok][pick],
                         source, sigma_from)


def _cols(tab: pd.DataFrame, names: Sequence[str]) -> FloatArray:
    return np.stack([tab[c].to_numpy(np.float64) if c in tab else np.full(len(tab), np.nan)
                     for c in names], axis=1)


def _from_solution(sol: NavSolution, source: str) -> ReceiverFixes:
    tab = sol.table
    return _fixes_from_table(
        tab["t_gps_s"].to_numpy(np.float64), tab["lat_rad"].to_numpy(np.float64),
        tab["lon_rad"].to_numpy(np.float64), tab["h_m"].to_numpy(np.float64),
        _cols(tab, ["vn_mps", "ve_mps", "vd_mps"]),
        _cols(tab, ["pn_sigma_m", "pe_sigma_m", "pd_sigma_m"]),
        _cols(tab, ["vn_sigma_mps", "ve_sigma_mps", "vd_sigma_mps"]), source,
        "the solution's own σ columns (defaults where absent)")


def receiver_fixes(log: FlightLog, config: FilterConfig, source: str = "auto"
                   ) -> ReceiverFixes:
    """The receiver solutions the loose filter is aided with (module docstring).

    Args:
        source: ``auto`` (a ``.pos`` among the inputs, else the log's receiver
            solution, else mavpost's SPP), ``pos``, ``receiver`` or ``spp``.
    Raises:
        DataError: the chosen source is absent, or no source at all.
    """
    ref = log.reference
    has_pos = ref is not None and "rtklib_q" in ref.table.columns
    has_rx = log.receiver_pvt is not None and len(log.receiver_pvt) > 0
    has_raw = (log.gnss_obs is not None and len(log.gnss_obs) > 0
               and log.ephemeris is not None)
    if source == "auto":
        source = "pos" if has_pos else "receiver" if has_rx else "spp" if has_raw else ""
    if source == "pos":
        if not has_pos:
            raise DataError("no RTKLIB .pos solution among the inputs; give the .pos file "
                            "or choose another aiding source")
        assert ref is not None
        fx = _from_solution(ref, f"RTKLIB solution {ref.name}")
    elif source == "receiver":
        if not has_rx:
            raise DataError("the log holds no receiver position solution; choose "
                            "another aiding source")
        p = log.receiver_pvt
        assert p is not None
        h_acc = p["h_acc_m"].to_numpy(np.float64) if "h_acc_m" in p else np.full(len(p), np.nan)
        v_acc = p["v_acc_m"].to_numpy(np.float64) if "v_acc_m" in p else np.full(len(p), np.nan)
        s_pos = np.stack([h_acc, h_acc, v_acc], axis=1)
        fx = _fixes_from_table(
            p["t_gps_s"].to_numpy(np.float64), p["lat_rad"].to_numpy(np.float64),
            p["lon_rad"].to_numpy(np.float64), p["h_m"].to_numpy(np.float64),
            _cols(p, ["vn_mps", "ve_mps", "vd_mps"]), s_pos, np.full((len(p), 3), np.nan),
            "the receiver's own solution in the log",
            "the receiver's accuracy fields" if np.isfinite(h_acc).any() else
            "defaults (the log gives no accuracy)")
    elif source == "spp":
        if not has_raw:
            raise DataError("the log has no raw GNSS observations with navigation data for "
                            "mavpost's own solution; give them or a receiver solution")
        from mavpost.fusion.gnss_input import model_config
        from mavpost.gnss.pipeline import GnssConfig
        from mavpost.gnss.spp import SppConfig

        fx = _spp_fixes(log, GnssConfig(spp=SppConfig(model=model_config(config))))
    elif source == "":
        raise DataError("the log has no receiver position solution, no RTKLIB .pos and no "
                        "raw GNSS observations: the loose filter has nothing to be aided "
                        "with")
    else:
        raise DataError(f"aiding source {source!r}: use one of {', '.join(AIDING_SOURCES)}")
    if fx.t_gps_s.size < 2:
        raise DataError(f"{fx.source}: fewer than two usable positions; the loose filter "
                        "needs a track")
    return fx


@dataclass
class Alignment:
    """Initial state of the loose filter (:func:`align_loose`).

    Attributes:
        x_nav: (NX,) strapdown state at ``t_nav``; sens: (11,) sensor states.
        sig0: (n,) initial 1σ of the error states (yaw 0 while the heading is unknown).
        i_start: first IMU sample propagated; t_nav: time of x_nav.
        kind: ``static`` or ``in-motion``; heading_known: yaw valid from the start.
        t_heading_gps_s: when the heading became valid (NaN: not yet).
    """

    x_nav: FloatArray
    sens: FloatArray
    sig0: FloatArray
    i_start: int
    t_nav: float
    kind: str
    heading_known: bool
    t_heading_gps_s: float


def align_loose(imu: pd.DataFrame, fx: ReceiverFixes, config: FilterConfig,
                lever: FloatArray, layout: StateLayout) -> Alignment:
    """Initial attitude, position and sensor states (module docstring).

    Raises:
        DataError: no rest period and the speed never exceeds ``heading_speed_mps``.
    """
    t_imu = imu["t_gps_s"].to_numpy(np.float64)
    speed, _, v = fx.speed_course()
    # moving: the median speed over 5 solutions above the rest speed (one noisy
    # velocity does not end the rest period)
    t_move = min(_first_motion(fx), float(t_imu[-1]) + 1.0)
    n = layout.n
    x_nav = np.zeros(sd.NX)
    sens = np.zeros(11)
    sig0 = np.zeros(n)
    sig0[POS] = fx.pos_sigma_m[0]
    sig0[BA] = config.acc_bias_mps2
    t_end = min(t_move - 1.0, float(t_imu[-1]))
    if t_end - t_imu[0] >= MIN_REST_S:
        rest = fx.t_gps_s <= t_end
        r0 = np.median(fx.r_e_m[rest], axis=0) if rest.any() else fx.r_e_m[0]
        lat0, lon0, _ = (float(a) for a in lla_from_ecef(r0))
        lv = level(imu, float(t_imu[0]), t_end, lat0)
        C0 = C_from_euler(lv.roll_rad, lv.pitch_rad, 0.0)
        r_b = r0 - C_ne_of(lat0, lon0).T @ (C0 @ lever)
        x_nav[0:3] = [float(a) for a in lla_from_ecef(r_b)]
        x_nav[6:10] = quat_from_C(C0)
        sens[0:3] = lv.gyro_bias_rps
        sig0[VEL] = 0.1
        tilt = config.acc_bias_mps2 / 9.81
        sig0[ATT] = (tilt, tilt, 0.0)
        sig0[BG] = np.hypot(math.hypot(lv.earth_rate_residual_rps, config.gyro_noise_rps_rthz
                                       / math.sqrt(max(t_end - t_imu[0], 1.0))),
                            _rest_rate_scatter(imu, float(t_imu[0]), t_end))
        dt0 = float(np.median(np.diff(t_imu[:100])))
        return Alignment(x_nav, sens, sig0, 0, float(t_imu[0]) - dt0, "static", False,
                         math.nan)
    fast = np.flatnonzero(speed > config.heading_speed_mps)
    if fast.size == 0:
        raise DataError(f"{fx.source}: the log starts in motion (no rest period of "
                        f"{MIN_REST_S:g} s to level on) and the ground speed never exceeds "
                        f"{config.heading_speed_mps:g} m/s, so there is no heading to start "
                        "from; lower heading_speed_mps in the [filter] section of --config")
    k = int(fast[0])
    C0 = _attitude_in_motion(imu, fx, v, k)
    lat0, lon0, _ = (float(a) for a in lla_from_ecef(fx.r_e_m[k]))
    r_b = fx.r_e_m[k] - C_ne_of(lat0, lon0).T @ (C0 @ lever)
    x_nav[0:3] = [float(a) for a in lla_from_ecef(r_b)]
    x_nav[3:6] = np.nan_to_num(v[k])
    x_nav[6:10] = quat_from_C(C0)
    i_start = int(np.searchsorted(t_imu, fx.t_gps_s[k], side="right"))
    t_nav = float(t_imu[i_start - 1]) if i_start > 0 else float(fx.t_gps_s[k])
    sig0[VEL] = fx.vel_sigma_mps[k] * 2.0
    sig0[ATT] = (math.radians(5.0), math.radians(5.0), math.radians(config.heading_sigma_deg))
    sig0[BG] = config.gyro_bias_rps
    return Alignment(x_nav, sens, sig0, i_start, t_nav, "in-motion", True,
                     float(fx.t_gps_s[k]))


YAW_WINDOW_S = 2.0
"""Horizontal accelerations are judged over the aiding of the last 2 s."""
MAX_CONSIDER_YAW_RAD = math.radians(20.0)
"""The yaw is considered (not updated) while unobservable only up to this 1σ: beyond it
the small-angle error model no longer holds and the yaw takes ordinary updates again."""


def _yaw_observable(fx: ReceiverFixes, v_fix: FloatArray, e: int, P: FloatArray) -> bool:
    """Whether the aiding at fix e can tell a yaw error: only a horizontal acceleration
    makes one visible (δv̇ = −δψ × f_n), and only an acceleration that the aiding
    resolves (above 3σ of its own velocity noise over :data:`YAW_WINDOW_S`) and that is
    larger than the filter's own horizontal specific-force uncertainty (g·σ_tilt plus
    the horizontal accelerometer-bias σ) — below that the misfit a yaw error would
    explain is the tilt's and the bias's, and a yaw update would be made of them.  In
    hover, at rest or in straight flight it is not observable."""
    t = fx.t_gps_s
    k = int(np.searchsorted(t, t[e] - YAW_WINDOW_S, side="right")) - 1
    if k < 0 or t[e] - t[k] < 0.5 * YAW_WINDOW_S:
        return False
    dv = v_fix[e, :2] - v_fix[k, :2]
    if not np.all(np.isfinite(dv)):
        return False
    dt = float(t[e] - t[k])
    a = math.hypot(float(dv[0]), float(dv[1])) / dt
    s_a = math.sqrt(float(fx.vel_sigma_mps[e, 0] ** 2 + fx.vel_sigma_mps[k, 0] ** 2)) / dt
    a_min = 9.81 * math.sqrt(max(P[6, 6] + P[7, 7], 0.0)) + math.sqrt(
        max(P[12, 12] + P[13, 13], 0.0))
    return a > 3.0 * s_a and a > a_min


def _first_motion(fx: ReceiverFixes) -> float:
    """GPS time at which the vehicle starts to move: the median aided speed over 5
    solutions above :data:`REST_SPEED_MPS` (inf: never)."""
    from scipy.ndimage import median_filter

    speed = fx.speed_course()[0]
    moving = np.flatnonzero(median_filter(np.nan_to_num(speed), size=5, mode="mirror")
                            > REST_SPEED_MPS)
    return float(fx.t_gps_s[moving[0]]) if moving.size else math.inf


def _rest_rate_scatter(imu: pd.DataFrame, t0: float, t1: float) -> FloatArray:
    """(3,) 1σ of the mean gyro rate over [t0, t1] from the scatter of its 1 s block means
    (σ of the blocks / √blocks): the sensor noise alone on a vehicle at rest, but a hand
    that holds a logger "still" turns it by degrees, and that motion, correlated over
    seconds, is in the mean the levelling takes for the gyro bias."""
    t = imu["t_gps_s"].to_numpy(np.float64)
    sel = (t >= t0) & (t <= t1)
    k = np.floor((t[sel] - t0) / 1.0).astype(np.int64)
    if k.size == 0 or k.max() < 2:
        return np.zeros(3)
    w = imu[IMU_GYRO].to_numpy(np.float64)[sel]
    cnt = np.bincount(k)
    sums = np.stack([np.bincount(k, w[:, i]) for i in range(3)], axis=1)[cnt > 0]
    means = sums / cnt[cnt > 0, None].astype(np.float64)
    return np.asarray(np.std(means, axis=0, ddof=1) / math.sqrt(means.shape[0]),
                      dtype=np.float64)


def _attitude_in_motion(imu: pd.DataFrame, fx: ReceiverFixes, v: FloatArray, k: int
                        ) -> FloatArray:
    """(3, 3) C_nb at fix k of a vehicle in motion: the mean specific force over ±0.5 s
    matched exactly to the one the receiver's acceleration implies (f_n = a_n − g_n,
    a_n the slope of the velocity over ±1 s), and the body x axis as near as that allows
    to the course over ground (:meth:`scipy.spatial.transform.Rotation.align_vectors`
    with the first pair weighted infinitely)."""
    from scipy.spatial.transform import Rotation

    t = fx.t_gps_s
    near = np.flatnonzero((np.abs(t - t[k]) <= 1.0) & np.all(np.isfinite(v), axis=1))
    a_n = (np.polyfit(t[near] - t[k], v[near], 1)[0] if near.size >= 3 else np.zeros(3))
    f_n = np.asarray(a_n, dtype=np.float64) - np.array([0.0, 0.0, 9.81])
    ti = imu["t_gps_s"].to_numpy(np.float64)
    sel = np.abs(ti - t[k]) <= 0.5
    f_b = imu[IMU_ACC].to_numpy(np.float64)[sel].mean(axis=0) if sel.any() else -f_n
    fwd_n = np.array([v[k, 0], v[k, 1], 0.0])
    rot, _ = Rotation.align_vectors(np.stack([f_n, fwd_n]),
                                    np.stack([f_b, np.array([1.0, 0.0, 0.0])]),
                                    weights=[np.inf, 1.0])
    return np.asarray(rot.as_matrix(), dtype=np.float64)


def _spp_fixes(log: FlightLog, cfg: Any) -> ReceiverFixes:
    """mavpost's SPP positions, each epoch carrying the carrier-phase velocity of the
    interval that ends there (the mean over the interval, :attr:`ReceiverFixes.vel_t0_s`);
    Doppler velocities, instantaneous, where there is no carrier phase."""
    from mavpost.gnss.pipeline import (
        gnss_solution,
        nav_solution_from,
        prepare_table,
        receiver_table,
        spp_log,
    )
    from mavpost.gnss.tdcp import velocity_tdcp_table

    vcfg = cfg.velocity_config()
    try:
        model, _ = cfg.model.resolve_iono(log.iono)
        table, slips = prepare_table(log, model, vcfg.slips)
        spp_cfg = dataclasses.replace(cfg.spp, model=model)
        pos = spp_log(log, spp_cfg, table=table)
        vel = velocity_tdcp_table(receiver_table(table, pos), dataclasses.replace(
            vcfg, model=model), slips)
    except DataError:  # no carrier phase: the Doppler (instantaneous) velocities
        return _from_solution(gnss_solution(log, cfg),
                              "mavpost SPP with Doppler velocity")
    fx = _from_solution(nav_solution_from(pos, None), "mavpost SPP with carrier-phase "
                        "velocity of the interval ending at each epoch")
    t1 = vel.t1_gps_s
    order = np.argsort(t1, kind="stable")
    j = np.clip(np.searchsorted(t1[order], fx.t_gps_s - 1e-3), 0, max(t1.size - 1, 0))
    k = order[j] if t1.size else np.zeros(0, np.int64)
    hit = (np.abs(t1[k] - fx.t_gps_s) <= 1e-3) & vel.ok[k] if t1.size else \
        np.zeros(fx.t_gps_s.size, bool)
    v = np.full((fx.t_gps_s.size, 3), np.nan)
    sd = np.full((fx.t_gps_s.size, 3), np.nan)
    t0 = fx.t_gps_s.copy()
    cov_n = np.einsum("kij,kjl,kml->kim", vel.C_ne[k[hit]], vel.cov_e[k[hit], :3, :3],
                      vel.C_ne[k[hit]])
    v[hit] = vel.v_n_mps[k[hit]]
    sd[hit] = np.sqrt(np.abs(np.diagonal(cov_n, axis1=1, axis2=2)))
    t0[hit] = vel.t0_gps_s[k[hit]]
    sd = np.where(np.isfinite(sd) & (sd > 0), sd, np.asarray(DEFAULT_VEL_SIGMA_MPS))
    return dataclasses.replace(fx, v_n_mps=v, vel_sigma_mps=sd, vel_t0_s=t0)


def _velocity_at_epoch(fx: ReceiverFixes, v_fix: FloatArray, e: int
                       ) -> tuple[FloatArray, FloatArray]:
    """(3,) velocity at fix e and its (3,) 1σ: the fix's own, or for an interval mean
    (:attr:`ReceiverFixes.vel_t0_s`) carried from the interval's midpoint to its end
    with the slope of the last two interval means (the mean lags the velocity by half an
    interval times the acceleration), that half-interval change added to the σ."""
    v = np.nan_to_num(v_fix[e])
    sd = np.asarray(fx.vel_sigma_mps[e], dtype=np.float64)
    if fx.vel_t0_s is None or e == 0 or not np.all(np.isfinite(v_fix[e - 1])):
        return v, sd
    half = 0.5 * float(fx.t_gps_s[e] - fx.vel_t0_s[e])
    dv = (v_fix[e] - v_fix[e - 1]) * half / float(fx.t_gps_s[e] - fx.t_gps_s[e - 1])
    return v + dv, np.hypot(sd, dv)


def mean_velocity(t_imu: FloatArray, out_nav: FloatArray,
                  corr: Sequence[tuple[int, FloatArray]], t0: float, t1: float,
                  i_now: int) -> FloatArray | None:
    """(3,) mean INS velocity over [t0, t1] from the stored samples up to ``i_now``, each
    sample's velocity carried forward by the closed-loop corrections made after it
    (``corr``: (sample, δv) of each epoch; that sample holds the corrected state), so the
    mean has the current error; None when the samples do not cover the window."""
    ia = int(np.searchsorted(t_imu, t0 - 1e-6, side="left"))
    ib = min(int(np.searchsorted(t_imu, t1 + 1e-6, side="right")) - 1, i_now)
    if ib - ia < 2 or t_imu[ib] < t1 - 0.02 or t_imu[ia] > t0 + 0.02:
        return None
    v = out_nav[ia:ib + 1, 3:6].copy()
    if not np.all(np.isfinite(v)):
        return None
    for i_k, dv in corr:
        if i_k > ia:
            v[:min(i_k, ib + 1) - ia] += dv
    tt = t_imu[ia:ib + 1]
    return np.asarray(np.trapezoid(v, tt, axis=0) / (tt[-1] - tt[0]), dtype=np.float64)


def _relocking_updates(P: FloatArray, dx: FloatArray, H: FloatArray, y: FloatArray,
                       r: FloatArray, r_gate: FloatArray, gate: float, u: FloatArray,
                       blk: slice, since: FloatArray, t: float,
                       frozen: tuple[int, ...] = ()) -> tuple[GatedOutcome, bool]:
    """:func:`~mavpost.fusion.closedloop.gated_updates`, then the re-opening of
    :data:`RELOCK_S`: ``since`` (3,) holds when each axis was first rejected in the
    current run of rejections (NaN: accepted last time), updated in place.  Returns the
    outcome (with the re-opened rows' results in it) and whether the block re-opened;
    ``frozen``: states considered, not estimated (see ``gated_updates``)."""
    def upd(H_: FloatArray, y_: FloatArray, r_: FloatArray, rg_: FloatArray) -> GatedOutcome:
        return gated_updates(P, dx, H_, y_, r_, rg_, gate, u, frozen)

    out = upd(H, y, r, r_gate)
    gated = np.array([why == "gate" for why in out.reason])
    since[~gated] = math.nan
    since[gated & ~np.isfinite(since)] = t
    stuck = gated & (t - since >= RELOCK_S)
    if not stuck.any():
        return out, False
    nu = np.asarray(out.innovation, dtype=np.float64)
    P[blk, :] = 0.0
    P[:, blk] = 0.0
    P[blk, blk] = np.diag(np.where(np.isfinite(nu), nu ** 2, 0.0) + r_gate)
    rows = np.flatnonzero(gated)
    again = upd(H[rows], y[rows], r[rows], r_gate[rows])
    for k, j in enumerate(rows):
        out.used[j] = again.used[k]
        out.reason[j] = again.reason[k]
        out.innovation[j] = again.innovation[k]
        out.innovation_var[j] = again.innovation_var[k]
    out.n_used += again.n_used
    since[:] = math.nan
    return out, True


def run_loose(log: FlightLog, config: FilterConfig,
              outages: Sequence[tuple[float, float]] = (), aiding: str = "auto",
              progress: Callable[[float], None] | None = None) -> FilterResult:
    """Run the loosely-coupled filter over a log (module docstring).

    Args:
        log: with ``imu`` and a receiver solution (or raw GNSS, see
            :func:`receiver_fixes`); ``meta.lever_arm_ba_b_m`` (zero when absent).
        config: :class:`~mavpost.fusion.config.FilterConfig` (variant ``loose``).
        outages: (start, duration) pairs, s from the log start, without aiding.
        aiding: the aiding source (:data:`AIDING_SOURCES`).
        progress: called with the fraction done after every 200 epochs.
    Returns:
        :class:`~mavpost.fusion.filter.FilterResult`; the measurement records have
        kinds ``pos`` and ``vel`` with ``sat`` the NED axis (n, e, d).
    Raises:
        DataError: no IMU, no aiding source, nothing to align on.
    """
    if log.imu is None or len(log.imu) < 100:
        raise DataError("the log has no IMU samples (fewer than 100); the loose filter "
                        "needs them")
    fx = receiver_fixes(log, config, aiding)
    layout = StateLayout(20)
    n, m = layout.n, layout.n_aug
    imu = log.imu
    t_imu = imu["t_gps_s"].to_numpy(np.float64)
    w_imu = np.ascontiguousarray(imu[IMU_GYRO].to_numpy(np.float64))
    f_imu = np.ascontiguousarray(imu[IMU_ACC].to_numpy(np.float64))
    lever = np.asarray(log.meta.lever_arm_ba_b_m if log.meta.lever_arm_ba_b_m is not None
                       else (0.0, 0.0, 0.0), dtype=np.float64)
    inside = (fx.t_gps_s >= t_imu[0]) & (fx.t_gps_s <= t_imu[-1])
    if inside.sum() < 2:
        raise DataError(f"{fx.source}: no two solutions fall within the IMU's time span "
                        f"({t_imu[0]:.1f}–{t_imu[-1]:.1f} s GPS); are both on GPS time?")
    al = align_loose(imu, fx, config, lever, layout)
    qd, sig_d = process_noise(config, layout, heating_rate_degc_per_s(log, config),
                              float(t_imu[-1] - t_imu[0]), clock=False)
    al.sig0[GDRIFT] = sig_d[GDRIFT]
    rows_f, cols_f = em.sparsity(layout)
    k_sf = rate_noise(config)
    gate = float(chdtri(1.0, config.gate_probability))
    dt_fix = float(np.median(np.diff(fx.t_gps_s)))
    infl = max(1.0, 2.0 * config.code_multipath_tau_s / dt_fix)
    t0_log = min(float(t_imu[0]), float(fx.t_gps_s[0]))
    windows = [(t0_log + a, t0_log + a + d) for a, d in outages]
    speed_h, _, v_fix = fx.speed_course()
    s_cross = s_dot = s_ins = s_gnss = 0.0
    n_win = 0
    e_prev = e_anchor = -1
    v_prev = np.zeros(3)
    dv_ins = np.zeros(3)
    heading_sigma = math.nan

    x_nav, sens = al.x_nav, al.sens
    P = np.zeros((m, m))
    P[:n, :n] = np.diag(al.sig0 ** 2)
    yaw_free = al.heading_known
    t_heading = al.t_heading_gps_s
    N = t_imu.size
    out_nav = np.full((N, sd.NX), np.nan)
    out_sig = np.full((N, n), np.nan)  # variances while running (the propagation's)
    phi = np.eye(n)  # the propagation's transition, not accumulated here
    out_sens = np.full((N, 11), np.nan)
    aiding_flag = np.ones(N, dtype=np.int8)
    recs = Records()
    ep_t: list[float] = []
    ep_i: list[int] = []
    ep_n: list[int] = []
    u = np.zeros(m)
    t_nav, i_cur = al.t_nav, al.i_start
    axes = np.array(["n", "e", "d"])

    def record(t: float, kind: str, k_: int, used: Any, reason: Any, nu: Any, s: Any,
               sig: Any) -> None:
        recs.add(t, axes[:k_], kind, used, reason, [False] * k_, nu, s, sig)

    K = fx.t_gps_s.size
    since_pos = np.full(3, math.nan)
    since_vel = np.full(3, math.nan)
    relocks = 0
    n_considered = 0  # epochs whose updates left the yaw alone (unobservable)
    corr: list[tuple[int, FloatArray]] = []  # (sample, velocity correction) per epoch
    for e in range(K):
        t_e = float(fx.t_gps_s[e])
        if t_e <= t_nav or t_e > t_imu[-1]:
            continue
        i1 = int(np.searchsorted(t_imu, t_e + 1e-6, side="right"))
        i_last = i_cur
        if i1 > i_cur:
            t_nav = em.propagate(x_nav, sens, P, t_imu, w_imu, f_imu, i_cur, i1, t_nav,
                                 rows_f, cols_f, n, qd, yaw_free, k_sf, out_nav, out_sig,
                                 out_sens, phi, False, COV_DT_S)
            i_cur = i1
        if progress is not None and e % 200 == 0:
            progress(e / K)
        has_v = bool(np.all(np.isfinite(fx.v_n_mps[e])))
        if any(a <= t_e < b for a, b in windows):
            aiding_flag[i_last:i_cur] = 0
            nan3 = [math.nan] * 3
            record(t_e, "pos", 3, [False] * 3, ["outage"] * 3, nan3, nan3, nan3)
            if has_v:
                record(t_e, "vel", 3, [False] * 3, ["outage"] * 3, nan3, nan3, nan3)
            continue
        if not yaw_free:
            # heading by matching the INS's horizontal velocity change since the last
            # update with the receiver's (module docstring)
            if e_prev >= 0:
                dv_ins += x_nav[3:6] - v_prev
            if e_anchor < 0:
                e_anchor = e
            elif fx.t_gps_s[e] - fx.t_gps_s[e_anchor] >= HEADING_WINDOW_S:
                dv_g = v_fix[e] - v_fix[e_anchor]
                if np.all(np.isfinite(dv_g)):
                    s_cross += dv_ins[0] * dv_g[1] - dv_ins[1] * dv_g[0]
                    s_dot += dv_ins[0] * dv_g[0] + dv_ins[1] * dv_g[1]
                    s_ins += dv_ins[0] ** 2 + dv_ins[1] ** 2
                    s_gnss += dv_g[0] ** 2 + dv_g[1] ** 2
                    n_win += 1
                e_anchor = e
                dv_ins = np.zeros(3)
            sig_dv = math.sqrt(2.0) * float(fx.vel_sigma_mps[e, 0])
            if s_ins > 0 and math.hypot(s_cross, s_dot) > HEADING_MATCH_M2PS2:
                d_yaw = math.atan2(s_cross, s_dot)
                r_, p_, y_ = (float(a) for a in euler_from_quat(x_nav[6:10]))
                x_nav[6:10] = quat_from_C(C_from_euler(r_, p_, y_ + d_yaw))
                # 1σ of the fitted angle from the misfit of the matched changes (the
                # INS's own tilt and bias errors are in it), at least the receiver's
                res2 = max(s_gnss + s_ins - 2.0 * math.hypot(s_cross, s_dot), 0.0)
                sig_fit = math.sqrt(res2 / max(2 * n_win - 1, 1))
                sig_h = max(max(sig_dv, sig_fit) / math.sqrt(s_ins),
                            math.radians(MIN_HEADING_SIGMA_DEG))
                # velocity and position were aided weakly so far: restart them
                # from this solution (antenna minus the lever arm)
                C1 = C_from_quat(x_nav[6:10])
                Ce1 = C_ne_of(x_nav[0], x_nav[1])
                v_r, s_vr = _velocity_at_epoch(fx, v_fix, e)
                x_nav[3:6] = v_r - C1 @ np.cross(w_imu[max(i_cur - 1, 0)] - sens[0:3], lever)
                r_b1 = fx.r_e_m[e] - Ce1.T @ (C1 @ lever + x_nav[3:6] * (t_e - t_nav))
                x_nav[0:3] = [float(a) for a in lla_from_ecef(r_b1)]
                for blk, sg in ((POS, fx.pos_sigma_m[e]), (VEL, s_vr)):
                    P[blk, :] = 0.0
                    P[:, blk] = 0.0
                    P[blk, blk] = np.diag(np.asarray(sg) ** 2)
                # the tilt took up part of the yaw's misfit meanwhile: widen it again
                tilt2 = np.diag(P)[6:8] + (config.acc_bias_mps2 / 9.81) ** 2
                P[6:9, :] = 0.0
                P[:, 6:9] = 0.0
                P[6, 6], P[7, 7] = tilt2
                P[8, 8] = sig_h ** 2
                yaw_free = True
                t_heading = t_e
                heading_sigma = sig_h
        Cnb = C_from_quat(x_nav[6:10])
        Cne = C_ne_of(x_nav[0], x_nav[1])
        l_n = Cnb @ lever
        dt_x = t_e - t_nav
        r_b = np.asarray(ecef_from_lla(x_nav[0], x_nav[1], x_nav[2]), dtype=np.float64)
        r_a = r_b + Cne.T @ (x_nav[3:6] * dt_x + l_n)
        dx = np.zeros(m)
        H = antenna_rows(Cne, Cne, l_n, dt_x, layout)
        H[:, CLK] = 0.0
        y = Cne @ (fx.r_e_m[e] - r_a)
        r1 = fx.pos_sigma_m[e] ** 2
        if not yaw_free:  # the unknown yaw bends the track: position weakly
            r1 = r1 + (PRE_HEADING_S * speed_h[e]) ** 2
        # yaw and the z gyro bias (seen only through the yaw) are considered, not
        # estimated, while the aiding cannot show a yaw error (_yaw_observable)
        frozen = () if (not yaw_free or P[8, 8] > MAX_CONSIDER_YAW_RAD ** 2
                        or _yaw_observable(fx, v_fix, e, P)) else (8, 11)
        n_considered += bool(frozen)
        out, re = _relocking_updates(P, dx, H, y, r1 * infl, r1, gate, u, POS, since_pos, t_e,
                                     frozen)
        relocks += re
        n_used = out.n_used
        record(t_e, "pos", 3, out.used, out.reason, out.innovation, out.innovation_var,
               np.sqrt(r1 * infl))
        w_b = w_imu[max(i_cur - 1, 0)] - sens[0:3]
        v_lev_n = Cnb @ np.cross(w_b, lever)
        Hv = velocity_rows(-Cne, Cne, v_lev_n, layout)
        Hv[:, DRIFT] = 0.0
        if has_v and fx.vel_t0_s is not None and fx.vel_t0_s[e] < t_e - 1e-6:
            # an interval's mean velocity: against the INS's mean over the interval
            t_a = float(fx.vel_t0_s[e])
            v_mean = (mean_velocity(t_imu, out_nav, corr, t_a, t_e, i_cur - 1)
                      if not t_a < t_heading <= t_e else None)
            if v_mean is not None:
                yv = fx.v_n_mps[e] - (v_mean + v_lev_n)
                rv = fx.vel_sigma_mps[e] ** 2
                if not yaw_free:  # horizontal velocity weakly until the yaw is known
                    rv = rv + np.array([1.0, 1.0, 0.0]) * speed_h[e] ** 2
                out, re = _relocking_updates(P, dx, Hv, yv, rv, rv, gate, u, VEL,
                                             since_vel, t_e, frozen)
                relocks += re
                n_used += out.n_used
                record(t_e, "vel", 3, out.used, out.reason, out.innovation,
                       out.innovation_var, np.sqrt(rv))
        elif has_v:
            yv = fx.v_n_mps[e] - (x_nav[3:6] + v_lev_n)
            rv = fx.vel_sigma_mps[e] ** 2
            if not yaw_free:  # horizontal velocity weakly until the yaw is known
                rv = rv + np.array([1.0, 1.0, 0.0]) * speed_h[e] ** 2
            out, re = _relocking_updates(P, dx, Hv, yv, rv, rv, gate, u, VEL, since_vel, t_e,
                                         frozen)
            relocks += re
            n_used += out.n_used
            record(t_e, "vel", 3, out.used, out.reason, out.innovation, out.innovation_var,
                   np.sqrt(rv))
        apply_correction(x_nav, sens, dx, layout)
        if fx.vel_t0_s is not None and i_cur > 0:
            corr.append((i_cur - 1, dx[VEL].copy()))
            if len(corr) > 64:
                del corr[:32]
        if not yaw_free:
            P[8, :] = 0.0
            P[:, 8] = 0.0
        if i_cur > 0:
            out_nav[i_cur - 1] = x_nav
            out_sens[i_cur - 1] = sens
            out_sig[i_cur - 1] = np.diag(P)[:n]
        e_prev = e
        v_prev = x_nav[3:6].copy()
        ep_t.append(t_e)
        ep_i.append(i_cur - 1)
        ep_n.append(n_used)
    if i_cur < N:
        em.propagate(x_nav, sens, P, t_imu, w_imu, f_imu, i_cur, N, t_nav, rows_f, cols_f,
                     n, qd, yaw_free, k_sf, out_nav, out_sig, out_sens, phi, False, COV_DT_S)
    if progress is not None:
        progress(1.0)
    out_sig = np.sqrt(np.maximum(out_sig, 0.0), out=out_sig)  # variances → 1σ
    sol = solution_table(t_imu, out_nav, out_sig, out_sens, aiding_flag, layout,
                         al.i_start, t_heading, clock=False)
    if al.kind == "static":
        # moving with the heading still unknown: the horizontal velocity follows a
        # guessed yaw, aided only as well as the speed (module docstring): not given
        t_sol = sol["t_gps_s"].to_numpy()
        blind = (t_sol >= _first_motion(fx)) & ~(t_sol >= t_heading)
        sol.loc[blind, ["vn_mps", "ve_mps", "vn_sigma_mps", "ve_sigma_mps"]] = np.nan
    echo = {"filter": "loose", "point": "imu", "states": n - 2,
            "state_note": "the 20-state layout without the receiver clock states",
            "aiding_source": fx.source, "aiding_sigma": fx.sigma_from,
            "position_inflation": infl, "t_heading_valid_gps_s": t_heading,
            "relocks": relocks, "yaw_unobservable_epochs": int(n_considered),
            "alignment": al.kind, "heading_sigma_at_valid_deg": math.degrees(heading_sigma),
            "outages_s": [list(o) for o in outages],
            "config": config.echo(), "sources": list(log.meta.sources)}
    meas = recs.frame()
    epochs = pd.DataFrame({"t_gps_s": ep_t, "imu_index": ep_i, "n_used": ep_n})
    return FilterResult(NavSolution(sol, name="loose", config=echo), meas, epochs, echo)


__all__ = ["AIDING_SOURCES", "DEFAULT_POS_SIGMA_M", "DEFAULT_VEL_SIGMA_MPS", "Alignment",
           "ReceiverFixes", "align_loose", "receiver_fixes", "run_loose"]
