"""The forward tightly-coupled GNSS/INS error-state Kalman filter: :func:`run_filter`.

One core, several variants (``tdcp20`` default, ``tdcp17``, ``doppler20``,
``doppler17``): 17 or 20 error states (:mod:`mavpost.fusion.states`), aided at every
GNSS epoch by pseudoranges and either time-differenced carrier phase (TDCP, by
stochastic cloning, see :mod:`mavpost.fusion.measurements`) or Doppler range rates.

Per GNSS epoch:

1. the strapdown solution and the covariance are propagated over the IMU samples up
   to the epoch (compiled, :func:`mavpost.fusion.errormodel.propagate`);
2. TDCP (or Doppler) rows, then pseudorange rows, are processed one scalar at a time
   (Joseph form, :mod:`mavpost.fusion.kalman`), each after a χ²(1) innovation test;
3. the estimated errors are fed back (closed loop) and the clone is taken.

**Time-correlated code errors** are states, not inflated noise: code multipath
(τ of tens of seconds) and broadcast orbit/clock plus residual troposphere (hours) as
one Gauss–Markov pair per tracked satellite, and the residual ionosphere as one scale
of the Klobuchar delay common to all satellites (:mod:`mavpost.fusion.rangebias`,
where the model, its σ and τ and their sources are derived).  A pseudorange then
updates with the datasheet's white noise only, and its innovation variance (through
the bias states' covariance) is what the χ² test uses, so a 50 m outlier is caught.

**Alignment.**  With a static period at the start (GNSS speed below 0.5 m/s for at
least 10 s): levelling and gyro biases from it (:func:`mavpost.ins.alignment.level`);
the heading is unknown (kept out of the covariance) until the GNSS ground speed exceeds
``heading_speed_mps``; between the start of motion and then the filter coasts.  At that
epoch attitude and velocity are turned about the vertical so the INS velocity points
along the GNSS velocity, and the position is reset to the GNSS one.  If the coast was
so long (aiding withheld over the start of motion) that the coasted velocity's direction
is less certain than ``heading_sigma_deg``, the attitude instead starts anew from the
GNSS velocity as for an in-flight start (below), keeping the sensor biases.  Without a static
period (a log that begins in the air) the filter starts at the first epoch above that
speed: yaw = course over ground, pitch = flight-path angle, roll from the coordinated
turn (tan φ = V χ̇ / g).  ``heading_valid`` in the solution and
``t_heading_valid_gps_s`` in its config say when the heading became valid; while the
filter coasts before then, the horizontal position and velocity are NaN (they follow a
guessed heading).

**17 and 20 states.**  The 20-state filter adds gyro drift states (bias rate, rad/s²)
that follow the temperature-driven change of an uncalibrated MEMS gyro bias (k_T Ṫ:
the datasheet's temperature coefficient times the heating rate taken from the logged
IMU temperature).  The 17-state filter, as the paper's, has no such states and does
not know the temperature drift: its gyro bias is the datasheet's in-run bias
instability as a random walk only.  So where the IMU warms up the 17-state bias
estimate lags the true bias and its attitude is worse; that difference is the point
of the comparison, not something to tune away.

**Outages** (``outages``, seconds from the log start) withhold all GNSS aiding inside
the intervals; the solution's ``aiding`` column is 0 there.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from numba import njit
from scipy.special import chdtri

from mavpost.errors import DataError
from mavpost.fusion import errormodel as em
from mavpost.fusion import rangebias as rb
from mavpost.fusion.closedloop import (
    heating_rate_degc_per_s,
    process_noise,
    rate_noise,
    solution_table,
)
from mavpost.fusion.config import FilterConfig
from mavpost.fusion.gnss_input import model_config, prepare_gnss
from mavpost.fusion.kalman import USED, sequential_updates
from mavpost.fusion.measurements import (
    antenna_rows_into,
    clone_rows_into,
    velocity_rows_into,
)
from mavpost.fusion.states import ATT, BA, BG, CLK, DRIFT, GDRIFT, POS, VEL, StateLayout
from mavpost.geo.frames import C_ne as C_ne_of
from mavpost.geo.frames import lla_from_ecef
from mavpost.geo.rotations import (
    C_from_euler,
    C_from_quat,
    quat_from_C,
)
from mavpost.geo.wgs84 import A_M, C_MPS, E2
from mavpost.gnss.models import doppler_kernel, pseudorange_kernel, tdcp_kernel
from mavpost.gnss.pipeline import GnssConfig, velocity_at_epochs
from mavpost.gnss.spp import SppConfig, spp_log
from mavpost.gnss.tdcp import velocity_tdcp
from mavpost.gnss.windup import C_BA_UP, satellite_axes, sun_position_e, windup_change_kernel
from mavpost.ins import strapdown as sd
from mavpost.ins.alignment import level
from mavpost.log import IMU_ACC, IMU_GYRO, FlightLog, NavSolution

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

COV_DT_S = 0.25
"""Longest covariance step, s: the GNSS interval of a 4 Hz receiver (see
:mod:`mavpost.fusion.errormodel`, *Discretisation*)."""

REJECT_REASONS = ("", "gate", "slip", "outage", "no_previous", "heading_pending", "missing")


@dataclass(frozen=True, eq=False)
class FilterResult:
    """What :func:`run_filter` returns.

    Attributes:
        solution: :class:`~mavpost.log.NavSolution` at every IMU sample from the start
            (NAV_SOLUTION columns with 1σ, plus the estimated sensor states, the
            clock, ``heading_valid`` and ``aiding``).
        measurements: one row per epoch, satellite and measurement kind: ``t_gps_s``,
            ``sat``, ``kind`` (pr, tdcp, doppler), ``used``, ``reason`` (why not
            used), ``slip``, ``innovation`` (m or m/s), ``innovation_var``, ``sigma``.
        epochs: one row per GNSS epoch after its update (for seeding smoothers):
            ``t_gps_s``, ``imu_index`` (solution row of the state), ``n_used``.
        config: the echo written into every output.
    """

    solution: NavSolution
    measurements: pd.DataFrame
    epochs: pd.DataFrame
    config: dict[str, Any] = field(default_factory=dict)
    store: ForwardStore | None = None


@dataclass(frozen=True, eq=False)
class ForwardStore:
    """What the forward filter keeps per aided GNSS epoch for a backward (RTS) pass.

    Attributes:
        n: filter states (17 or 20); m = n + 7 with the clone.
        P_prior: (E, m, m) covariance before the epoch's updates.
        P_post: (E, m, m) after the updates and the closed-loop reset, before the
            clone is taken.
        dx: (E, m) the correction estimated at the epoch (fed back into the nominal
            for the n filter states).
        phi: (E, n, n) transition of the filter states from the previous stored epoch
            to this one (identity for the first epoch of a segment).
        segment: (E,) covariance segment: the covariance is reset where it changes
            (heading acquisition), so a smoother does not cross it.
        t_s: (E,) GPS time of the solution row holding the post-update state, s.
        bias_phi: (E, B) transition of the range-bias states after the clone
            (:mod:`mavpost.fusion.rangebias`: φ = exp(−Δt/τ) from the previous stored
            epoch, 0 where a state was reset); m = n + 7 + B.  None: no such states.
    """

    n: int
    P_prior: FloatArray
    P_post: FloatArray
    dx: FloatArray
    phi: FloatArray
    segment: npt.NDArray[np.int64]
    t_s: FloatArray
    bias_phi: FloatArray | None = None


def _rz(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class _Gnss:
    """GNSS-only quantities used to initialise the filter."""

    t: FloatArray
    r_e: FloatArray
    v_n: FloatArray
    clk_m: FloatArray
    drift_mps: FloatArray


VELOCITY_SPAN_S = 120.0
"""First span of the log, s from its first epoch, whose GNSS velocities the alignment is
tried with (doubled until the alignment's epochs lie inside it, see :func:`_gnss_init`)."""
VELOCITY_MARGIN_EPOCHS = 25
"""Epochs this close to the end of a span (to its last SPP position) are not taken from
it: their velocities need observations and positions after them (the slip and variance
tests' windows of 21 intervals centred on each, the velocity of an epoch from the two
intervals after it)."""


def _gnss_spp(log: FlightLog, cfg: FilterConfig) -> Any:
    """The SPP solution of every epoch of the log (positions and clock for the GNSS
    table and the alignment)."""
    return spp_log(log, SppConfig(model=model_config(cfg)))


def in_flight_attitude(t_s: FloatArray, v_n_mps: FloatArray, k: int) -> FloatArray:
    """Ĉ_nb (3, 3) of an aircraft in flight from its GNSS velocity alone, at epoch k.

    Yaw = course over ground, pitch = flight-path angle, roll from the coordinated turn
    (tan φ = V χ̇ / g, χ̇ the slope of the course over the epochs within ±1 s).
    ``t_s`` (E,) GNSS epochs, s; ``v_n_mps`` (E, 3) NED velocities (NaN where none).
    """
    v = v_n_mps[k]
    course = math.atan2(v[1], v[0])
    near = np.flatnonzero((np.abs(t_s - t_s[k]) <= 1.0)
                          & np.all(np.isfinite(v_n_mps), axis=1))
    chi = np.unwrap(np.arctan2(v_n_mps[near, 1], v_n_mps[near, 0]))
    chi_dot = (float(np.polyfit(t_s[near] - t_s[k], chi, 1)[0]) if near.size >= 3
               else 0.0)
    vh = math.hypot(v[0], v[1])
    roll = math.atan(vh * chi_dot / 9.81)
    pitch = math.atan2(-v[2], vh)
    return C_from_euler(roll, pitch, course)


def _gnss_init(log: FlightLog, cfg: FilterConfig, pos: Any, t_start: float,
               t_loop: FloatArray, windows: Sequence[tuple[float, float]]) -> _Gnss:
    """GNSS positions, velocities and clock for the alignment and the heading.

    The alignment needs the GNSS velocity only up to the epoch where the heading is
    found: the first GNSS speed above 0.5 m/s (start of motion) and the first above
    ``heading_speed_mps`` with a position, outside the outage ``windows`` and at a filter
    epoch (``t_loop``) after the IMU start ``t_start``.  Each epoch's TDCP velocity is
    the same from any span of the log that holds it with a few epochs after it, so the
    velocities are computed over the first :data:`VELOCITY_SPAN_S` of the log, the span
    doubled until it holds those epochs (and 1 s after them) with
    :data:`VELOCITY_MARGIN_EPOCHS` to spare, up to the whole log; the velocities of the
    epochs after them are NaN (nothing reads them).
    """
    scfg = SppConfig(model=model_config(cfg))
    vcfg = GnssConfig(spp=scfg).velocity_config()
    assert log.gnss_obs is not None
    t = pos.t_gps_s
    n_ep = t.size
    v_n = np.full((n_ep, 3), np.nan)
    drift = np.full(n_ep, np.nan)
    okp = np.all(np.isfinite(pos.r_e_m), axis=1)
    t_obs = log.gnss_obs["t_gps_s"].to_numpy(np.float64)
    span = VELOCITY_SPAN_S
    while True:
        whole = n_ep == 0 or t[0] + span >= t[-1]
        k = n_ep if whole else int(np.searchsorted(t, t[0] + span, side="left"))
        obs = log.gnss_obs if whole else log.gnss_obs[t_obs < t[0] + span]
        try:
            vel = velocity_tdcp(obs, log.ephemeris, pos.r_e_m[:k], vcfg, iono=log.iono,
                                t_pos_gps_s=t[:k])
            v_n[:k], _, drift[:k], _ = velocity_at_epochs(vel, t[:k])
        except DataError:
            v_n[:k], drift[:k] = np.nan, np.nan
        if whole:
            break
        keep = _alignment_span(t[:k], v_n[:k], okp[:k], cfg.heading_speed_mps, t_start,
                               t_loop, windows)
        v_n[keep:], drift[keep:] = np.nan, np.nan
        if keep:
            break
        span *= 2.0
    return _Gnss(t, pos.r_e_m, v_n, pos.clk_s[:, 0] * C_MPS, drift)


def _alignment_span(t: FloatArray, v_n: FloatArray, okp: npt.NDArray[np.bool_],
                    heading_speed: float, t_start: float, t_loop: FloatArray,
                    windows: Sequence[tuple[float, float]]) -> int:
    """How many of the epochs ``t`` (the first of the log, velocities ``v_n``) the
    alignment reads: up to 1 s after the start of motion and after the heading epoch
    (see :func:`_gnss_init`); 0 when those are not all at least
    :data:`VELOCITY_MARGIN_EPOCHS` before the last SPP position among them."""
    fin = np.flatnonzero(okp)
    if fin.size == 0 or fin[-1] < VELOCITY_MARGIN_EPOCHS:
        return 0
    t_end = float(t[fin[-1] - VELOCITY_MARGIN_EPOCHS])
    speed = np.hypot(v_n[:, 0], v_n[:, 1])
    moving = np.flatnonzero(speed > 0.5)
    if moving.size == 0 or float(t[moving[0]]) + 1.0 > t_end:
        return 0
    for k in np.flatnonzero((speed > heading_speed) & okp).tolist():
        tk = float(t[k])
        t_need = max(tk, float(t[moving[0]])) + 1.0
        if t_need > t_end:
            return 0
        j = int(np.searchsorted(t_loop, tk))
        near = [i for i in (j - 1, j) if 0 <= i < t_loop.size
                and abs(float(t_loop[i]) - tk) < 1e-3]
        if not near or tk <= t_start:
            return 0  # not a filter epoch: leave it to the whole log
        te = float(t_loop[near[0]])
        if not any(a <= te < b for a, b in windows):
            return int(np.searchsorted(t, t_need, side="right"))
    return 0


def run_filter(log: FlightLog, config: FilterConfig,
               outages: Sequence[tuple[float, float]] = (),
               progress: Callable[[float], None] | None = None,
               store_rts: bool = False) -> FilterResult:
    """Run the forward filter over a log.

    Args:
        log: :class:`~mavpost.log.FlightLog` with ``imu``, ``gnss_obs``, ``ephemeris``
            (and ``iono`` for the Klobuchar correction), ``meta.lever_arm_ba_b_m``.
        config: :class:`~mavpost.fusion.config.FilterConfig` (variant tdcp20, tdcp17,
            doppler20, doppler17).
        outages: (start, duration) pairs, s from the log start, without GNSS aiding.
        progress: called with the fraction done (0..1) after each epoch.
        store_rts: keep per epoch what the RTS smoother needs (``result.store``).
    Raises:
        DataError: no IMU, no GNSS, no GNSS solution to start from.
    """
    if config.variant not in ("tdcp20", "tdcp17", "doppler20", "doppler17"):
        raise DataError(f"filter {config.variant!r} is not available in this version; "
                        "use tdcp20, tdcp17, doppler20 or doppler17")
    if log.imu is None or len(log.imu) < 100:
        raise DataError("the log has no IMU samples; the inertial filter needs them")
    layout = StateLayout(config.n_states)
    n = layout.n
    use_tdcp = config.variant.startswith("tdcp")
    imu = log.imu
    t_imu = imu["t_gps_s"].to_numpy(np.float64)
    w_imu = np.ascontiguousarray(imu[IMU_GYRO].to_numpy(np.float64))
    f_imu = np.ascontiguousarray(imu[IMU_ACC].to_numpy(np.float64))
    lever = np.asarray(log.meta.lever_arm_ba_b_m if log.meta.lever_arm_ba_b_m is not None
                       else (0.0, 0.0, 0.0), dtype=np.float64)
    spp_res = _gnss_spp(log, config)
    gn = prepare_gnss(log, spp_res, config)
    tab = gn.table
    t_ep_all = tab.t_epoch_s
    t0_log = min(float(t_imu[0]), float(t_ep_all[0]))
    out_windows = [(t0_log + a, t0_log + a + d) for a, d in outages]
    gi = _gnss_init(log, config, spp_res, float(t_imu[0]), t_ep_all, out_windows)
    temp_rate = heating_rate_degc_per_s(log, config)
    qd, sig_sens0 = process_noise(config, layout, temp_rate, float(t_imu[-1] - t_imu[0]))
    rows_f, cols_f = em.sparsity(layout)
    k_sf = rate_noise(config)
    gate = float(chdtri(1.0, config.gate_probability))
    assert tab.pr is not None and tab.iv is not None and tab.dop is not None
    pr, iv, dop = tab.pr, tab.iv, tab.dop
    # range-bias states (mavpost.fusion.rangebias): after the filter states and the clone
    pr_slot, k_slots = rb.assign_slots(np.asarray(tab.pr_start, dtype=np.int64),
                                       np.asarray(pr.sat, dtype=np.int64))
    nb = rb.n_bias(k_slots)
    ob = layout.n_aug
    m = ob + nb
    iono_frac = config.gnss.iono_frac
    pr_iono = np.ascontiguousarray(np.nan_to_num(tab.iono_m[pr.row]), dtype=np.float64)
    pr_eph = np.ascontiguousarray(tab.eph_row[pr.row], dtype=np.int64)
    share = config.iono_common_share
    pr_slow2 = np.maximum(pr.sigma_m ** 2 - gn.white_sigma_m[pr.row] ** 2
                          - share * (iono_frac * pr_iono) ** 2, 0.0)
    pr_slow2 = np.ascontiguousarray(np.nan_to_num(pr_slow2), dtype=np.float64)
    sig_mp, mp_source, mp_c = config.code_multipath_sigma_m, "profile", math.nan
    if config.code_multipath_from_log:
        est, mp_c, _ = rb.multipath_from_log(
            tab.t_rx_s, tab.pr_m - tab.cp_cyc * tab.lam_m, rb.carrier_tracks(tab.prev, tab.slip),
            gn.white_sigma_m, config.code_multipath_tau_s)
        if math.isfinite(est):
            sig_mp, mp_source = est, "log (code minus carrier)"
    bpar = np.array([config.iono_residual_tau_s, config.orbit_error_tau_s,
                     config.code_multipath_tau_s, share * iono_frac ** 2, sig_mp ** 2])
    bs2 = np.zeros(nb)
    bs2[0] = bpar[3]
    bnom = np.zeros(nb)
    owner = np.full(k_slots, -1, dtype=np.int64)
    owner_eph = np.full(k_slots, -1, dtype=np.int64)
    bt = np.array([math.nan])
    iv_wu = _windup_inputs(tab, iv) if config.phase_windup else np.zeros((0, 13))

    # --- alignment ------------------------------------------------------------
    speed = np.hypot(gi.v_n[:, 0], gi.v_n[:, 1])
    okp = np.all(np.isfinite(gi.r_e), axis=1)
    moving = np.flatnonzero(speed > 0.5)
    t_move = float(gi.t[moving[0]]) if moving.size else float(gi.t[-1])
    fast = np.flatnonzero((speed > config.heading_speed_mps) & okp)
    if fast.size == 0:
        raise DataError("the GNSS ground speed never exceeds "
                        f"{config.heading_speed_mps} m/s: the heading cannot be found "
                        "(no magnetometer); nothing to align on")
    static = t_move - t_imu[0] >= 10.0
    x_nav = np.zeros(sd.NX)
    sens = np.zeros(11)
    P = np.zeros((m, m))
    if static:
        i_static = np.flatnonzero(okp & (gi.t < t_move - 1.0))
        r0 = np.median(gi.r_e[i_static], axis=0)
        lat0, lon0, h0 = (float(a) for a in lla_from_ecef(r0))
        lv = level(imu, float(t_imu[0]), t_move - 1.0, lat0)
        C0 = C_from_euler(lv.roll_rad, lv.pitch_rad, 0.0)
        r_b = r0 - C_ne_of(lat0, lon0).T @ (C0 @ lever)
        lat0, lon0, h0 = (float(a) for a in lla_from_ecef(r_b))
        x_nav[0:3] = [lat0, lon0, h0]
        x_nav[6:10] = quat_from_C(C0)
        sens[0:3] = lv.gyro_bias_rps
        i_start = 0
        t_nav = float(t_imu[0]) - float(np.median(np.diff(t_imu[:100])))
        sig_att = (config.acc_bias_mps2 / 9.81, config.acc_bias_mps2 / 9.81, 0.0)
        sig_bg = math.hypot(lv.earth_rate_residual_rps,
                            config.gyro_noise_rps_rthz / math.sqrt(max(t_move - t_imu[0], 1)))
        sig_v = 0.1
        e0 = int(np.argmin(np.abs(gi.t - t_imu[0]))) if gi.t.size else 0
        yaw_free = False
        t_heading = math.nan
    else:
        k = int(fast[0])
        v = gi.v_n[k]
        C0 = in_flight_attitude(gi.t, gi.v_n, k)
        lat0, lon0, h0 = (float(a) for a in lla_from_ecef(gi.r_e[k]))
        r_b = gi.r_e[k] - C_ne_of(lat0, lon0).T @ (C0 @ lever)
        lat0, lon0, h0 = (float(a) for a in lla_from_ecef(r_b))
        x_nav[0:3] = [lat0, lon0, h0]
        x_nav[3:6] = v
        x_nav[6:10] = quat_from_C(C0)
        i_start = int(np.searchsorted(t_imu, gi.t[k], side="right"))
        t_nav = float(t_imu[i_start - 1]) if i_start > 0 else float(gi.t[k])
        sig_att = (math.radians(5.0), math.radians(5.0), math.radians(config.heading_sigma_deg))
        sig_bg = config.gyro_bias_rps
        sig_v = 0.3
        e0 = k
        yaw_free = True
        t_heading = float(gi.t[k])
    sens[6] = gi.clk_m[e0] if math.isfinite(gi.clk_m[e0]) else 0.0
    sens[7] = gi.drift_mps[e0] if math.isfinite(gi.drift_mps[e0]) else 0.0
    sig0 = np.zeros(n)
    sig0[POS] = 5.0
    sig0[VEL] = sig_v
    sig0[ATT] = sig_att
    sig0[BG] = sig_bg
    sig0[BA] = config.acc_bias_mps2
    sig0[CLK] = 30.0
    sig0[DRIFT] = 5.0 if math.isfinite(gi.drift_mps[e0]) else 100.0
    if layout.gyro_drift:
        sig0[GDRIFT] = sig_sens0[GDRIFT]
    P[:n, :n] = np.diag(sig0 ** 2)
    if static:
        level_correlation(P, C0)
    P[ob, ob] = bs2[0]

    # --- outputs ------------------------------------------------------------------
    N = t_imu.size
    out_nav = np.full((N, sd.NX), np.nan)
    out_sig = np.full((N, n), np.nan)
    out_sens = np.full((N, 11), np.nan)
    aiding = np.ones(N, dtype=np.int8)
    cap = 2 * pr.pr_m.size + iv.z_m.size + dop.z_mps.size + tab.sat.size + 16
    rec_i = np.zeros((cap, 5), dtype=np.int64)
    rec_f = np.full((cap, 3), np.nan)
    rec_t = np.full(cap, np.nan)
    k_rec = 0
    tab_sat = np.ascontiguousarray(tab.sat, dtype=np.int64)
    tab_slip = np.ascontiguousarray(tab.slip, dtype=np.int64)
    white_sig = np.ascontiguousarray(gn.white_sigma_m, dtype=np.float64)
    noise = np.array([gate])
    n_ep = t_ep_all.size
    store = store_rts
    ns_ = n_ep if store else 1
    st_prior = np.zeros((ns_, m, m))
    st_post = np.zeros((ns_, m, m))
    st_dx = np.zeros((ns_, m))
    st_phi = np.zeros((ns_, n, n))
    st_bphi = np.ones((ns_, nb))
    phi = np.eye(n)
    ep_t = np.zeros(n_ep)
    ep_i = np.zeros(n_ep, dtype=np.int64)
    ep_n = np.zeros(n_ep, dtype=np.int64)
    ep_seg = np.zeros(n_ep, dtype=np.int64)
    n_st = 0
    withheld_ep = np.array([any(a <= t < b for a, b in out_windows)
                            for t in t_ep_all.tolist()], dtype=np.bool_)
    e_skip = 0
    segment = 0
    u = np.zeros(m)
    dx = np.zeros(m)
    clone = np.zeros(NCLONE_F)
    clone_epoch = -10
    coasting = False
    i_cur = i_start
    heading_row = i_start if yaw_free else -1
    w_b = np.zeros(3)

    for e in range(n_ep):
        if yaw_free:
            # heading known: the rest runs compiled, in chunks (for the progress bar)
            if e < e_skip:
                continue
            e_skip = min(e + 200, n_ep)
            ist = np.array([i_cur, k_rec, n_st, clone_epoch], dtype=np.int64)
            tst = np.array([t_nav])
            run_aided_epochs(
                e, e_skip, t_ep_all, withheld_ep, ist, tst, segment, n, use_tdcp, x_nav,
                sens, P, dx, u, lever, w_b, clone, noise, t_imu, w_imu, f_imu, rows_f,
                cols_f, qd, k_sf, out_nav, out_sig, out_sens, aiding, phi, store,
                tab.ep_start, tab_sat, tab_slip, white_sig, tab.pr_start, pr.row, pr.sat,
                pr.pr_m, pr.r_s_e_m, pr.dts_m, pr.delay_m, pr.sigma_m, tab.iv_start,
                iv.sat, iv.z_m, iv.r_s0_e_m, iv.r_s1_e_m, iv.ddts_m, iv.ddelay_m,
                iv.sigma_m, tab.dop_start, dop.sat, dop.z_mps, dop.r_s_e_m, dop.v_s_e_mps,
                dop.dts_rate_mps, dop.sigma_mps, rec_i, rec_f, rec_t, st_prior, st_post,
                st_dx, st_phi, ep_t, ep_i, ep_n, ep_seg, ob, k_slots, pr_slot, pr_eph,
                pr_iono, pr_slow2, bpar, bs2, bnom, owner, owner_eph, bt, st_bphi, iv_wu)
            i_cur, k_rec, n_st, clone_epoch = (int(a) for a in ist)
            t_nav = float(tst[0])
            if progress is not None:
                progress(e_skip / n_ep)
            continue
        t_e = float(t_ep_all[e])
        if t_e < t_nav:
            continue
        i1 = int(np.searchsorted(t_imu, t_e + 1e-6, side="right"))
        i_last = i_cur
        if i1 > i_cur:
            t_nav = em.propagate(x_nav, sens, P, t_imu, w_imu, f_imu, i_cur, i1, t_nav,
                                 rows_f, cols_f, n, qd, yaw_free, k_sf, out_nav, out_sig,
                                 out_sens, phi, store, COV_DT_S)
            i_cur = i1
        if progress is not None and e % 200 == 0:
            progress(e / n_ep)
        withheld = bool(withheld_ep[e])
        # heading acquisition (static start)
        if not yaw_free:
            ge = int(np.argmin(np.abs(gi.t - t_e)))
            if t_e >= t_move - 1.0:
                coasting = True
            if (abs(gi.t[ge] - t_e) < 1e-3 and speed[ge] > config.heading_speed_mps
                    and okp[ge] and not withheld):
                v_ins = x_nav[3:6]
                sig_last = np.sqrt(np.maximum(out_sig[i_cur - 1], 0.0))  # variances
                # Turning the coasted solution about the vertical onto the GNSS course
                # is only as good as the coasted velocity's direction; after a long
                # coast (aiding withheld over the start of motion) it is not, and the
                # attitude starts anew from the GNSS velocity as for a log that begins
                # in the air.
                anew = (math.atan2(math.hypot(sig_last[3], sig_last[4]), float(speed[ge]))
                        > math.radians(config.heading_sigma_deg))
                if anew:
                    Cn = in_flight_attitude(gi.t, gi.v_n, ge)
                    R = np.eye(3)
                else:
                    d = (math.atan2(gi.v_n[ge, 1], gi.v_n[ge, 0])
                         - math.atan2(v_ins[1], v_ins[0]))
                    R = _rz(d)
                    Cn = R @ C_from_quat(x_nav[6:10])
                x_nav[6:10] = quat_from_C(Cn)
                x_nav[3:6] = gi.v_n[ge]
                lat, lon, _ = (float(a) for a in lla_from_ecef(gi.r_e[ge]))
                r_b = gi.r_e[ge] - C_ne_of(lat, lon).T @ (Cn @ lever)
                x_nav[0:3] = [float(a) for a in lla_from_ecef(r_b)]
                # keep what the static period taught about tilt (unless anew) and sensor
                # biases, their correlation included, the tilt turned with the heading
                keep = np.r_[9:15, 17:n] if anew else np.r_[6, 7, 9:15, 17:n]
                keep = keep.astype(np.int64)
                Rh = np.eye(n)
                Rh[6:8, 6:8] = R[0:2, 0:2]
                P_keep = (Rh @ P[:n, :n] @ Rh.T)[np.ix_(keep, keep)]
                P[:n, :] = 0.0
                P[:, :n] = 0.0
                sig_r = sig0.copy()
                sig_r[VEL] = 0.3
                if anew:
                    sig_r[ATT] = (math.radians(5.0), math.radians(5.0),
                                  math.radians(config.heading_sigma_deg))
                else:
                    sig_r[ATT] = (math.sqrt(max(sig_last[6], 1e-4) ** 2 + 1e-4),
                                  math.sqrt(max(sig_last[7], 1e-4) ** 2 + 1e-4),
                                  math.radians(config.heading_sigma_deg))
                sig_r[BG] = sig_last[9:12]
                sig_r[BA] = sig_last[12:15]
                P[:n, :n] = np.diag(sig_r ** 2)
                P[np.ix_(keep, keep)] = P_keep
                P[6, 6] += 1e-4
                P[7, 7] += 1e-4
                yaw_free = True
                coasting = False
                clone_epoch = -10
                t_heading = t_e
                heading_row = i_cur - 1
                segment += 1  # the covariance was reset: a smoother starts afresh here
        aid = not withheld and not coasting
        if not aid:
            aiding[i_last:i_cur] = 0
            sl = slice(int(tab.ep_start[e]), int(tab.ep_start[e + 1]))
            k_s = sl.stop - sl.start
            rec_i[k_rec:k_rec + k_s, 0] = tab_sat[sl]
            rec_i[k_rec:k_rec + k_s, 1] = KIND_PR
            rec_i[k_rec:k_rec + k_s, 2] = 0
            rec_i[k_rec:k_rec + k_s, 3] = R_OUTAGE if withheld else R_HEADING
            rec_i[k_rec:k_rec + k_s, 4] = tab_slip[sl] != 0
            rec_t[k_rec:k_rec + k_s] = t_e
            k_rec += k_s
            clone_epoch = -10
            continue
        if use_tdcp is False and i_cur > 0:
            w_b[:] = w_imu[i_cur - 1] - sens[0:3]
        j_st = n_st if store else 0
        k0 = k_rec
        k_rec, n_used = epoch_kernel(
            e, t_e, t_nav, n, use_tdcp, clone_epoch == e - 1, yaw_free, x_nav, sens, P, dx,
            u, lever, w_b, clone, noise, tab_sat, tab_slip, white_sig,
            tab.pr_start, pr.row, pr.sat, pr.pr_m, pr.r_s_e_m, pr.dts_m, pr.delay_m,
            pr.sigma_m, tab.iv_start, iv.sat, iv.z_m, iv.r_s0_e_m, iv.r_s1_e_m, iv.ddts_m,
            iv.ddelay_m, iv.sigma_m, tab.dop_start, dop.sat, dop.z_mps, dop.r_s_e_m,
            dop.v_s_e_mps, dop.dts_rate_mps, dop.sigma_mps, rec_i, rec_f, k_rec,
            st_prior[j_st], st_post[j_st], st_dx[j_st], store, ob, k_slots, pr_slot, pr_eph,
            pr_iono, pr_slow2, bpar, bs2, bnom, owner, owner_eph, bt, st_bphi[j_st], iv_wu)
        rec_t[k0:k_rec] = t_e
        if store:
            st_phi[j_st] = phi
            phi[:] = np.eye(n)
        if i_cur > 0:
            out_nav[i_cur - 1] = x_nav
            out_sens[i_cur - 1] = sens
            out_sig[i_cur - 1] = np.diag(P)[:n]
        clone_epoch = e
        ep_t[n_st], ep_i[n_st], ep_n[n_st], ep_seg[n_st] = t_e, i_cur - 1, n_used, segment
        n_st += 1
    if i_cur < N:
        em.propagate(x_nav, sens, P, t_imu, w_imu, f_imu, i_cur, N, t_nav, rows_f, cols_f,
                     n, qd, yaw_free, k_sf, out_nav, out_sig, out_sens, phi, False, COV_DT_S)
    if progress is not None:
        progress(1.0)
    out_sig = np.sqrt(np.maximum(out_sig, 0.0), out=out_sig)  # variances → 1σ
    sol = _solution(t_imu, out_nav, out_sig, out_sens, aiding, layout, i_start, heading_row)
    echo = {"filter": config.variant, "point": "imu", "states": n,
            "t_heading_valid_gps_s": t_heading, "alignment": "static" if static else "in-flight",
            "outages_s": [list(o) for o in outages],
            "pseudorange_errors": {
                "model": "range-bias states", "slots": k_slots,
                "iono_scale_sigma": math.sqrt(bpar[3]), "iono_common_share": share,
                "iono_residual_tau_s": float(bpar[0]), "orbit_error_tau_s": float(bpar[1]),
                "code_multipath_sigma_m": float(sig_mp), "code_multipath_source": mp_source,
                "code_white_excess_m2": float(mp_c), "code_multipath_tau_s": float(bpar[2]),
                "iono_scale_at_end": float(bnom[0]),
                "iono_scale_sigma_at_end": math.sqrt(max(P[ob, ob], 0.0))},
            "temp_rate_degc_per_s": temp_rate,
            "clock_jumps_gps_s": gn.clock_jump_epochs.tolist(),
            "config": config.echo(), "sources": list(log.meta.sources)}
    ri = rec_i[:k_rec]
    meas = pd.DataFrame({
        "t_gps_s": rec_t[:k_rec], "sat": tab.index.codes.sat_ids[ri[:, 0]],
        "kind": np.asarray(KINDS, dtype=object)[ri[:, 1]], "used": ri[:, 2] == 1,
        "reason": np.asarray(REJECT_REASONS, dtype=object)[ri[:, 3]], "slip": ri[:, 4] == 1,
        "innovation": rec_f[:k_rec, 0], "innovation_var": rec_f[:k_rec, 1],
        "sigma": rec_f[:k_rec, 2]})
    epochs = pd.DataFrame({"t_gps_s": ep_t[:n_st], "imu_index": ep_i[:n_st],
                           "n_used": ep_n[:n_st]})
    fs = None
    if store:
        E = n_st
        fs = ForwardStore(n, st_prior[:E], st_post[:E], st_dx[:E], st_phi[:E],
                          ep_seg[:E].copy(), t_imu[ep_i[:E]], st_bphi[:E])
    return FilterResult(NavSolution(sol, name=config.variant, config=echo), meas, epochs, echo,
                        fs)


KIND_PR, KIND_TDCP, KIND_DOPPLER = 0, 1, 2
KINDS = ("pr", "tdcp", "doppler")
R_NONE, R_GATE, R_SLIP, R_OUTAGE, R_NO_PREVIOUS, R_HEADING, R_MISSING = range(7)
_OUTCOME_REASON = np.array([R_NONE, R_GATE, R_MISSING], dtype=np.int64)
CLONE_IDX = np.r_[0:3, 6:9, CLK].astype(np.int64)
"""Filter states copied into the clone: POS, ATT, CLK."""
NCLONE_F = 25
"""Clone record: antenna ECEF (3), clock m (1), C_ne (9, row-major), l_n (3), Ĉ_nb (9,
row-major, for the carrier-phase wind-up)."""


@njit(cache=True)
def _nominal(x_nav: FloatArray, sens: FloatArray, lever: FloatArray, t_e: float,
             t_nav: float, Cnb: FloatArray, Cne: FloatArray, l_n: FloatArray,
             r_a: FloatArray) -> float:
    """Ĉ_nb, C_ne, l_n = Ĉ_nb l and the antenna ECEF at the epoch's true reception time
    (IMU point moved by v Δt_x); returns Δt_x."""
    em.dcm_into(x_nav, Cnb)
    lat, lon, h = x_nav[0], x_nav[1], x_nav[2]
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    Cne[0, 0], Cne[0, 1], Cne[0, 2] = -sl * co, -sl * so, cl
    Cne[1, 0], Cne[1, 1], Cne[1, 2] = -so, co, 0.0
    Cne[2, 0], Cne[2, 1], Cne[2, 2] = -cl * co, -cl * so, -sl
    for i in range(3):
        l_n[i] = Cnb[i, 0] * lever[0] + Cnb[i, 1] * lever[1] + Cnb[i, 2] * lever[2]
    dt_x = (t_e - sens[6] / C_MPS) - t_nav
    re = A_M / math.sqrt(1.0 - E2 * sl * sl)
    r_a[0] = (re + h) * cl * co
    r_a[1] = (re + h) * cl * so
    r_a[2] = (re * (1.0 - E2) + h) * sl
    for i in range(3):
        for j in range(3):
            r_a[i] += Cne[j, i] * (x_nav[3 + j] * dt_x + l_n[j])
    return dt_x


def level_correlation(P: FloatArray, C_nb: FloatArray) -> None:
    """Tilt errors of a levelling are the accelerometer bias errors over g.

    At rest the levelled attitude makes the measured specific force consistent, so
    δv̇ = −[f_n×] δψ − Ĉ δb_a = 0 with f_n = (0, 0, −g): δψ_N = (Ĉ δb_a)_E / g,
    δψ_E = −(Ĉ δb_a)_N / g.  P's tilt block and its cross-covariance with the
    accelerometer bias (its block of P as set) are set accordingly, so that aiding at
    rest, which sees only the sum, does not shrink either.
    """
    g = 9.81
    M = np.zeros((2, 3))
    M[0] = C_nb[1] / g
    M[1] = -C_nb[0] / g
    Sb = P[BA, BA]
    P[6:8, 6:8] = M @ Sb @ M.T
    P[6:8, BA] = M @ Sb
    P[BA, 6:8] = (M @ Sb).T


@njit(cache=True)
def _antenna_axes(Cne: FloatArray, Cnb: FloatArray) -> FloatArray:
    """C_ea = C_neᵀ Ĉ_nb C_ba of an antenna with boresight −z_b
    (:data:`mavpost.gnss.windup.C_BA_UP`); 3×3 products written out (a BLAS call
    costs more than the product)."""
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            M[i, j] = Cne[0, i] * Cnb[0, j] + Cne[1, i] * Cnb[1, j] + Cne[2, i] * Cnb[2, j]
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = (M[i, 0] * C_BA_UP[0, j] + M[i, 1] * C_BA_UP[1, j]
                         + M[i, 2] * C_BA_UP[2, j])
    return out


def _windup_inputs(tab: Any, iv: Any) -> FloatArray:
    """(T, 13) per TDCP row: λ, then x̂_s, ŷ_s of the satellite at the earlier and the
    later epoch (:func:`mavpost.gnss.windup.satellite_axes`, nominal yaw steering): the
    rows' own axes (the layer computes them with the rows), else computed here."""
    out = np.zeros((iv.z_m.size, 13))
    if iv.z_m.size == 0:
        return out
    if iv.x_s0_e.shape[0] == iv.z_m.size and iv.lam_m.size == iv.z_m.size:
        out[:, 0] = iv.lam_m
        out[:, 1:4], out[:, 4:7] = iv.x_s0_e, iv.y_s0_e
        out[:, 7:10], out[:, 10:13] = iv.x_s1_e, iv.y_s1_e
        return out
    out[:, 0] = tab.lam_m[iv.row1]
    out[:, 1:4], out[:, 4:7] = satellite_axes(iv.r_s0_e_m, sun_position_e(tab.t_rx_s[iv.row0]))
    out[:, 7:10], out[:, 10:13] = satellite_axes(iv.r_s1_e_m,
                                                 sun_position_e(tab.t_rx_s[iv.row1]))
    return out


@njit(cache=True)
def _apply_kernel(x_nav: FloatArray, sens: FloatArray, dx: FloatArray, n: int) -> None:
    """Feed the error estimate back into the nominal state (closed loop)."""
    lat, h = x_nav[0], x_nav[2]
    s = math.sin(lat)
    w = math.sqrt(1.0 - E2 * s * s)
    rn = A_M * (1.0 - E2) / (w * w * w) + h
    re = A_M / w + h
    x_nav[0] += dx[0] / rn
    x_nav[1] += dx[1] / (re * math.cos(lat))
    x_nav[2] -= dx[2]
    for i in range(3):
        x_nav[3 + i] += dx[3 + i]
    # q ← normalise(quat_from_rotvec(δψ) ⊗ q)
    vx, vy, vz = dx[6], dx[7], dx[8]
    th = math.sqrt(vx * vx + vy * vy + vz * vz)
    pw = math.cos(th / 2)
    hs = 0.5 if th == 0.0 else math.sin(th / 2) / th
    px, py, pz = hs * vx, hs * vy, hs * vz
    qw, qx, qy, qz = x_nav[6], x_nav[7], x_nav[8], x_nav[9]
    a = pw * qw - px * qx - py * qy - pz * qz
    b = pw * qx + px * qw + py * qz - pz * qy
    c = pw * qy - px * qz + py * qw + pz * qx
    d = pw * qz + px * qy - py * qx + pz * qw
    nq = math.sqrt(a * a + b * b + c * c + d * d)
    x_nav[6], x_nav[7], x_nav[8], x_nav[9] = a / nq, b / nq, c / nq, d / nq
    for i in range(6):
        sens[i] += dx[9 + i]
    sens[6] += dx[15]
    sens[7] += dx[16]
    if n == 20:
        for i in range(3):
            sens[8 + i] += dx[17 + i]


@njit(cache=True)
def _record(rec_i: IntArray, rec_f: FloatArray, k: int, sat: int, kind: int, used: int,
            reason: int, slip: int, nu: float, s: float, sig: float) -> None:
    rec_i[k, 0], rec_i[k, 1], rec_i[k, 2], rec_i[k, 3], rec_i[k, 4] = sat, kind, used, \
        reason, slip
    rec_f[k, 0], rec_f[k, 1], rec_f[k, 2] = nu, s, sig


@njit(cache=True)
def _update_rows(P: FloatArray, dx: FloatArray, H: FloatArray, y: FloatArray,
                 r: FloatArray, r_gate: FloatArray, gate: float, u: FloatArray,
                 sat: IntArray, slip: IntArray, sig: FloatArray, kind: int,
                 rec_i: IntArray, rec_f: FloatArray, k: int, skip0: int, skip1: int
                 ) -> tuple[int, int]:
    """Sequential updates of the rows, recorded from record k; (records, rows used).
    States skip0 … skip1−1 are left out (:func:`~mavpost.fusion.kalman.sequential_updates`)."""
    S = y.size
    outcome = np.empty(S, dtype=np.int64)
    nu = np.empty(S)
    sv = np.empty(S)
    n_used = sequential_updates(P, dx, H, y, r, r_gate, gate, u, outcome, nu, sv, skip0,
                                skip1)
    for j in range(S):
        _record(rec_i, rec_f, k + j, sat[j], kind, 1 if outcome[j] == USED else 0,
                _OUTCOME_REASON[outcome[j]], slip[j], nu[j], sv[j], sig[j])
    return k + S, n_used


@njit(cache=True)
def _rows3(v: FloatArray, S: int) -> FloatArray:
    out = np.empty((S, 3))
    for j in range(S):
        out[j, 0], out[j, 1], out[j, 2] = v[0], v[1], v[2]
    return out


@njit(cache=True)
def epoch_kernel(e: int, t_e: float, t_nav: float, n: int, use_tdcp: bool,
                 has_clone: bool, yaw_free: bool, x_nav: FloatArray, sens: FloatArray,
                 P: FloatArray, dx: FloatArray, u: FloatArray, lever: FloatArray,
                 w_b: FloatArray, clone: FloatArray, noise: FloatArray,
                 tab_sat: IntArray, tab_slip: IntArray, white_sig: FloatArray,
                 pr_start: IntArray, pr_row: IntArray, pr_sat: IntArray, pr_z: FloatArray,
                 pr_rs: FloatArray, pr_dts: FloatArray, pr_delay: FloatArray,
                 pr_sig: FloatArray,
                 iv_start: IntArray, iv_sat: IntArray, iv_z: FloatArray, iv_rs0: FloatArray,
                 iv_rs1: FloatArray, iv_ddts: FloatArray, iv_ddelay: FloatArray,
                 iv_sig: FloatArray,
                 dp_start: IntArray, dp_sat: IntArray, dp_z: FloatArray, dp_rs: FloatArray,
                 dp_vs: FloatArray, dp_dtsr: FloatArray, dp_sig: FloatArray,
                 rec_i: IntArray, rec_f: FloatArray, k: int,
                 P_prior: FloatArray, P_post: FloatArray, dx_out: FloatArray,
                 store: bool, ob: int, k_slots: int, pr_slot: IntArray, pr_eph: IntArray,
                 pr_iono: FloatArray, pr_slow2: FloatArray, bpar: FloatArray,
                 bs2: FloatArray, bnom: FloatArray, owner: IntArray, owner_eph: IntArray,
                 bt: FloatArray, bphi_out: FloatArray, iv_wu: FloatArray
                 ) -> tuple[int, int]:
    """All GNSS updates of one aided epoch, the closed-loop reset and the new clone.

    TDCP (or Doppler) rows, then pseudorange rows, each scalar after its χ² test
    (:func:`mavpost.fusion.kalman.sequential_updates`); the estimate is fed back into
    ``x_nav``/``sens``; the clone (P rows/columns and ``clone``) is taken from the
    corrected state.  Records every row into ``rec_i`` (sat, kind, used, reason, slip)
    and ``rec_f`` (innovation, its variance, σ) from index ``k``.  ``noise[0]`` is the
    χ² gate.  With ``store``: P before
    the update into ``P_prior``, P after it (before the clone) into ``P_post`` and the
    correction into ``dx_out`` (for the RTS smoother).  Returns (next record, rows used).

    Range-bias states (:mod:`mavpost.fusion.rangebias`) from index ``ob``: ``k_slots``
    slots, per pseudorange row its slot, ephemeris record, Klobuchar delay and slow-bias
    variance; ``bpar`` their τ and σ²; ``bs2``, ``bnom``, ``owner``, ``owner_eph`` the
    block's stationary variances, nominal values and slot owners (updated in place);
    ``bt[0]`` the time they were last propagated to; ``bphi_out`` receives their
    transition since then.  ``iv_wu`` (TDCP rows, 13): λ and the satellite dipole axes
    x̂_s, ŷ_s at both epochs for the wind-up (no rows: no wind-up correction).
    """
    m = P.shape[0]
    gate = noise[0]
    a, b = pr_start[e], pr_start[e + 1]
    rb.decay(P, bnom, ob, k_slots, t_e - bt[0] if math.isfinite(bt[0]) else 0.0, bpar,
             bs2, bphi_out)
    bt[0] = t_e
    rb.prepare_rows(P, bnom, ob, k_slots, pr_slot[a:b], pr_sat[a:b], pr_eph[a:b],
                    pr_slow2[a:b], bpar, bs2, owner, owner_eph, bphi_out)
    if store:
        for i in range(m):
            for j in range(m):
                P_prior[i, j] = P[i, j]
    Cnb = np.empty((3, 3))
    Cne = np.empty((3, 3))
    l_n = np.empty(3)
    r_a = np.empty(3)
    dt_x = _nominal(x_nav, sens, lever, t_e, t_nav, Cnb, Cne, l_n, r_a)
    for i in range(m):
        dx[i] = 0.0
    n_used = 0
    S = b - a
    # the clone (the previous epoch's errors) is needed by the TDCP rows only: the
    # Doppler and pseudorange updates leave it out, as it is taken afresh at the end
    # of the epoch (kept whole when P_post is stored, which shows it)
    c_skip0, c_skip1 = (0, 0) if store else (n, n + CLONE_IDX.size)
    if use_tdcp:
        for j in range(a, b):
            if tab_slip[pr_row[j]] != 0:
                _record(rec_i, rec_f, k, tab_sat[pr_row[j]], KIND_TDCP, 0, R_SLIP, 1,
                        math.nan, math.nan, math.nan)
                k += 1
        c0, c1 = iv_start[e], iv_start[e + 1]
        St = c1 - c0
        if St > 0 and not has_clone:
            for j in range(c0, c1):
                _record(rec_i, rec_f, k, iv_sat[j], KIND_TDCP, 0, R_NO_PREVIOUS, 0,
                        math.nan, math.nan, math.nan)
                k += 1
        elif St > 0:
            zh, g0m, g1 = tdcp_kernel(_rows3(clone[0:3], St), _rows3(r_a, St),
                                      np.full(St, sens[6] - clone[3]), iv_rs0[c0:c1],
                                      iv_rs1[c0:c1], iv_ddts[c0:c1], iv_ddelay[c0:c1])
            if iv_wu.shape[0] > 0:  # carrier-phase wind-up at the attitude of both epochs
                wu = iv_wu[c0:c1]
                dw = windup_change_kernel(
                    clone[0:3], _antenna_axes(clone[4:13].reshape(3, 3),
                                              clone[16:25].reshape(3, 3)),
                    r_a, _antenna_axes(Cne, Cnb), iv_rs0[c0:c1],
                    wu[:, 1:4], wu[:, 4:7], iv_rs1[c0:c1], wu[:, 7:10], wu[:, 10:13])
                for j in range(St):
                    zh[j] += wu[j, 0] * dw[j]
            H = np.zeros((St, m))
            antenna_rows_into(g1, Cne, l_n, dt_x, H)
            clone_rows_into(-g0m, clone[4:13].reshape(3, 3), clone[13:16], n, H)
            r = iv_sig[c0:c1] ** 2
            k, nu = _update_rows(P, dx, H, iv_z[c0:c1] - zh, r, r, gate, u,
                                 iv_sat[c0:c1], np.zeros(St, dtype=np.int64),
                                 iv_sig[c0:c1], KIND_TDCP, rec_i, rec_f, k, 0, 0)
            n_used += nu
    else:
        c0, c1 = dp_start[e], dp_start[e + 1]
        Sd = c1 - c0
        if Sd > 0:
            # antenna velocity v + Ĉ (ω̂_ib × l) (Earth rate in ω neglected: 7e-5 rad/s)
            wl = np.empty(3)
            wl[0] = w_b[1] * lever[2] - w_b[2] * lever[1]
            wl[1] = w_b[2] * lever[0] - w_b[0] * lever[2]
            wl[2] = w_b[0] * lever[1] - w_b[1] * lever[0]
            v_lev = np.empty(3)
            v_a = np.empty(3)
            for i in range(3):
                v_lev[i] = Cnb[i, 0] * wl[0] + Cnb[i, 1] * wl[1] + Cnb[i, 2] * wl[2]
            for i in range(3):
                v_a[i] = (Cne[0, i] * (x_nav[3] + v_lev[0]) + Cne[1, i] * (x_nav[4] + v_lev[1])
                          + Cne[2, i] * (x_nav[5] + v_lev[2]))
            zh, gr, gv = doppler_kernel(_rows3(r_a, Sd), _rows3(v_a, Sd),
                                        np.full(Sd, sens[7]), dp_rs[c0:c1], dp_vs[c0:c1],
                                        dp_dtsr[c0:c1])
            H = np.zeros((Sd, m))
            velocity_rows_into(gv, Cne, v_lev, gr, l_n, H)
            r = dp_sig[c0:c1] ** 2
            k, nu = _update_rows(P, dx, H, dp_z[c0:c1] - zh, r, r, gate, u,
                                 dp_sat[c0:c1], np.zeros(Sd, dtype=np.int64),
                                 dp_sig[c0:c1], KIND_DOPPLER, rec_i, rec_f, k, c_skip0,
                                 c_skip1)
            n_used += nu
    if S > 0:
        clk = np.full(S, sens[6])
        zh, g = pseudorange_kernel(_rows3(r_a, S), clk, pr_rs[a:b], pr_dts[a:b],
                                   pr_delay[a:b])
        H = np.zeros((S, m))
        antenna_rows_into(g, Cne, l_n, dt_x, H)
        rb.rows_into(H, ob, k_slots, pr_slot[a:b], pr_iono[a:b], bnom, zh)
        r = np.empty(S)
        slip = np.empty(S, dtype=np.int64)
        for j in range(S):
            r[j] = white_sig[pr_row[a + j]] ** 2
            slip[j] = 1 if tab_slip[pr_row[a + j]] != 0 else 0
        k, nu = _update_rows(P, dx, H, pr_z[a:b] - zh, r, r, gate, u, pr_sat[a:b],
                             slip, np.sqrt(r), KIND_PR, rec_i, rec_f, k, c_skip0, c_skip1)
        n_used += nu
    # closed-loop reset
    _apply_kernel(x_nav, sens, dx, n)
    for i in range(bnom.size):
        bnom[i] += dx[ob + i]
    if not yaw_free:
        for j in range(m):
            P[8, j] = 0.0
            P[j, 8] = 0.0
    if store:
        for i in range(m):
            dx_out[i] = dx[i]
            for j in range(m):
                P_post[i, j] = P[i, j]
    # clone of this epoch's errors (after the update)
    for i in range(CLONE_IDX.size):
        for j in range(m):
            P[n + i, j] = P[CLONE_IDX[i], j]
    for i in range(m):
        for j in range(CLONE_IDX.size):
            P[i, n + j] = P[i, CLONE_IDX[j]]
    _nominal(x_nav, sens, lever, t_e, t_nav, Cnb, Cne, l_n, r_a)
    clone[0:3] = r_a
    clone[3] = sens[6]
    clone[4:13] = Cne.reshape(9)
    clone[13:16] = l_n
    clone[16:25] = Cnb.reshape(9)
    return k, n_used



@njit(cache=True)
def run_aided_epochs(e0: int, e1: int, t_ep: FloatArray, withheld: npt.NDArray[np.bool_],
               ist: IntArray, tst: FloatArray, segment: int, n: int, use_tdcp: bool,
               x_nav: FloatArray, sens: FloatArray, P: FloatArray, dx: FloatArray,
               u: FloatArray, lever: FloatArray, w_b: FloatArray, clone: FloatArray,
               noise: FloatArray, t_imu: FloatArray, w_imu: FloatArray, f_imu: FloatArray,
               rows_f: IntArray, cols_f: IntArray, qd: FloatArray, k_sf: FloatArray,
               out_nav: FloatArray, out_var: FloatArray, out_sens: FloatArray,
               aiding: npt.NDArray[np.int8], phi: FloatArray, store: bool,
               ep_start: IntArray, tab_sat: IntArray, tab_slip: IntArray,
               white_sig: FloatArray,
               pr_start: IntArray, pr_row: IntArray, pr_sat: IntArray, pr_z: FloatArray,
               pr_rs: FloatArray, pr_dts: FloatArray, pr_delay: FloatArray,
               pr_sig: FloatArray,
               iv_start: IntArray, iv_sat: IntArray, iv_z: FloatArray, iv_rs0: FloatArray,
               iv_rs1: FloatArray, iv_ddts: FloatArray, iv_ddelay: FloatArray,
               iv_sig: FloatArray,
               dp_start: IntArray, dp_sat: IntArray, dp_z: FloatArray, dp_rs: FloatArray,
               dp_vs: FloatArray, dp_dtsr: FloatArray, dp_sig: FloatArray,
               rec_i: IntArray, rec_f: FloatArray, rec_t: FloatArray,
               st_prior: FloatArray, st_post: FloatArray, st_dx: FloatArray,
               st_phi: FloatArray, ep_t: FloatArray, ep_i: IntArray, ep_n: IntArray,
               ep_seg: IntArray, ob: int, k_slots: int, pr_slot: IntArray,
               pr_eph: IntArray, pr_iono: FloatArray, pr_slow2: FloatArray,
               bpar: FloatArray, bs2: FloatArray, bnom: FloatArray, owner: IntArray,
               owner_eph: IntArray, bt: FloatArray, st_bphi: FloatArray,
               iv_wu: FloatArray) -> None:
    """Epochs e0 … e1−1 once the heading is known: propagate to each epoch, then its
    updates (:func:`epoch_kernel`), or record it as withheld (outage).  The loop
    :func:`run_filter` runs in Python before the heading is known, compiled: the
    changing scalars travel in ``ist`` (IMU index, record count, stored epochs, epoch of
    the clone) and ``tst`` (time of the state)."""
    i_cur, k_rec, n_st, clone_epoch = ist[0], ist[1], ist[2], ist[3]
    t_nav = tst[0]
    for e in range(e0, e1):
        t_e = t_ep[e]
        if t_e < t_nav:
            continue
        i1 = np.searchsorted(t_imu, t_e + 1e-6, side="right")
        i_last = i_cur
        if i1 > i_cur:
            t_nav = em.propagate(x_nav, sens, P, t_imu, w_imu, f_imu, i_cur, i1, t_nav,
                                 rows_f, cols_f, n, qd, True, k_sf, out_nav, out_var,
                                 out_sens, phi, store, COV_DT_S)
            i_cur = i1
        if withheld[e]:
            for i in range(i_last, i_cur):
                aiding[i] = 0
            for r in range(ep_start[e], ep_start[e + 1]):
                _record(rec_i, rec_f, k_rec, tab_sat[r], KIND_PR, 0, R_OUTAGE,
                        1 if tab_slip[r] != 0 else 0, math.nan, math.nan, math.nan)
                rec_t[k_rec] = t_e
                k_rec += 1
            clone_epoch = -10
            continue
        if i_cur > 0:
            for i in range(3):
                w_b[i] = w_imu[i_cur - 1, i] - sens[i]
        j_st = n_st if store else 0
        k0 = k_rec
        k_rec, n_used = epoch_kernel(
            e, t_e, t_nav, n, use_tdcp, clone_epoch == e - 1, True, x_nav, sens, P, dx, u,
            lever, w_b, clone, noise, tab_sat, tab_slip, white_sig, pr_start, pr_row,
            pr_sat, pr_z, pr_rs, pr_dts, pr_delay, pr_sig, iv_start, iv_sat, iv_z,
            iv_rs0, iv_rs1, iv_ddts, iv_ddelay, iv_sig, dp_start, dp_sat, dp_z, dp_rs,
            dp_vs, dp_dtsr, dp_sig, rec_i, rec_f, k_rec, st_prior[j_st], st_post[j_st],
            st_dx[j_st], store, ob, k_slots, pr_slot, pr_eph, pr_iono, pr_slow2, bpar, bs2,
            bnom, owner, owner_eph, bt, st_bphi[j_st], iv_wu)
        for k in range(k0, k_rec):
            rec_t[k] = t_e
        if store:
            for i in range(n):
                for j in range(n):
                    st_phi[j_st, i, j] = phi[i, j]
                    phi[i, j] = 1.0 if i == j else 0.0
        if i_cur > 0:
            for i in range(x_nav.size):
                out_nav[i_cur - 1, i] = x_nav[i]
            for i in range(sens.size):
                out_sens[i_cur - 1, i] = sens[i]
            for i in range(n):
                out_var[i_cur - 1, i] = P[i, i]
        clone_epoch = e
        ep_t[n_st] = t_e
        ep_i[n_st] = i_cur - 1
        ep_n[n_st] = n_used
        ep_seg[n_st] = segment
        n_st += 1
    ist[0], ist[1], ist[2], ist[3] = i_cur, k_rec, n_st, clone_epoch
    tst[0] = t_nav



def _solution(t: FloatArray, nav: FloatArray, sig: FloatArray, sens: FloatArray,
              aiding: npt.NDArray[np.int8], layout: StateLayout, i_start: int,
              heading_row: int) -> pd.DataFrame:
    """The solution table (:func:`mavpost.fusion.closedloop.solution_table`), the heading
    valid from sample ``heading_row`` on (−1: never)."""
    t_heading = math.nan if heading_row < 0 else float(t[max(heading_row, i_start)])
    return solution_table(t, nav, sig, sens, aiding, layout, i_start, t_heading)


__all__ = ["FilterResult", "parse_outage", "resample", "run_filter"]


def parse_outage(text: str) -> tuple[float, float]:
    """``"START:DURATION"`` (seconds) → (start, duration); ConfigError when malformed."""
    from mavpost.errors import ConfigError

    a, sep, b = text.partition(":")
    try:
        start, dur = float(a), float(b)
    except ValueError:
        start, dur = math.nan, math.nan
    if not sep or not (math.isfinite(start) and math.isfinite(dur)) or start < 0 or dur <= 0:
        raise ConfigError(f"GNSS outage {text!r}: give START:DURATION in seconds from the "
                          "log start, e.g. 400:30")
    return start, dur


def resample(result: FilterResult, rate_hz: float) -> FilterResult:
    """The result with its solution thinned to about ``rate_hz``: the first sample at or
    after each whole multiple of 1/rate_hz in GPS time; measurements and epochs unchanged."""
    from mavpost.errors import ConfigError

    if not rate_hz > 0:
        raise ConfigError(f"--rate {rate_hz}: give a positive output rate in Hz")
    tab = result.solution.table
    slot = np.floor(tab["t_gps_s"].to_numpy() * rate_hz + 1e-4)  # whole multiples of 1/rate
    keep = np.concatenate([[True], np.diff(slot) > 0])
    sol = NavSolution(tab.loc[keep].reset_index(drop=True), result.solution.name,
                      {**result.config, "rate_hz": rate_hz})
    return FilterResult(sol, result.measurements, result.epochs,
                        {**result.config, "rate_hz": rate_hz}, result.store)
