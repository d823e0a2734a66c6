"""The GNSS-only filter (``--filter gnss``): :func:`run_gnss_filter`.

For logs without an IMU: a Kalman filter over the GNSS epochs with a
position-velocity-acceleration process model, the receiver clock bias and drift, and
the same pseudorange and TDCP updates as the tightly-coupled filter (the corrected
table of :mod:`mavpost.fusion.gnss_input`, the models of :mod:`mavpost.gnss.models`).
Where epoch-wise SPP has too few or faulty ranges, the motion model carries the
solution across, and the outlier tests have a prediction to test against.

**State** (total state, ECEF, 11 + clone 4): antenna position r (m), velocity v (m/s),
acceleration a (m/s²), receiver clock c δt (m) and drift c δḟ (m/s); for TDCP the
position and clock of the previous epoch are cloned (stochastic cloning, as in
:mod:`mavpost.fusion.measurements`).

**Process model**: white jerk per axis (the acceleration a random walk) with PSD
S_j = ``JERK_PSD_M2PS5`` = 135 m²/s⁵, from the dynamics of the small UAVs mavpost is
made for (the sample flight's platform, design/sample-flight-spec.md): in a 60°
coordinated turn at 25 m/s the centripetal acceleration g tan 60° = 17 m/s² turns at
ω = 0.68 rad/s, a jerk of a·ω = 11.6 m/s³ held for the whole turn, and S_j = j² · 1 s
lets the acceleration follow it within a second.  Isotropic in ECEF; slower vehicles
(walkers, cars) are over-allowed, which costs some precision, not robustness (the
TDCP rows constrain the velocity to centimetres per second anyway).
Discretised exactly over the epoch interval Δt: Φ = [[1, Δt, Δt²/2], [0, 1, Δt],
[0, 0, 1]], Q = S_j [[Δt⁵/20, Δt⁴/8, Δt³/6], [Δt⁴/8, Δt³/3, Δt²/2], [Δt³/6, Δt²/2,
Δt]].  The clock follows the oscillator's Allan coefficients of the profile
(``clock_h0``, ``clock_h_minus2``): q_b = c² h0/2, q_d = c² 2π² h₋₂.

**Measurements**, sequential scalars (Joseph form, :mod:`mavpost.fusion.kalman`):
TDCP first (z = λΔφ, rows on r, clock, and the clone), then pseudoranges, the code
variance inflated for its time-correlated part as in the tightly-coupled filter.
**Robustness**: each row is tested against its prediction; a normalised innovation
|ν|/√s above ``REJECT_SIGMA`` (the χ²(1) gate of ``gate_probability``) is rejected,
one between ``HUBER_K`` = 2 and the gate is down-weighted (Huber: the variance grows by
|ν|/(k √s)), so a 50 m outlier on one satellite cannot pull the solution.  Without
the receiver's datasheet figures the code σ at zenith is ``DEFAULT_CODE_SIGMA_M`` =
0.5 m and the phase σ 3 mm (u-blox M8/F9 class).

The solution has one row per GNSS epoch (antenna point; roll, pitch and yaw NaN).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy.special import chdtri

from mavpost.errors import DataError
from mavpost.fusion.closedloop import Records
from mavpost.fusion.config import FilterConfig
from mavpost.fusion.filter import FilterResult
from mavpost.fusion.gnss_input import model_config, prepare_gnss
from mavpost.fusion.kalman import innovation_variance, joseph_update
from mavpost.geo.frames import C_ne as C_ne_of
from mavpost.geo.frames import lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.models import pseudorange_model, tdcp_model
from mavpost.gnss.spp import SppConfig, spp_log
from mavpost.log import NAV_SOLUTION, FlightLog, NavSolution

FloatArray = npt.NDArray[np.float64]

JERK_PSD_M2PS5 = 135.0
HUBER_K = 2.0
DEFAULT_CODE_SIGMA_M = 0.5
DEFAULT_PHASE_SIGMA_M = 0.003
N = 11
R, V, A, CLK, DRIFT = slice(0, 3), slice(3, 6), slice(6, 9), 9, 10
CR, CCLK = slice(11, 14), 14
M = 15


def _transition(dt: float, q_j: float, q_b: float, q_d: float) -> tuple[FloatArray, FloatArray]:
    """(M, M) Φ and Q over dt (module docstring); the clone has Φ = I, Q = 0."""
    Phi = np.eye(M)
    Q = np.zeros((M, M))
    for i in range(3):
        r, v, a = i, 3 + i, 6 + i
        Phi[r, v], Phi[r, a], Phi[v, a] = dt, dt * dt / 2, dt
        Q[r, r], Q[r, v], Q[r, a] = dt ** 5 / 20, dt ** 4 / 8, dt ** 3 / 6
        Q[v, v], Q[v, a], Q[a, a] = dt ** 3 / 3, dt ** 2 / 2, dt
        Q[v, r], Q[a, r], Q[a, v] = Q[r, v], Q[r, a], Q[v, a]
    Q[:9, :9] *= q_j
    Phi[CLK, DRIFT] = dt
    Q[CLK, CLK] = q_b * dt + q_d * dt ** 3 / 3
    Q[CLK, DRIFT] = Q[DRIFT, CLK] = q_d * dt ** 2 / 2
    Q[DRIFT, DRIFT] = q_d * dt
    return Phi, Q


def _robust_updates(P: FloatArray, dx: FloatArray, H: FloatArray, y: FloatArray,
                    r: FloatArray, r_gate: FloatArray, gate: float, u: FloatArray
                    ) -> tuple[int, list[bool], list[str], list[float], list[float]]:
    """Scalar updates with the χ² gate and Huber down-weighting (module docstring)."""
    used, reason, nus, ss = [], [], [], []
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
        sg = s - r[j] + r_gate[j]
        nus.append(nu)
        ss.append(s)
        z = abs(nu) / math.sqrt(sg)
        if z * z > gate:
            used.append(False)
            reason.append("gate")
            continue
        rj = float(r[j])
        if z > HUBER_K:
            rj = rj * z / HUBER_K
            s = innovation_variance(P, H[j], rj, u)
            reason.append("down-weighted")
        else:
            reason.append("")
        joseph_update(P, dx, H[j], float(y[j]), rj, s, u)
        used.append(True)
        n += 1
    return n, used, reason, nus, ss


def run_gnss_filter(log: FlightLog, config: FilterConfig,
                    outages: Sequence[tuple[float, float]] = (),
                    progress: Callable[[float], None] | None = None) -> FilterResult:
    """Run the GNSS-only filter over a log's raw observations (module docstring).

    Args:
        log: with ``gnss_obs`` and ``ephemeris`` (the IMU, if any, is not used).
        config: :class:`~mavpost.fusion.config.FilterConfig` (variant ``gnss``).
        outages: (start, duration) pairs, s from the log start, without GNSS updates.
    Raises:
        DataError: no observations or navigation data, no epoch with an SPP position.
    """
    if not math.isfinite(config.code_sigma_zenith_m):
        config = dataclasses.replace(config, code_sigma_zenith_m=DEFAULT_CODE_SIGMA_M)
    if not math.isfinite(config.phase_sigma_m):
        config = dataclasses.replace(config, phase_sigma_m=DEFAULT_PHASE_SIGMA_M)
    if log.gnss_obs is None or log.ephemeris is None or len(log.gnss_obs) == 0:
        raise DataError("the log has no raw GNSS observations with navigation data; the "
                        "GNSS-only filter needs both")
    spp = spp_log(log, SppConfig(model=model_config(config)))
    gn = prepare_gnss(log, spp, config)
    tab = gn.table
    t_ep = tab.t_epoch_s
    # start at the first SPP fix that passes its own χ² test with redundancy (a fix
    # dragged by an outlier the fault exclusion missed would seed a wrong track)
    fin = np.flatnonzero(np.all(np.isfinite(spp.r_e_m), axis=1))
    dof = np.asarray(spp.dof, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        sound = fin[(dof[fin] >= 1) & (spp.chi2[fin] < chdtri(np.maximum(dof[fin], 1), 1e-3))]
    fin = sound if sound.size else fin
    e0 = int(np.searchsorted(t_ep, spp.t_gps_s[fin[0]] - 1e-6))
    x = np.zeros(M)
    x[R] = spp.r_e_m[fin[0]]
    x[CLK] = float(np.nan_to_num(spp.clk_s[fin[0], 0])) * C_MPS
    # 100 m on the start position: the first fix may be dragged by faults the epoch's
    # own test cannot see; the ranges, not that fix, must decide
    P = np.diag(np.r_[[100.0 ** 2] * 3, [10.0 ** 2] * 3, [3.0 ** 2] * 3, 100.0 ** 2,
                      100.0 ** 2, [0.0] * 4])
    q_b = C_MPS ** 2 * config.clock_h0 / 2
    q_d = C_MPS ** 2 * 2 * math.pi ** 2 * config.clock_h_minus2
    gate = float(chdtri(1.0, config.gate_probability))
    dt_ep = float(np.median(np.diff(t_ep))) if t_ep.size > 1 else 1.0
    infl = max(1.0, 2.0 * config.code_multipath_tau_s / dt_ep)
    infl_b = max(1.0, 2.0 * config.code_bias_tau_s / dt_ep)
    t0_log = float(t_ep[0])
    windows = [(t0_log + a, t0_log + a + d) for a, d in outages]
    recs = Records()
    out: dict[str, list[float]] = {k: [] for k in ("t", "n_used", "aid")}
    states: list[FloatArray] = []
    covs: list[FloatArray] = []
    u = np.zeros(M)
    have_clone = False
    t_prev = float(t_ep[e0])
    n_ep = t_ep.size

    record = recs.add

    for e in range(e0, n_ep):
        t_e = float(t_ep[e])
        if progress is not None and e % 200 == 0:
            progress(e / n_ep)
        dt = t_e - t_prev
        if dt > 0:
            Phi, Q = _transition(dt, JERK_PSD_M2PS5, q_b, q_d)
            x = Phi @ x
            P = Phi @ P @ Phi.T + Q
        t_prev = t_e
        sl = slice(int(tab.ep_start[e]), int(tab.ep_start[e + 1]))
        sats = tab.index.codes.sat_ids[tab.sat[sl]]
        n_used = 0
        if any(a <= t_e < b for a, b in windows):
            k_s = sats.size
            record(t_e, sats, "pr", [False] * k_s, ["outage"] * k_s, tab.slip[sl] != 0,
                   [np.nan] * k_s, [np.nan] * k_s, [np.nan] * k_s)
            have_clone = False
        else:
            dx = np.zeros(M)
            trow = tab.tdcp_rows(e)
            if trow.z_m.size and have_clone and e > e0:
                zh, Ht, _ = tdcp_model(x[CR], x[R], x[CLK] - x[CCLK], trow)
                H = np.zeros((trow.z_m.size, M))
                H[:, R] = Ht[:, 3:6]
                H[:, CR] = Ht[:, 0:3]
                H[:, CLK] = 1.0
                H[:, CCLK] = -1.0
                r = trow.sigma_m ** 2
                o = _robust_updates(P, dx, H, trow.z_m - zh, r, r, gate, u)
                n_used += o[0]
                record(t_e, tab.index.codes.sat_ids[trow.sat], "tdcp", o[1], o[2],
                       [False] * trow.z_m.size, o[3], o[4], trow.sigma_m)
            prow = tab.pseudorange_rows(e)
            if prow.pr_m.size:
                zh, Hp, _ = pseudorange_model(x[R], np.array([x[CLK]]), prow)
                H = np.zeros((prow.pr_m.size, M))
                H[:, R] = Hp[:, :3]
                H[:, CLK] = 1.0
                sw2 = gn.white_sigma_m[prow.row] ** 2
                sm2 = np.maximum(prow.sigma_m ** 2 - sw2, 0.0)
                mp2 = config.code_multipath_sigma_m ** 2
                r = sw2 + mp2 * infl + sm2 * infl_b
                o = _robust_updates(P, dx, H, prow.pr_m - zh, r, sw2 + mp2 + sm2, gate, u)
                n_used += o[0]
                record(t_e, tab.index.codes.sat_ids[prow.sat], "pr", o[1], o[2],
                       tab.slip[prow.row] != 0, o[3], o[4], np.sqrt(r))
            x = x + dx
            # clone of this epoch's position and clock
            idx = np.r_[0:3, CLK]
            P[N:, :] = P[idx, :]
            P[:, N:] = P[:, idx]
            x[CR] = x[R]
            x[CCLK] = x[CLK]
            have_clone = True
        P = 0.5 * (P + P.T)
        out["t"].append(t_e)
        out["n_used"].append(n_used)
        out["aid"].append(1 if n_used else 0)
        states.append(x[:N].copy())
        covs.append(P[:6, :6].copy())
    if progress is not None:
        progress(1.0)
    X = np.array(states)
    lat, lon, h = (np.asarray(a) for a in lla_from_ecef(X[:, R]))
    v_n = np.empty((X.shape[0], 3))
    s_p = np.empty((X.shape[0], 3))
    s_v = np.empty((X.shape[0], 3))
    for k in range(X.shape[0]):
        C = C_ne_of(float(lat[k]), float(lon[k]))
        v_n[k] = C @ X[k, V]
        s_p[k] = np.sqrt(np.maximum(np.diag(C @ covs[k][:3, :3] @ C.T), 0.0))
        s_v[k] = np.sqrt(np.maximum(np.diag(C @ covs[k][3:6, 3:6] @ C.T), 0.0))
    nan = np.full(X.shape[0], np.nan)
    sol = NAV_SOLUTION.make({
        "t_gps_s": np.asarray(out["t"]), "lat_rad": lat, "lon_rad": lon, "h_m": h,
        "vn_mps": v_n[:, 0], "ve_mps": v_n[:, 1], "vd_mps": v_n[:, 2],
        "roll_rad": nan, "pitch_rad": nan, "yaw_rad": nan,
        "pn_sigma_m": s_p[:, 0], "pe_sigma_m": s_p[:, 1], "pd_sigma_m": s_p[:, 2],
        "vn_sigma_mps": s_v[:, 0], "ve_sigma_mps": s_v[:, 1], "vd_sigma_mps": s_v[:, 2],
        "clk_m": X[:, CLK], "clk_drift_mps": X[:, DRIFT],
        "n_used": np.asarray(out["n_used"]), "aiding": np.asarray(out["aid"], dtype=np.int8)})
    echo = {"filter": "gnss", "point": "antenna", "states": N,
            "state_note": "position, velocity, acceleration (ECEF), clock and drift",
            "jerk_psd_m2ps5": JERK_PSD_M2PS5, "huber_k": HUBER_K,
            "code_inflation": [infl, infl_b], "t_heading_valid_gps_s": math.nan,
            "alignment": "none (no IMU)", "outages_s": [list(o) for o in outages],
            "clock_jumps_gps_s": gn.clock_jump_epochs.tolist(),
            "config": config.echo(), "sources": list(log.meta.sources)}
    meas = recs.frame()
    epochs = pd.DataFrame({"t_gps_s": out["t"], "imu_index": -1, "n_used": out["n_used"]})
    return FilterResult(NavSolution(sol, name="gnss", config=echo), meas, epochs, echo)


__all__ = ["DEFAULT_CODE_SIGMA_M", "HUBER_K", "JERK_PSD_M2PS5", "run_gnss_filter"]
