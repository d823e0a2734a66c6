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

**Multipath** on the code is time-correlated (τ of tens of seconds), and the model
errors (broadcast orbit and clock, residual ionosphere and troposphere) for tens of
minutes, so 4 Hz pseudoranges are not independent.  The filter *inflates*: a
pseudorange updates with the variance σ_w² + σ_mp² · 2τ_mp/Δt + σ_model² · 2τ_b/Δt
(σ_w the elevation-scaled datasheet noise, σ_mp, τ_mp the profile's multipath figures,
σ_model from the URA and the size of the corrections, τ_b the profile's model-error
correlation time, Δt the epoch interval): the variance a white measurement needs to
carry no more information than the correlated one.  The innovation test uses the
single-epoch variance σ_w² + σ_mp² + σ_model², so a 50 m outlier is still caught.

**Alignment.**  With a static period at the start (GNSS speed below 0.5 m/s for at
least 10 s): levelling and gyro biases from it (:func:`mavpost.ins.alignment.level`);
the heading is unknown (kept out of the covariance) until the GNSS ground speed exceeds
``heading_speed_mps``; between the start of motion and then the filter coasts.  At that
epoch attitude and velocity are turned about the vertical so the INS velocity points
along the GNSS velocity, and the position is reset to the GNSS one.  Without a static
period (a log that begins in the air) the filter starts at the first epoch above that
speed: yaw = course over ground, pitch = flight-path angle, roll from the coordinated
turn (tan φ = V χ̇ / g).  ``heading_valid`` in the solution and
``t_heading_valid_gps_s`` in its config say when the heading became valid; while the
filter coasts before then, the horizontal position and velocity are NaN (they follow a
guessed heading).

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
from scipy.special import chdtri

from mavpost.errors import DataError
from mavpost.fusion import errormodel as em
from mavpost.fusion.config import FilterConfig
from mavpost.fusion.gnss_input import model_config, prepare_gnss
from mavpost.fusion.kalman import innovation_variance, joseph_update
from mavpost.fusion.measurements import add_clone_rows, antenna_rows, velocity_rows
from mavpost.fusion.states import ATT, BA, BG, CLK, DRIFT, GDRIFT, POS, VEL, StateLayout
from mavpost.geo.frames import C_ne as C_ne_of
from mavpost.geo.frames import ecef_from_lla, lla_from_ecef
from mavpost.geo.rotations import (
    C_from_euler,
    C_from_quat,
    euler_from_quat,
    quat_correct,
    quat_from_C,
)
from mavpost.geo.wgs84 import C_MPS, meridian_radius, transverse_radius
from mavpost.gnss.models import doppler_model, pseudorange_model, tdcp_model
from mavpost.gnss.pipeline import GnssConfig, velocity_at_epochs
from mavpost.gnss.spp import SppConfig, spp_log
from mavpost.gnss.tdcp import velocity_tdcp
from mavpost.ins import strapdown as sd
from mavpost.ins.alignment import level
from mavpost.log import IMU_ACC, IMU_GYRO, NAV_SOLUTION, FlightLog, NavSolution

FloatArray = npt.NDArray[np.float64]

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


def _rz(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _noise(cfg: FilterConfig, layout: StateLayout, temp_rate: float, t_log_s: float
           ) -> tuple[FloatArray, FloatArray]:
    """(n,) noise PSDs and (n,) initial σ of the sensor states (module docstring of
    :mod:`mavpost.fusion.config`)."""
    n = layout.n
    qd = np.zeros(n)
    qd[VEL] = cfg.acc_noise_mps2_rthz ** 2
    qd[ATT] = cfg.gyro_noise_rps_rthz ** 2
    rg = cfg.gyro_temp_coeff_rps_per_degc * temp_rate
    ra = cfg.acc_temp_coeff_mps2_per_degc * temp_rate
    qg = 2 * cfg.gyro_gm_sigma_rps ** 2 / cfg.gyro_gm_tau_s
    qa = 2 * cfg.acc_gm_sigma_mps2 ** 2 / cfg.acc_gm_tau_s + ra ** 2 * cfg.acc_gm_tau_s
    qd[BG] = qg if layout.gyro_drift else qg + rg ** 2 * cfg.gyro_gm_tau_s
    qd[BA] = qa
    qd[CLK] = C_MPS ** 2 * cfg.clock_h0 / 2
    qd[DRIFT] = C_MPS ** 2 * 2 * math.pi ** 2 * cfg.clock_h_minus2
    sig0 = np.zeros(n)
    if layout.gyro_drift:
        qd[GDRIFT] = rg ** 2 / max(t_log_s, 60.0)
        sig0[GDRIFT] = rg
    return qd, sig0


def _temp_rate(log: FlightLog, cfg: FilterConfig) -> float:
    """Largest heating rate of the IMU, °C/s, from the logged temperature (60 s means)."""
    imu = log.imu
    if imu is None or "temp_degc" not in imu.columns:
        return cfg.temp_rate_degc_per_s
    t = imu["t_gps_s"].to_numpy(np.float64)
    T = imu["temp_degc"].to_numpy(np.float64)
    ok = np.isfinite(T)
    if ok.sum() < 100 or t[ok][-1] - t[ok][0] < 120:
        return cfg.temp_rate_degc_per_s
    edges = np.arange(t[ok][0], t[ok][-1], 60.0)
    means = np.array([T[ok][(t[ok] >= a) & (t[ok] < a + 60)].mean() for a in edges])
    return float(np.max(np.abs(np.diff(means))) / 60.0) if means.size > 1 else \
        cfg.temp_rate_degc_per_s


@dataclass
class _Gnss:
    """GNSS-only quantities used to initialise the filter."""

    t: FloatArray
    r_e: FloatArray
    v_n: FloatArray
    clk_m: FloatArray
    drift_mps: FloatArray


def _gnss_init(log: FlightLog, cfg: FilterConfig) -> tuple[_Gnss, Any]:
    scfg = SppConfig(model=model_config(cfg))
    pos = spp_log(log, scfg)
    vcfg = GnssConfig(spp=scfg).velocity_config()
    assert log.gnss_obs is not None
    try:
        vel = velocity_tdcp(log.gnss_obs, log.ephemeris, pos.r_e_m, vcfg, iono=log.iono,
                            t_pos_gps_s=pos.t_gps_s)
        v_n, _, drift, _ = velocity_at_epochs(vel, pos.t_gps_s)
    except DataError:
        v_n = np.full((pos.t_gps_s.size, 3), np.nan)
        drift = np.full(pos.t_gps_s.size, np.nan)
    return _Gnss(pos.t_gps_s, pos.r_e_m, v_n, pos.clk_s[:, 0] * C_MPS, drift), pos


def run_filter(log: FlightLog, config: FilterConfig,
               outages: Sequence[tuple[float, float]] = (),
               progress: Callable[[float], None] | None = None) -> FilterResult:
    """Run the forward filter over a log.

    Args:
        log: :class:`~mavpost.log.FlightLog` with ``imu``, ``gnss_obs``, ``ephemeris``
            (and ``iono`` for the Klobuchar correction), ``meta.lever_arm_ba_b_m``.
        config: :class:`~mavpost.fusion.config.FilterConfig` (variant tdcp20, tdcp17,
            doppler20, doppler17).
        outages: (start, duration) pairs, s from the log start, without GNSS aiding.
        progress: called with the fraction done (0..1) after each epoch.
    Raises:
        DataError: no IMU, no GNSS, no GNSS solution to start from.
    """
    if config.variant not in ("tdcp20", "tdcp17", "doppler20", "doppler17"):
        raise DataError(f"filter {config.variant!r} is not available in this version; "
                        "use tdcp20, tdcp17, doppler20 or doppler17")
    if log.imu is None or len(log.imu) < 100:
        raise DataError("the log has no IMU samples; the inertial filter needs them")
    layout = StateLayout(config.n_states)
    n, m = layout.n, layout.n_aug
    use_tdcp = config.variant.startswith("tdcp")
    imu = log.imu
    t_imu = imu["t_gps_s"].to_numpy(np.float64)
    w_imu = np.ascontiguousarray(imu[IMU_GYRO].to_numpy(np.float64))
    f_imu = np.ascontiguousarray(imu[IMU_ACC].to_numpy(np.float64))
    lever = np.asarray(log.meta.lever_arm_ba_b_m if log.meta.lever_arm_ba_b_m is not None
                       else (0.0, 0.0, 0.0), dtype=np.float64)
    gi, spp_res = _gnss_init(log, config)
    gn = prepare_gnss(log, spp_res, config)
    tab = gn.table
    t_ep_all = tab.t_epoch_s
    t0_log = min(float(t_imu[0]), float(t_ep_all[0]))
    out_windows = [(t0_log + a, t0_log + a + d) for a, d in outages]
    temp_rate = _temp_rate(log, config)
    qd, sig_sens0 = _noise(config, layout, temp_rate, float(t_imu[-1] - t_imu[0]))
    rows_f, cols_f = em.sparsity(layout)
    # scale factor and misalignment as rate-dependent white noise over τ = 1 s
    k_sf = np.array([config.gyro_scale_factor ** 2 + config.gyro_misalignment_rad ** 2,
                     config.acc_scale_factor ** 2 + config.gyro_misalignment_rad ** 2])
    gate = float(chdtri(1.0, config.gate_probability))
    dt_ep = float(np.median(np.diff(t_ep_all))) if t_ep_all.size > 1 else 1.0
    infl = max(1.0, 2.0 * config.code_multipath_tau_s / dt_ep)
    infl_b = max(1.0, 2.0 * config.code_bias_tau_s / dt_ep)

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
        course = math.atan2(v[1], v[0])
        # course rate: slope of the unwrapped course over the epochs within ±1 s
        near = np.flatnonzero((np.abs(gi.t - gi.t[k]) <= 1.0)
                              & np.all(np.isfinite(gi.v_n), axis=1))
        chi = np.unwrap(np.arctan2(gi.v_n[near, 1], gi.v_n[near, 0]))
        chi_dot = (float(np.polyfit(gi.t[near] - gi.t[k], chi, 1)[0]) if near.size >= 3
                   else 0.0)
        vh = math.hypot(v[0], v[1])
        roll = math.atan(vh * chi_dot / 9.81)
        pitch = math.atan2(-v[2], vh)
        C0 = C_from_euler(roll, pitch, course)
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

    # --- outputs ------------------------------------------------------------------
    N = t_imu.size
    out_nav = np.full((N, sd.NX), np.nan)
    out_sig = np.full((N, n), np.nan)
    out_sens = np.full((N, 11), np.nan)
    aiding = np.ones(N, dtype=np.int8)
    recs: dict[str, list[Any]] = {k: [] for k in ("t_gps_s", "sat", "kind", "used", "reason",
                                                  "slip", "innovation", "innovation_var",
                                                  "sigma")}
    ep_t, ep_i, ep_n = [], [], []
    u = np.zeros(m)
    clone: dict[str, Any] | None = None
    coasting = False
    i_cur = i_start
    n_ep = t_ep_all.size
    heading_row = i_start if yaw_free else -1

    def record(t: float, sats: Any, kind: str, used: Any, reason: Any, slip: Any,
               nu: Any, s: Any, sig: Any) -> None:
        k_ = len(sats)
        recs["t_gps_s"].extend([t] * k_)
        recs["sat"].extend(list(sats))
        recs["kind"].extend([kind] * k_)
        recs["used"].extend(list(used))
        recs["reason"].extend(list(reason))
        recs["slip"].extend(list(slip))
        recs["innovation"].extend(list(nu))
        recs["innovation_var"].extend(list(s))
        recs["sigma"].extend(list(sig))

    for e in range(n_ep):
        t_e = float(t_ep_all[e])
        if t_e < t_nav:
            continue
        i1 = int(np.searchsorted(t_imu, t_e + 1e-6, side="right"))
        i_last = i_cur
        if i1 > i_cur:
            t_nav = em.propagate(x_nav, sens, P, t_imu, w_imu, f_imu, i_cur, i1, t_nav,
                                 rows_f, cols_f, n, qd, yaw_free, k_sf, out_nav, out_sig,
                                 out_sens)
            i_cur = i1
        if progress is not None and e % 200 == 0:
            progress(e / n_ep)
        sl = slice(int(tab.ep_start[e]), int(tab.ep_start[e + 1]))
        sats = tab.index.codes.sat_ids[tab.sat[sl]]
        k_s = sats.size
        withheld = any(a <= t_e < b for a, b in out_windows)
        # heading acquisition (static start)
        if not yaw_free:
            ge = int(np.argmin(np.abs(gi.t - t_e)))
            if t_e >= t_move - 1.0:
                coasting = True
            if (abs(gi.t[ge] - t_e) < 1e-3 and speed[ge] > config.heading_speed_mps
                    and okp[ge] and not withheld):
                v_ins = x_nav[3:6]
                d = (math.atan2(gi.v_n[ge, 1], gi.v_n[ge, 0]) - math.atan2(v_ins[1], v_ins[0]))
                R = _rz(d)
                Cn = R @ C_from_quat(x_nav[6:10])
                x_nav[6:10] = quat_from_C(Cn)
                x_nav[3:6] = gi.v_n[ge]
                lat, lon, _ = (float(a) for a in lla_from_ecef(gi.r_e[ge]))
                r_b = gi.r_e[ge] - C_ne_of(lat, lon).T @ (Cn @ lever)
                x_nav[0:3] = [float(a) for a in lla_from_ecef(r_b)]
                P[:n, :] = 0.0
                P[:, :n] = 0.0
                sig_r = sig0.copy()
                sig_r[VEL] = 0.3
                sig_r[ATT] = (math.sqrt(max(out_sig[i_cur - 1, 6], 1e-4) ** 2 + 1e-4),
                              math.sqrt(max(out_sig[i_cur - 1, 7], 1e-4) ** 2 + 1e-4),
                              math.radians(config.heading_sigma_deg))
                sig_r[BG] = out_sig[i_cur - 1, 9:12]
                sig_r[BA] = out_sig[i_cur - 1, 12:15]
                P[:n, :n] = np.diag(sig_r ** 2)
                yaw_free = True
                coasting = False
                clone = None
                t_heading = t_e
                heading_row = i_cur - 1
        aid = not withheld and not coasting
        if not aid:
            aiding[i_last:i_cur] = 0
            reason = "outage" if withheld else "heading_pending"
            record(t_e, sats, "pr", [False] * k_s, [reason] * k_s,
                   tab.slip[sl] != 0, [np.nan] * k_s, [np.nan] * k_s, [np.nan] * k_s)
            clone = None
            continue
        # nominal antenna position at the epoch (true reception time)
        Cnb = C_from_quat(x_nav[6:10])
        Cne = C_ne_of(x_nav[0], x_nav[1])
        l_n = Cnb @ lever
        dt_x = (t_e - sens[6] / C_MPS) - t_nav
        r_a = _antenna_e(x_nav, Cne, l_n, dt_x)
        dx = np.zeros(m)
        n_used = 0
        prow = tab.pseudorange_rows(e)
        # --- TDCP or Doppler -------------------------------------------------------
        if use_tdcp:
            trow = tab.tdcp_rows(e)
            slipped = prow.row[tab.slip[prow.row] != 0]
            record(t_e, tab.index.codes.sat_ids[tab.sat[slipped]], "tdcp",
                   [False] * slipped.size, ["slip"] * slipped.size, [True] * slipped.size,
                   [np.nan] * slipped.size, [np.nan] * slipped.size, [np.nan] * slipped.size)
            if trow.z_m.size:
                if clone is None or clone["epoch"] != e - 1:
                    k_t = trow.z_m.size
                    record(t_e, tab.index.codes.sat_ids[trow.sat], "tdcp", [False] * k_t,
                           ["no_previous"] * k_t, [False] * k_t, [np.nan] * k_t,
                           [np.nan] * k_t, [np.nan] * k_t)
                else:
                    zh, Ht, _ = tdcp_model(clone["r_a"], r_a, sens[6] - clone["clk"], trow)
                    H = antenna_rows(Ht[:, 3:6], Cne, l_n, dt_x, layout)
                    # the model's ∂/∂r_a0 is −∂ρ₀/∂r_a0; add_clone_rows wants ∂ρ₀/∂r_a0
                    add_clone_rows(H, -Ht[:, 0:3], clone["C_ne"], clone["l_n"], layout)
                    r = trow.sigma_m ** 2
                    out = _updates(P, dx, H, trow.z_m - zh, r, r, gate, u)
                    n_used += out[0]
                    record(t_e, tab.index.codes.sat_ids[trow.sat], "tdcp", *out[1:3],
                           [False] * trow.z_m.size, *out[3:], trow.sigma_m)
        else:
            drow = tab.doppler_rows(e)
            if drow.z_mps.size:
                # antenna velocity v + Ĉ (ω̂_ib × l) (Earth rate in ω neglected: 7e-5 rad/s)
                w_b = w_imu[max(i_cur - 1, 0)] - sens[0:3]
                v_lev_n = Cnb @ np.cross(w_b, lever)
                v_a_e = Cne.T @ (x_nav[3:6] + v_lev_n)
                zh, Hd, _ = doppler_model(r_a, v_a_e, sens[7], drow)
                H = velocity_rows(-Hd[:, 3:6], Cne, v_lev_n, layout, Hd[:, 0:3], l_n)
                r = drow.sigma_mps ** 2
                out = _updates(P, dx, H, drow.z_mps - zh, r, r, gate, u)
                n_used += out[0]
                record(t_e, tab.index.codes.sat_ids[drow.sat], "doppler", *out[1:3],
                       [False] * drow.z_mps.size, *out[3:], drow.sigma_mps)
        # --- pseudoranges --------------------------------------------------------------
        if prow.pr_m.size:
            zh, Hp_e, _ = pseudorange_model(r_a, np.array([sens[6]]), prow)
            H = antenna_rows(Hp_e[:, :3], Cne, l_n, dt_x, layout)
            sw2 = gn.white_sigma_m[prow.row] ** 2
            sm2 = np.maximum(prow.sigma_m ** 2 - sw2, 0.0)
            mp2 = config.code_multipath_sigma_m ** 2
            r_gate = sw2 + mp2 + sm2
            r = sw2 + mp2 * infl + sm2 * infl_b
            out = _updates(P, dx, H, prow.pr_m - zh, r, r_gate, gate, u)
            n_used += out[0]
            record(t_e, tab.index.codes.sat_ids[prow.sat], "pr", *out[1:3],
                   tab.slip[prow.row] != 0, *out[3:], np.sqrt(r))
        # --- closed-loop reset ----------------------------------------------------------
        _apply(x_nav, sens, dx, layout)
        if i_cur > 0:
            out_nav[i_cur - 1] = x_nav
            out_sens[i_cur - 1] = sens
            out_sig[i_cur - 1] = np.sqrt(np.maximum(np.diag(P)[:n], 0.0))
        if not yaw_free:
            P[8, :] = 0.0
            P[:, 8] = 0.0
        # --- clone (errors of this epoch, after the update) ------------------------------
        idx = np.r_[0:3, 6:9, CLK]
        P[n:, :] = P[idx, :]
        P[:, n:] = P[:, idx]
        Cnb = C_from_quat(x_nav[6:10])
        Cne = C_ne_of(x_nav[0], x_nav[1])
        l_n = Cnb @ lever
        dt_x = (t_e - sens[6] / C_MPS) - t_nav
        clone = {"r_a": _antenna_e(x_nav, Cne, l_n, dt_x), "clk": sens[6], "C_ne": Cne,
                 "l_n": l_n, "epoch": e}
        ep_t.append(t_e)
        ep_i.append(i_cur - 1)
        ep_n.append(n_used)
    if i_cur < N:
        em.propagate(x_nav, sens, P, t_imu, w_imu, f_imu, i_cur, N, t_nav, rows_f, cols_f,
                     n, qd, yaw_free, k_sf, out_nav, out_sig, out_sens)
    if progress is not None:
        progress(1.0)
    sol = _solution(t_imu, out_nav, out_sig, out_sens, aiding, layout, i_start, heading_row)
    echo = {"filter": config.variant, "point": "imu", "states": n,
            "t_heading_valid_gps_s": t_heading, "alignment": "static" if static else "in-flight",
            "outages_s": [list(o) for o in outages],
            "code_inflation": [infl, infl_b], "temp_rate_degc_per_s": temp_rate,
            "clock_jumps_gps_s": gn.clock_jump_epochs.tolist(),
            "config": config.echo(), "sources": list(log.meta.sources)}
    meas = pd.DataFrame(recs)
    epochs = pd.DataFrame({"t_gps_s": ep_t, "imu_index": ep_i, "n_used": ep_n})
    return FilterResult(NavSolution(sol, name=config.variant, config=echo), meas, epochs, echo)


def _antenna_e(x_nav: FloatArray, Cne: FloatArray, l_n: FloatArray, dt_x: float
               ) -> FloatArray:
    """(3,) antenna ECEF position: IMU point moved by v Δt_x, plus the lever arm l_n."""
    r_b = np.asarray(ecef_from_lla(x_nav[0], x_nav[1], x_nav[2]), dtype=np.float64)
    return np.asarray(r_b + Cne.T @ (x_nav[3:6] * dt_x + l_n))


def _updates(P: FloatArray, dx: FloatArray, H: FloatArray, y: FloatArray, r: FloatArray,
             r_gate: FloatArray, gate: float, u: FloatArray
             ) -> tuple[int, list[bool], list[str], list[float], list[float]]:
    """Sequential scalar updates of rows H (S, m) with innovations y at the nominal state.

    Each row is tested first: (y − h δx)² / (h P hᵀ + r_gate) > gate rejects it
    (``r_gate`` the single-epoch variance, ``r`` the one the update uses).
    Returns (number used, used, reason, innovation, innovation variance).
    """
    used: list[bool] = []
    reason: list[str] = []
    nus: list[float] = []
    ss: list[float] = []
    n = 0
    for j in range(H.shape[0]):
        if not math.isfinite(y[j]):
            used.append(False)
            reason.append("missing")
            nus.append(math.nan)
            ss.append(math.nan)
            continue
        s = innovation_variance(P, H[j], float(r[j]), u)
        nu = float(y[j] - H[j] @ dx)
        nus.append(nu)
        ss.append(s)
        if nu * nu / (s - r[j] + r_gate[j]) > gate:
            used.append(False)
            reason.append("gate")
            continue
        joseph_update(P, dx, H[j], float(y[j]), float(r[j]), s, u)
        used.append(True)
        reason.append("")
        n += 1
    return n, used, reason, nus, ss


def _apply(x_nav: FloatArray, sens: FloatArray, dx: FloatArray, layout: StateLayout) -> None:
    """Feed the error estimate back into the nominal state (closed loop)."""
    lat, h = x_nav[0], x_nav[2]
    rn = float(meridian_radius(lat)) + h
    re = float(transverse_radius(lat)) + h
    x_nav[0] += dx[0] / rn
    x_nav[1] += dx[1] / (re * math.cos(lat))
    x_nav[2] -= dx[2]
    x_nav[3:6] += dx[VEL]
    x_nav[6:10] = quat_correct(x_nav[6:10], dx[ATT])
    sens[0:3] += dx[BG]
    sens[3:6] += dx[BA]
    sens[6] += dx[CLK]
    sens[7] += dx[DRIFT]
    if layout.gyro_drift:
        sens[8:11] += dx[GDRIFT]


def _solution(t: FloatArray, nav: FloatArray, sig: FloatArray, sens: FloatArray,
              aiding: npt.NDArray[np.int8], layout: StateLayout, i_start: int,
              heading_row: int) -> pd.DataFrame:
    nav, sig, sens = nav[i_start:], sig[i_start:], sens[i_start:]
    t = t[i_start:]
    ok = np.isfinite(nav[:, 0])
    nav, sig, sens, t = nav[ok], sig[ok], sens[ok], t[ok]
    q = nav[:, 6:10]
    r, p, y = euler_from_quat(q)
    heading_valid = np.zeros(t.size, dtype=np.int8)
    if heading_row >= 0:
        heading_valid[t >= (t[0] if heading_row <= i_start else
                            float(np.asarray(t)[min(max(heading_row - i_start, 0),
                                                    t.size - 1)]))] = 1
    yaw = np.where(heading_valid == 1, y, np.nan)
    # coasting with the heading unknown: the horizontal velocity and position point along
    # a guessed heading, not north/east; none is given rather than a wrong one
    unknown = (heading_valid == 0) & np.maximum.accumulate(aiding[i_start:][ok] == 0)
    for c in (0, 1, 3, 4):
        nav[unknown, c] = np.nan
        sig[unknown, c] = np.nan
    # σ of the Euler angles from δψ (NED): roll/pitch/yaw ≈ rotated tilt errors
    cy, sy = np.cos(y), np.sin(y)
    s_n, s_e, s_d = sig[:, 6], sig[:, 7], sig[:, 8]
    s_roll = np.sqrt((cy * s_n) ** 2 + (sy * s_e) ** 2)
    s_pitch = np.sqrt((sy * s_n) ** 2 + (cy * s_e) ** 2)
    cols: dict[str, Any] = {
        "t_gps_s": t, "lat_rad": nav[:, 0], "lon_rad": nav[:, 1], "h_m": nav[:, 2],
        "vn_mps": nav[:, 3], "ve_mps": nav[:, 4], "vd_mps": nav[:, 5],
        "roll_rad": r, "pitch_rad": p, "yaw_rad": yaw,
        "pn_sigma_m": sig[:, 0], "pe_sigma_m": sig[:, 1], "pd_sigma_m": sig[:, 2],
        "vn_sigma_mps": sig[:, 3], "ve_sigma_mps": sig[:, 4], "vd_sigma_mps": sig[:, 5],
        "roll_sigma_rad": s_roll, "pitch_sigma_rad": s_pitch,
        "yaw_sigma_rad": np.where(heading_valid == 1, s_d, np.nan),
    }
    for i, a in enumerate("xyz"):
        cols[f"bg_{a}_rps"] = sens[:, i]
    for i, a in enumerate("xyz"):
        cols[f"ba_{a}_mps2"] = sens[:, 3 + i]
    cols["clk_m"] = sens[:, 6]
    cols["clk_drift_mps"] = sens[:, 7]
    if layout.gyro_drift:
        for i, a in enumerate("xyz"):
            cols[f"gdrift_{a}_rps2"] = sens[:, 8 + i]
    for i, a in enumerate("xyz"):
        cols[f"bg_{a}_sigma_rps"] = sig[:, 9 + i]
    for i, a in enumerate("xyz"):
        cols[f"ba_{a}_sigma_mps2"] = sig[:, 12 + i]
    cols["heading_valid"] = heading_valid
    cols["aiding"] = aiding[i_start:][ok]
    return NAV_SOLUTION.make(cols)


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
                        {**result.config, "rate_hz": rate_hz})
