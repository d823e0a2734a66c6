"""The smoother's output: the navigation solution table and the measurement records (numpy)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.geo.frames import lla_from_ecef
from mavpost.geo.rotations import C_from_rotvec, euler_from_C
from mavpost.log import NAV_SOLUTION, NavSolution

FloatArray = npt.NDArray[np.float64]

USED, DOWN_WEIGHTED, REJECTED, NOT_USED = "used", "down-weighted", "rejected", "not used"


def euler_sigma(C_nb: FloatArray, cov_att_n: FloatArray, eps: float = 1e-6) -> FloatArray:
    """(E, 3) 1σ of roll, pitch, yaw from the (E, 3, 3) covariance of the attitude error
    δψ (resolved in n, C_true = exp([δψ×]) C_est), by the numerical Jacobian of the
    Euler angles w.r.t. δψ."""
    e0 = np.stack(euler_from_C(C_nb), axis=-1)
    J = np.empty((len(C_nb), 3, 3))
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        e1 = np.stack(euler_from_C(C_from_rotvec(d) @ C_nb), axis=-1)
        de = np.angle(np.exp(1j * (e1 - e0)))
        J[:, :, i] = de / eps
    var = np.einsum("eij,ejk,eik->ei", J, cov_att_n, J)
    return np.sqrt(np.maximum(var, 0.0))


def solution_table(t_gps_s: FloatArray, r_eb_e: FloatArray, v_eb_n: FloatArray, C_nb: FloatArray,
                   bias: FloatArray, clk: FloatArray, cov_pos_n: FloatArray | None,
                   cov_vel_n: FloatArray | None, cov_att_n: FloatArray | None,
                   bias_sd: FloatArray | None, n_sat: npt.NDArray[np.int64],
                   config: dict[str, Any]) -> NavSolution:
    """The :data:`~mavpost.log.NAV_SOLUTION` table of the smoothed epochs.

    Args:
        t_gps_s (E,), r_eb_e (E, 3) IMU point ECEF, v_eb_n (E, 3), C_nb (E, 3, 3);
        bias (E, 6) accelerometer then gyro; clk (E, 2) bias m, drift m/s;
        cov_pos_n, cov_vel_n, cov_att_n (E, 3, 3) in the local NED frame (or None);
        bias_sd (E, 6) 1σ of the biases (or None); n_sat (E,) satellites used.
    """
    lat, lon, h = lla_from_ecef(r_eb_e)
    roll, pitch, yaw = euler_from_C(C_nb)
    cols: dict[str, Any] = {
        "t_gps_s": t_gps_s, "lat_rad": lat, "lon_rad": lon, "h_m": h,
        "vn_mps": v_eb_n[:, 0], "ve_mps": v_eb_n[:, 1], "vd_mps": v_eb_n[:, 2],
        "roll_rad": roll, "pitch_rad": pitch, "yaw_rad": yaw,
    }
    if cov_pos_n is not None and cov_vel_n is not None and cov_att_n is not None:
        sp = np.sqrt(np.diagonal(cov_pos_n, axis1=1, axis2=2))
        sv = np.sqrt(np.diagonal(cov_vel_n, axis1=1, axis2=2))
        se = euler_sigma(C_nb, cov_att_n)
        for i, a in enumerate("ned"):
            cols[f"p{a}_sigma_m"] = sp[:, i]
            cols[f"v{a}_sigma_mps"] = sv[:, i]
        for i, a in enumerate(("roll", "pitch", "yaw")):
            cols[f"{a}_sigma_rad"] = se[:, i]
    for i, a in enumerate("xyz"):
        cols[f"bg_{a}_rps"] = bias[:, 3 + i]
    for i, a in enumerate("xyz"):
        cols[f"ba_{a}_mps2"] = bias[:, i]
    cols["clk_m"] = clk[:, 0]
    cols["clk_drift_mps"] = clk[:, 1]
    if bias_sd is not None:
        for i, a in enumerate("xyz"):
            cols[f"bg_{a}_sigma_rps"] = bias_sd[:, 3 + i]
        for i, a in enumerate("xyz"):
            cols[f"ba_{a}_sigma_mps2"] = bias_sd[:, i]
    cols["n_sat"] = n_sat
    return NavSolution(NAV_SOLUTION.make(cols), name="gtsam", config=config)


def measurement_records(kind: str, t_gps_s: FloatArray, sat: npt.ArrayLike, resid_m: FloatArray,
                        sigma_m: FloatArray, weight: FloatArray) -> pd.DataFrame:
    """Per-measurement records at the solution, in the forward filter's columns.

    ``innovation`` = measurement − model (m), ``sigma`` its datasheet 1σ, ``weight`` the
    robust weight, ``innovation_var`` = σ² / weight (∞ when rejected); ``status`` and
    ``reason``: ``used`` (full weight), ``down-weighted`` (robust weight < 1),
    ``rejected`` (weight 0: beyond the rejection threshold), ``not used`` (no residual).
    """
    r = np.asarray(resid_m, dtype=np.float64)
    w = np.asarray(weight, dtype=np.float64)
    status = np.where(~np.isfinite(r), NOT_USED,
                      np.where(w <= 0.0, REJECTED, np.where(w < 1.0 - 1e-9, DOWN_WEIGHTED,
                                                            USED)))
    with np.errstate(divide="ignore"):
        var = np.where(w > 0, np.asarray(sigma_m) ** 2 / np.where(w > 0, w, 1.0), np.inf)
    return pd.DataFrame({
        "t_gps_s": t_gps_s, "sat": np.asarray(sat), "kind": kind,
        "used": (w > 0) & np.isfinite(r),
        "reason": np.where(status == USED, "", status), "slip": False,
        "innovation": -r, "innovation_var": var, "sigma": sigma_m, "weight": w,
        "status": status,
    })
