"""Pieces of the closed-loop error-state filter shared by its variants.

The tightly-coupled filter (:mod:`mavpost.fusion.filter`), the loosely-coupled one
(:mod:`mavpost.fusion.loose`) and any later variant on the same 17/20-state core need
the same three steps around the compiled propagation
(:func:`mavpost.fusion.errormodel.propagate`):

* :func:`gated_updates` — rows of one epoch processed one scalar at a time, each after
  a χ²(1) innovation test (:mod:`mavpost.fusion.kalman`, Joseph form);
* :func:`apply_correction` — the estimated errors fed back into the strapdown state
  and the sensor states (closed loop; sign convention of :mod:`mavpost.fusion.states`);
* :class:`Records` — the per-measurement records (used or rejected and why, innovation
  and its variance);
* :func:`solution_table` — the stored per-sample states as a
  :data:`~mavpost.log.NAV_SOLUTION` table with 1σ and the sensor states;
* :func:`process_noise`, :func:`heating_rate_degc_per_s`, :func:`rate_noise` — the
  noise of the error states from the datasheet figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.fusion.config import FilterConfig
from mavpost.fusion.kalman import innovation_variance, joseph_update
from mavpost.fusion.states import ATT, BA, BG, CLK, DRIFT, GDRIFT, VEL, StateLayout
from mavpost.geo.rotations import euler_from_quat, quat_correct
from mavpost.geo.wgs84 import C_MPS, meridian_radius, transverse_radius
from mavpost.log import NAV_SOLUTION, FlightLog

FloatArray = npt.NDArray[np.float64]

RECORD_COLUMNS = ("t_gps_s", "sat", "kind", "used", "reason", "slip", "innovation",
                  "innovation_var", "sigma")
"""Columns of the per-measurement records every filter variant writes."""


class Records:
    """The per-measurement records of a run (:data:`RECORD_COLUMNS`), added epoch by
    epoch with :meth:`add` and returned as one table by :meth:`frame`."""

    def __init__(self) -> None:
        self._cols: dict[str, list[Any]] = {k: [] for k in RECORD_COLUMNS}

    def add(self, t: float, sats: Any, kind: str, used: Any, reason: Any, slip: Any,
            nu: Any, s: Any, sig: Any) -> None:
        """Rows of one epoch and kind: one per entry of ``sats`` (the other arguments are
        sequences of the same length, ``t`` and ``kind`` shared)."""
        k = len(sats)
        c = self._cols
        c["t_gps_s"].extend([t] * k)
        c["sat"].extend(list(sats))
        c["kind"].extend([kind] * k)
        c["used"].extend(list(used))
        c["reason"].extend(list(reason))
        c["slip"].extend(list(slip))
        c["innovation"].extend(list(nu))
        c["innovation_var"].extend(list(s))
        c["sigma"].extend(list(sig))

    def frame(self) -> pd.DataFrame:
        """The records as a table."""
        return pd.DataFrame(self._cols)


@dataclass
class GatedOutcome:
    """What :func:`gated_updates` did with each row (lists of equal length)."""

    n_used: int = 0
    used: list[bool] = field(default_factory=list)
    reason: list[str] = field(default_factory=list)
    innovation: list[float] = field(default_factory=list)
    innovation_var: list[float] = field(default_factory=list)


def gated_updates(P: FloatArray, dx: FloatArray, H: FloatArray, y: FloatArray,
                  r: FloatArray, r_gate: FloatArray, gate: float, u: FloatArray,
                  frozen: tuple[int, ...] = ()) -> GatedOutcome:
    """Sequential scalar updates of rows H (S, m) with innovations y (S,) at the nominal.

    Each row is tested first: (y − h δx)² / (h P hᵀ + r_gate) > gate rejects it
    (``r_gate`` the single-epoch variance, ``r`` the one the update uses, both (S,));
    a non-finite y is skipped as ``missing``.  P and dx are updated in place; u is an
    (m,) scratch array.  The states ``frozen`` are *considered* (Schmidt): their gain is
    zero, so an update neither moves them nor shrinks their variance, while their
    covariance with the others still weighs the measurement; the Joseph form
    P − k uᵀ − u kᵀ + s k kᵀ (u = P hᵀ) holds for that gain.
    """
    out = GatedOutcome()
    for j in range(H.shape[0]):
        if not math.isfinite(y[j]):
            out.used.append(False)
            out.reason.append("missing")
            out.innovation.append(math.nan)
            out.innovation_var.append(math.nan)
            continue
        s = innovation_variance(P, H[j], float(r[j]), u)
        nu = float(y[j] - H[j] @ dx)
        out.innovation.append(nu)
        out.innovation_var.append(s)
        if nu * nu / (s - r[j] + r_gate[j]) > gate:
            out.used.append(False)
            out.reason.append("gate")
            continue
        if frozen:
            k = u / s
            k[list(frozen)] = 0.0
            dx += k * nu
            P -= np.outer(k, u) + np.outer(u, k) - s * np.outer(k, k)
        else:
            joseph_update(P, dx, H[j], float(y[j]), float(r[j]), s, u)
        out.used.append(True)
        out.reason.append("")
        out.n_used += 1
    return out


def apply_correction(x_nav: FloatArray, sens: FloatArray, dx: FloatArray,
                     layout: StateLayout) -> None:
    """Feed the error estimate dx (truth minus estimate) back into the nominal strapdown
    state x_nav and the sensor states sens, in place (closed loop)."""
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


def solution_table(t: FloatArray, nav: FloatArray, sig: FloatArray, sens: FloatArray,
                   aiding: npt.NDArray[np.int8], layout: StateLayout, i_start: int,
                   t_heading_gps_s: float, clock: bool = True) -> pd.DataFrame:
    """The per-sample states from ``i_start`` on as a NAV_SOLUTION table.

    Args:
        t: (N,) sample times; nav: (N, NX) strapdown states; sig: (N, n) 1σ of the
            error states; sens: (N, 11) sensor states; aiding: (N,) 1 where GNSS aided.
        t_heading_gps_s: from when the heading is valid (NaN: never); yaw and its σ are
            NaN before, and so are the horizontal position and velocity (with their σ)
            once the filter has coasted without aiding before that time.
        clock: False for a variant without receiver clock states (no clk columns).
    Rows never reached by the filter (NaN state) are left out.
    """
    nav, sig, sens, t = nav[i_start:], sig[i_start:], sens[i_start:], t[i_start:]
    ok = np.isfinite(nav[:, 0])
    nav, sig, sens, t = nav[ok], sig[ok], sens[ok], t[ok]
    r, p, y = euler_from_quat(nav[:, 6:10])
    heading_valid = ((t >= t_heading_gps_s) if math.isfinite(t_heading_gps_s)
                     else np.zeros(t.size, dtype=bool)).astype(np.int8)
    # coasting with the heading unknown: the horizontal velocity and position point along
    # a guessed heading, not north/east; none is given rather than a wrong one
    unknown = (heading_valid == 0) & np.maximum.accumulate(aiding[i_start:][ok] == 0)
    for c in (0, 1, 3, 4):
        nav[unknown, c] = np.nan
        sig[unknown, c] = np.nan
    # σ of the Euler angles from δψ (NED): roll/pitch ≈ the tilt errors rotated by yaw
    cy, sy = np.cos(y), np.sin(y)
    s_n, s_e, s_d = sig[:, 6], sig[:, 7], sig[:, 8]
    cols: dict[str, Any] = {
        "t_gps_s": t, "lat_rad": nav[:, 0], "lon_rad": nav[:, 1], "h_m": nav[:, 2],
        "vn_mps": nav[:, 3], "ve_mps": nav[:, 4], "vd_mps": nav[:, 5],
        "roll_rad": r, "pitch_rad": p, "yaw_rad": np.where(heading_valid == 1, y, np.nan),
        "pn_sigma_m": sig[:, 0], "pe_sigma_m": sig[:, 1], "pd_sigma_m": sig[:, 2],
        "vn_sigma_mps": sig[:, 3], "ve_sigma_mps": sig[:, 4], "vd_sigma_mps": sig[:, 5],
        "roll_sigma_rad": np.sqrt((cy * s_n) ** 2 + (sy * s_e) ** 2),
        "pitch_sigma_rad": np.sqrt((sy * s_n) ** 2 + (cy * s_e) ** 2),
        "yaw_sigma_rad": np.where(heading_valid == 1, s_d, np.nan),
    }
    for i, a in enumerate("xyz"):
        cols[f"bg_{a}_rps"] = sens[:, i]
    for i, a in enumerate("xyz"):
        cols[f"ba_{a}_mps2"] = sens[:, 3 + i]
    if clock:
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


__all__ = ["RECORD_COLUMNS", "GatedOutcome", "Records", "apply_correction", "gated_updates",
           "solution_table"]


def process_noise(cfg: FilterConfig, layout: StateLayout, temp_rate: float, t_log_s: float,
                  clock: bool = True) -> tuple[FloatArray, FloatArray]:
    """(n,) noise PSDs of the error states and (n,) initial σ of the sensor states, from
    the datasheet figures of ``cfg`` (:mod:`mavpost.fusion.config`); ``temp_rate`` the
    IMU's heating rate, °C/s (:func:`heating_rate_degc_per_s`), ``t_log_s`` the log's
    length; ``clock=False`` leaves the clock states without noise (a variant that does
    not estimate them).

    The gyro bias is where the variants differ (:mod:`mavpost.fusion.filter`, *17 and 20
    states*):
    with 17 states it is the datasheet's in-run bias instability seen as a random walk,
    PSD 2σ_gm²/τ_gm, and nothing else; with 20 states the same walk plus the gyro
    drift states, which start at σ = k_T Ṫ (temperature coefficient × the largest
    logged heating rate) and walk with PSD (k_T Ṫ)²/T_log.  The accelerometer bias is
    the same in both (2σ_gm²/τ_gm + (k_T,a Ṫ)² τ_gm, no drift states in either).
    """
    n = layout.n
    qd = np.zeros(n)
    qd[VEL] = cfg.acc_noise_mps2_rthz ** 2
    qd[ATT] = cfg.gyro_noise_rps_rthz ** 2
    rg = cfg.gyro_temp_coeff_rps_per_degc * temp_rate
    ra = cfg.acc_temp_coeff_mps2_per_degc * temp_rate
    qg = 2 * cfg.gyro_gm_sigma_rps ** 2 / cfg.gyro_gm_tau_s
    qa = 2 * cfg.acc_gm_sigma_mps2 ** 2 / cfg.acc_gm_tau_s + ra ** 2 * cfg.acc_gm_tau_s
    qd[BG] = qg
    qd[BA] = qa
    if clock:
        qd[CLK] = C_MPS ** 2 * cfg.clock_h0 / 2
        qd[DRIFT] = C_MPS ** 2 * 2 * math.pi ** 2 * cfg.clock_h_minus2
    sig0 = np.zeros(n)
    if layout.gyro_drift:
        qd[GDRIFT] = rg ** 2 / max(t_log_s, 60.0)
        sig0[GDRIFT] = rg
    return qd, sig0


def heating_rate_degc_per_s(log: FlightLog, cfg: FilterConfig) -> float:
    """Largest heating rate of the IMU, °C/s, from the logged temperature (60 s means);
    the profile's ``temp_rate_degc_per_s`` where the log has too little temperature."""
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


def rate_noise(cfg: FilterConfig) -> FloatArray:
    """(2,) scale-factor and misalignment errors as rate-dependent white noise over
    τ = 1 s: the attitude PSD grows by k[0] |ω̂|², the velocity PSD by k[1] (|f̂| − g)²
    (:func:`mavpost.fusion.errormodel.propagate`)."""
    return np.array([cfg.gyro_scale_factor ** 2 + cfg.gyro_misalignment_rad ** 2,
                     cfg.acc_scale_factor ** 2 + cfg.gyro_misalignment_rad ** 2])
