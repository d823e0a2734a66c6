"""The initial trajectory of the smoother: the forward filter's solution, or GNSS alone.

:func:`seed_from_filter` takes the forward filter's states after each GNSS epoch's update
(:func:`mavpost.fusion.filter.run_filter`), its initial alignment and its 1σ there: the
default.  :func:`seed_from_gnss` is the fallback for logs the filter cannot start on; it
builds, at the GNSS epochs, a trajectory good enough for
Levelling-Marquardt to converge from, using only what a log holds:

* position and velocity: mavpost's GNSS-only solution (SPP positions, TDCP velocity;
  :func:`mavpost.gnss.pipeline.gnss_solution`), interpolated over epochs without one;
  the IMU point is the antenna minus the lever arm;
* roll and pitch: levelling (:func:`mavpost.ins.alignment.level`) over the static period
  at the start (where the GNSS speed stays below 0.3 m/s for at least 10 s); in motion
  the coordinated-flight pseudo-attitude: pitch = flight-path angle, roll =
  atan(V ψ̇ / g);
* heading: the course over ground once the speed exceeds 3 m/s (no magnetometer: the
  static period takes the first course), held through slow parts;
* where the GNSS gives no velocity (a window that starts in a steep turn, fewer than
  four satellites, an outage) the attitude is carried from the nearest epoch with one
  by the gyros (:func:`bridge_attitude`), not held: a held course in a 60° turn is a
  wrong heading, bank and pitch by tens of degrees;
* gyro bias: from the levelling (zero without a static period); accelerometer bias zero;
* receiver clock and drift: from the GNSS solution.

It never reads a truth or a reference.  A forward filter's solution, where one exists,
is the better seed: :class:`Seed` is the interface both fill.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import DataError
from mavpost.geo.frames import C_en, ecef_from_lla
from mavpost.geo.rotations import C_from_euler, C_from_rotvec
from mavpost.gnss.pipeline import gnss_solution
from mavpost.ins.alignment import level
from mavpost.log import IMU_GYRO, FlightLog

if TYPE_CHECKING:
    from mavpost.fusion.filter import FilterResult as FilterResultLike

FloatArray = npt.NDArray[np.float64]

GAP_S = 0.6
"""A graph epoch farther than this (s) from every filter update takes the filter's
predicted state at that time; from every GNSS velocity, the gyro-carried attitude."""
STATIC_SPEED_MPS = 0.3
MOVING_SPEED_MPS = 3.0
MIN_STATIC_S = 10.0


@dataclass(frozen=True, eq=False)
class Seed:
    """An initial trajectory at given epochs (IMU point, local NED at each position).

    Attributes:
        t_gps_s: (E,) epoch times.
        r_eb_e: (E, 3) IMU point, ECEF, m.
        v_eb_n: (E, 3) velocity, NED, m/s.
        C_nb: (E, 3, 3) attitude body → NED.
        gyro_bias_rps, acc_bias_mps2: (3,) or (E, 3) sensor biases.
        clk_m, clk_drift_mps: (E,) receiver clock bias and drift, m and m/s.
        roll_pitch_sigma_rad, yaw_sigma_rad: 1σ of the initial attitude.
        heading_valid_gps_s: time from which the heading is from motion (NaN: never).
        source: how the seed was made (echoed into the solution).
        prior_cov: optional covariances of the first epoch's state that replace the
            alignment priors (a previous window's marginals): ``pose`` (6, 6) in gtsam's
            body tangent (rotation, translation), ``vel_n`` (3, 3) NED, ``bias`` (6, 6)
            accelerometer then gyro, ``clk`` (2, 2).
        code_multipath_sigma_m: the code multipath σ the seed's forward filter measured
            from the whole log's code minus carrier (NaN: none; the smoother then
            measures it itself).
    """

    t_gps_s: FloatArray
    r_eb_e: FloatArray
    v_eb_n: FloatArray
    C_nb: FloatArray
    gyro_bias_rps: FloatArray
    acc_bias_mps2: FloatArray
    clk_m: FloatArray
    clk_drift_mps: FloatArray
    roll_pitch_sigma_rad: float
    yaw_sigma_rad: float
    heading_valid_gps_s: float
    source: str
    prior_cov: Mapping[str, FloatArray] | None = None
    code_multipath_sigma_m: float = math.nan


def seed_biases(seed: Seed) -> FloatArray:
    """(E, 6) accelerometer and gyro biases of the seed at every epoch."""
    n = len(seed.t_gps_s)
    a = np.broadcast_to(np.asarray(seed.acc_bias_mps2, dtype=np.float64), (n, 3))
    g = np.broadcast_to(np.asarray(seed.gyro_bias_rps, dtype=np.float64), (n, 3))
    return np.concatenate([a, g], axis=1)


def bridge_attitude(imu: pd.DataFrame, t_gps_s: FloatArray, C_nb: FloatArray,
                    valid: npt.NDArray[np.bool_], gyro_bias_rps: FloatArray) -> FloatArray:
    """(E, 3, 3) attitudes with every run of epochs not ``valid`` carried from the valid
    epoch before it (the one after it for a run at the start) by the gyro rates minus
    ``gyro_bias_rps``: C(t_k) = C(t_a) R(t_a)ᵀ R(t_k), R the body rotation integrated
    over the IMU samples (Earth and transport rate, < 0.01° over a minute, left out;
    each epoch at the sample that ends at or after it)."""
    if valid.all() or not valid.any():
        return C_nb
    ti = imu["t_gps_s"].to_numpy(dtype=np.float64)
    w = imu[IMU_GYRO].to_numpy(dtype=np.float64) - np.asarray(gyro_bias_rps).reshape(3)
    out = C_nb.copy()
    bad = np.flatnonzero(~valid)
    starts = bad[np.r_[True, np.diff(bad) > 1]]
    ends = bad[np.r_[np.diff(bad) > 1, True]] + 1
    for i0, i1 in zip(starts.tolist(), ends.tolist(), strict=True):
        a = i0 - 1 if i0 > 0 else i1
        if a >= len(t_gps_s):
            continue
        lo = min(t_gps_s[a], t_gps_s[i0])
        hi = max(t_gps_s[a], t_gps_s[i1 - 1])
        j = np.flatnonzero((ti > lo) & (ti < hi + 0.05))
        if j.size == 0:
            continue
        dt = np.diff(np.r_[lo, ti[j]])
        R = np.empty((j.size + 1, 3, 3))
        R[0] = np.eye(3)
        for n, step in enumerate(C_from_rotvec(w[j] * dt[:, None]), start=1):
            R[n] = R[n - 1] @ step
        tj = np.r_[lo, ti[j]]

        def at(t: float, R: FloatArray = R, tj: FloatArray = tj) -> FloatArray:
            return R[min(int(np.searchsorted(tj, t - 1e-6)), len(tj) - 1)]

        base = C_nb[a] @ at(t_gps_s[a]).T
        for k in range(i0, i1):
            out[k] = base @ at(t_gps_s[k])
    return out


def _fill(t: FloatArray, t_src: FloatArray, v: FloatArray) -> FloatArray:
    """Linear interpolation of v (K,) over its finite entries at times t (held at the ends)."""
    ok = np.isfinite(v)
    if not ok.any():
        return np.zeros(t.size)
    return np.interp(t, t_src[ok], v[ok])


def seed_from_gnss(log: FlightLog, t_gps_s: FloatArray, acc_bias_sigma_mps2: float
                   ) -> Seed:
    """A seed at the epochs ``t_gps_s`` from the log's GNSS data and IMU levelling.

    Args:
        log: a log with GNSS observations, ephemerides and an IMU.
        t_gps_s: (E,) the graph's epochs.
        acc_bias_sigma_mps2: datasheet turn-on accelerometer bias (limits levelling).
    Raises:
        DataError: the GNSS data give no position or no velocity at all.
    """
    sol = gnss_solution(log).table
    ts = sol["t_gps_s"].to_numpy(dtype=np.float64)
    lat = _fill(t_gps_s, ts, sol["lat_rad"].to_numpy(dtype=np.float64))
    lon = _fill(t_gps_s, ts, sol["lon_rad"].to_numpy(dtype=np.float64))
    h = _fill(t_gps_s, ts, sol["h_m"].to_numpy(dtype=np.float64))
    if not np.isfinite(sol["lat_rad"].to_numpy(dtype=np.float64)).any():
        raise DataError("no GNSS position in the log to start the smoother from")
    v_raw = sol[["vn_mps", "ve_mps", "vd_mps"]].to_numpy(dtype=np.float64)
    if not np.isfinite(v_raw).any():
        raise DataError("no GNSS velocity in the log to start the smoother from "
                        "(it needs carrier phase or Doppler)")
    v = np.stack([_fill(t_gps_s, ts, v_raw[:, i]) for i in range(3)], axis=1)
    hs = np.hypot(v[:, 0], v[:, 1])
    # static period at the start
    moving = np.flatnonzero(hs > STATIC_SPEED_MPS)
    t_static_end = t_gps_s[moving[0]] - 1.0 if moving.size else t_gps_s[-1]
    lev = None
    imu = log.imu
    if imu is not None and t_static_end - t_gps_s[0] >= MIN_STATIC_S:
        lev = level(imu, float(t_gps_s[0]) - 1.0, float(t_static_end), float(lat[0]))
    fast = hs > MOVING_SPEED_MPS
    if not fast.any():
        raise DataError("the GNSS speed never exceeds 3 m/s: the heading cannot be found "
                        "from motion, and the log has no magnetometer heading")
    course = np.arctan2(v[:, 1], v[:, 0])
    k_fast = np.flatnonzero(fast)
    yaw = np.unwrap(course[k_fast])
    yaw_all = np.interp(t_gps_s, t_gps_s[k_fast], yaw)
    dt = np.gradient(t_gps_s)
    win = max(round(1.0 / max(float(np.median(dt)), 1e-3)), 1)
    kern = np.ones(win) / win
    # the course rate over 1 s, from epochs with a velocity of their own only (a held
    # or interpolated velocity would show no turn), normalised at the ends
    t_v = ts[np.all(np.isfinite(v_raw), axis=1)]
    near = np.clip(np.searchsorted(t_v, t_gps_s), 1, max(t_v.size - 1, 1))
    gap_v = np.minimum(np.abs(t_v[near - 1] - t_gps_s),
                       np.abs(t_v[np.minimum(near, t_v.size - 1)] - t_gps_s))
    valid = gap_v <= GAP_S
    wts = valid.astype(np.float64)
    num = np.convolve(np.gradient(yaw_all) / dt * wts, kern, mode="same")
    den = np.convolve(wts, kern, mode="same")
    yaw_rate = np.where(den > 0.0, num / np.maximum(den, 1e-12), 0.0)
    roll = np.where(fast, np.arctan(hs * yaw_rate / 9.81), 0.0)
    pitch = np.where(fast, np.arctan2(-v[:, 2], np.maximum(hs, 1e-3)), 0.0)
    if lev is not None:
        static = t_gps_s <= t_static_end
        roll[static], pitch[static] = lev.roll_rad, lev.pitch_rad
        bg = np.asarray(lev.gyro_bias_rps, dtype=np.float64)
        rp_sigma = max(acc_bias_sigma_mps2 / 9.81, lev.roll_sigma_rad)
    else:
        bg = np.zeros(3)
        rp_sigma = math.radians(5.0)
    C_nb = C_from_euler(roll, pitch, yaw_all)
    if imu is not None:
        # the course rate of an epoch within 1 s of a gap mixes in the gap's chord
        core = valid & (np.convolve((~valid).astype(np.float64), np.ones(2 * win + 1),
                                    mode="same") == 0.0)
        C_nb = bridge_attitude(imu, t_gps_s, C_nb, core, bg)
    r_ant = np.asarray(ecef_from_lla(lat, lon, h)).reshape(-1, 3)
    l_ba = np.asarray(log.meta.lever_arm_ba_b_m or (0.0, 0.0, 0.0), dtype=np.float64)
    r_eb = r_ant - np.einsum("eij,ejk,k->ei", C_en(lat, lon), C_nb, l_ba)
    clk = _fill(t_gps_s, ts, sol["clk_m"].to_numpy(dtype=np.float64))
    drift_src = sol["clk_drift_mps"].to_numpy(dtype=np.float64)
    drift = (_fill(t_gps_s, ts, drift_src) if np.isfinite(drift_src).any()
             else np.gradient(clk) / dt)
    return Seed(t_gps_s=t_gps_s, r_eb_e=r_eb, v_eb_n=v, C_nb=C_nb, gyro_bias_rps=bg,
                acc_bias_mps2=np.zeros(3), clk_m=clk, clk_drift_mps=drift,
                roll_pitch_sigma_rad=rp_sigma, yaw_sigma_rad=math.radians(30.0),
                heading_valid_gps_s=float(t_gps_s[k_fast[0]]),
                source="gnss (SPP + TDCP velocity), levelling, course over ground")




def seed_from_filter(result: FilterResultLike, t_gps_s: FloatArray) -> Seed:
    """A seed at the epochs ``t_gps_s`` from a forward filter's result.

    The states after each epoch's update (``result.epochs.imu_index`` rows of the
    solution, at the IMU sample at or just before the epoch) are moved to the epoch
    tag with their velocity (in a gap of the filter's updates — an outage — its
    predicted states at the epochs instead); yaw is held at its first valid value before the heading
    is known.  The initial attitude 1σ is the filter's at the first epoch.

    Args:
        result: :class:`mavpost.fusion.filter.FilterResult`.
        t_gps_s: (E,) the graph's epochs.
    Raises:
        DataError: the filter's solution has no valid heading.
    """
    tab = result.solution.table
    idx = result.epochs["imu_index"].to_numpy(dtype=np.int64)
    # graph epochs in a GNSS gap of the filter (an outage): its predicted states there,
    # not an interpolation across the gap (a circle flown in 30 s is no straight line)
    t_all = tab["t_gps_s"].to_numpy(dtype=np.float64)
    t_up = t_all[idx]
    near = np.clip(np.searchsorted(t_up, t_gps_s), 1, max(len(t_up) - 1, 1))
    gap = np.minimum(np.abs(t_up[near - 1] - t_gps_s), np.abs(t_up[np.minimum(
        near, len(t_up) - 1)] - t_gps_s)) > GAP_S
    if gap.any():
        extra = np.clip(np.searchsorted(t_all, t_gps_s[gap] + 1e-6) - 1, 0, len(t_all) - 1)
        idx = np.unique(np.concatenate([idx, extra]))
    sub = tab.iloc[idx]
    ts = sub["t_gps_s"].to_numpy(dtype=np.float64)
    yaw = sub["yaw_rad"].to_numpy(dtype=np.float64)
    ok = np.isfinite(yaw)
    if not ok.any():
        raise DataError("the forward filter found no heading; the smoother cannot start "
                        "from it")
    yaw = np.where(ok, yaw, yaw[np.flatnonzero(ok)[0]])

    def at(col: str) -> FloatArray:
        return _fill(t_gps_s, ts, sub[col].to_numpy(dtype=np.float64))

    v = np.stack([at(c) for c in ("vn_mps", "ve_mps", "vd_mps")], axis=1)
    k = np.clip(np.searchsorted(ts, t_gps_s + 1e-6) - 1, 0, len(ts) - 1)
    dt = t_gps_s - ts[k]
    lat, lon, h = at("lat_rad"), at("lon_rad"), at("h_m")
    r = np.asarray(ecef_from_lla(lat, lon, h)).reshape(-1, 3)
    C_nb = C_from_euler(sub["roll_rad"].to_numpy()[k], sub["pitch_rad"].to_numpy()[k], yaw[k])
    r = r + np.einsum("eij,ej->ei", C_en(lat, lon), v) * dt[:, None]  # to the tag
    bg = np.stack([at(f"bg_{a}_rps") for a in "xyz"], axis=1)
    ba = np.stack([at(f"ba_{a}_mps2") for a in "xyz"], axis=1)
    sd = sub[["roll_sigma_rad", "pitch_sigma_rad", "yaw_sigma_rad"]].to_numpy(np.float64)
    first_heading = int(np.flatnonzero(ok)[0])
    rp = float(np.nanmax(sd[0, :2])) if np.isfinite(sd[0, :2]).all() else math.radians(5.0)
    yaw_sd = float(sd[first_heading, 2]) if np.isfinite(sd[first_heading, 2]) else math.radians(30)
    return Seed(t_gps_s=t_gps_s, r_eb_e=r, v_eb_n=v, C_nb=C_nb, gyro_bias_rps=bg,
                acc_bias_mps2=ba, clk_m=at("clk_m"), clk_drift_mps=at("clk_drift_mps"),
                roll_pitch_sigma_rad=max(rp, math.radians(0.05)),
                yaw_sigma_rad=max(3.0 * yaw_sd, math.radians(2.0)),
                heading_valid_gps_s=float(result.config.get("t_heading_valid_gps_s", np.nan)),
                source=f"forward filter {result.config.get('filter', '')}",
                code_multipath_sigma_m=_measured_multipath(result.config))


def _measured_multipath(echo: Mapping[str, object]) -> float:
    """The code multipath σ a filter's echo reports as measured from the log (NaN else)."""
    pe = echo.get("pseudorange_errors")
    if not isinstance(pe, Mapping) or not str(pe.get("code_multipath_source", "")
                                               ).startswith("log"):
        return math.nan
    v = pe.get("code_multipath_sigma_m")
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else math.nan
