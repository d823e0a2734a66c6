"""GNSS measurement rows of the smoother and their models on the graph's state (numpy only).

The graph's navigation frame w is a local north-east-down tangent frame fixed to the
Earth at an origin r₀ near the start of the flight (:class:`LocalFrame`); a pose holds
C_wb and the IMU point p_wb_w.  The antenna is at r_a = r₀ + C_ew (p + C_wb l_ba_b).

Pseudorange of satellite s at epoch k (residual = model − measurement):

    e = ρ(r_s, r_a,k) + b_k + β_s,j − z,    z = P + c(δt_s − TGD) − I − T

with ρ the geometric range with the Sagnac term (:func:`mavpost.gnss.ephemeris.geometric_range`,
satellite at transmission in the ECEF frame of transmission), b_k the receiver clock
(m), β_s,j the slowly varying range bias of satellite s over block j (orbit and clock
of the broadcast ephemeris, residual ionosphere and troposphere) with the GNSS
layer's σ as its prior, and I, T the broadcast ionosphere and the troposphere at the
seed position.  σ of the white part: the datasheet's zenith code noise / sin(el).

Time-differenced carrier phase over the interval k−1 → k (no slip on either epoch):

    e = ρ(r_s,k, r_a,k) − ρ(r_s,k−1, r_a,k−1) + b_k − b_{k−1} − z,
    z = λ(Φ_k − Φ_{k−1}) + c(δt_s,k − δt_s,k−1) + (I_k − I_{k−1}) − (T_k − T_{k−1})

σ = √2 × the datasheet phase noise.  Jacobians w.r.t. the pose tangent of gtsam's
Pose3 (rotation δθ then translation δt, both in the body frame: C ← C Exp(δθ),
p ← p + C δt): ∂r_a/∂δθ = −C_ew C [l×], ∂r_a/∂δt = C_ew C; ∂ρ/∂r_a from
:func:`mavpost.gnss.spp.design_matrix` (line of sight and Sagnac gradient).

The epoch's states are at the receiver's time tag; the true sampling instant differs by
the receiver clock (≤ 1 ms: ≤ 3 cm at 30 m/s, below the code noise; over a TDCP interval
the difference changes by the drift × Δt / c, < 1 µm), so it is not modelled.

The corrected observations are computed here from the GNSS room's public functions
(satellite states at transmission, group delays, Klobuchar, Saastamoinen, code σ,
slip and clock-jump detection); no geometry or correction is re-derived.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import DataError
from mavpost.geo.frames import C_ne, elevation_azimuth, lla_from_ecef
from mavpost.geo.rotations import skew
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.atmosphere import iono_scale, klobuchar_delay, saastamoinen_delay
from mavpost.gnss.ephemeris import (
    geometric_range,
    group_delay_s,
    select_ephemeris,
    transmit_states,
)
from mavpost.gnss.slips import detect_clock_jumps, detect_slips, repair_clock_jumps
from mavpost.gnss.spp import DEFAULT_SIGNALS, design_matrix, epoch_slots
from mavpost.gnss.weights import code_sigma, elevation_sigma_m

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class LocalFrame:
    """The Earth-fixed local NED frame w of the graph.

    Attributes:
        r0_e_m: (3,) origin, ECEF, m.
        lat0_rad, lon0_rad: geodetic latitude and longitude of the origin.
        C_we: (3, 3) rotation ECEF → w (= C_ne at the origin).
    """

    r0_e_m: FloatArray
    lat0_rad: float
    lon0_rad: float
    C_we: FloatArray

    @classmethod
    def at(cls, r0_e_m: npt.ArrayLike) -> LocalFrame:
        """The frame with its origin at ``r0_e_m``."""
        r0 = np.asarray(r0_e_m, dtype=np.float64).reshape(3)
        lat, lon, _ = lla_from_ecef(r0)
        return cls(r0, float(lat), float(lon), np.asarray(C_ne(float(lat), float(lon))))

    def to_w(self, r_e_m: npt.ArrayLike) -> FloatArray:
        """(…, 3) ECEF positions → w."""
        return np.asarray((np.asarray(r_e_m) - self.r0_e_m) @ self.C_we.T)

    def to_e(self, p_w_m: npt.ArrayLike) -> FloatArray:
        """(…, 3) w positions → ECEF."""
        return np.asarray(self.r0_e_m + np.asarray(p_w_m) @ self.C_we)

    def C_nw(self, r_e_m: npt.ArrayLike) -> FloatArray:
        """(…, 3, 3) rotation w → the local NED frame n at ECEF position(s) r_e_m."""
        lat, lon, _ = lla_from_ecef(np.asarray(r_e_m, dtype=np.float64))
        return np.asarray(C_ne(lat, lon) @ self.C_we.T)


@dataclass(frozen=True, eq=False)
class PseudorangeRows:
    """Corrected pseudoranges, one per (epoch, satellite).

    Attributes:
        ep: (N,) epoch index; sat: (N,) satellite ids; t_gps_s: (N,) epoch times.
        rs_e_m: (N, 3) satellite at transmission, ECEF of transmission.
        z_m: (N,) corrected pseudorange (see the module docstring).
        sigma_m: (N,) 1σ white part; bias_sigma_m: (N,) 1σ of the slow part.
        bias_id: (N,) index of the (satellite, block) range bias (−1: none).
        el_rad: (N,) elevation at the seed position.
    """

    ep: IntArray
    sat: npt.NDArray[np.str_]
    t_gps_s: FloatArray
    rs_e_m: FloatArray
    z_m: FloatArray
    sigma_m: FloatArray
    bias_sigma_m: FloatArray
    bias_id: IntArray
    el_rad: FloatArray

    def __len__(self) -> int:
        return len(self.ep)


@dataclass(frozen=True, eq=False)
class TdcpRows:
    """Time-differenced carrier phases, one per (interval, satellite).

    Attributes:
        ep0, ep1: (M,) epoch indices of the interval's ends; sat: (M,) ids;
        t_gps_s: (M,) time of the interval's end.
        rs0_e_m, rs1_e_m: (M, 3) satellite at transmission at both ends.
        z_m: (M,) corrected phase difference, m; sigma_m: (M,) 1σ.
    """

    ep0: IntArray
    ep1: IntArray
    sat: npt.NDArray[np.str_]
    t_gps_s: FloatArray
    rs0_e_m: FloatArray
    rs1_e_m: FloatArray
    z_m: FloatArray
    sigma_m: FloatArray

    def __len__(self) -> int:
        return len(self.ep0)


@dataclass(frozen=True, eq=False)
class GnssRows:
    """Everything the GNSS factors need.

    Attributes:
        t_epoch_gps_s: (E,) epoch times (receiver time tags).
        pr: :class:`PseudorangeRows`; tdcp: :class:`TdcpRows`.
        n_bias: number of (satellite, block) range biases; bias_sigma_m: (n_bias,)
            their prior 1σ (the largest of their rows).
        n_slips: phase rows flagged as slips; clock_jumps: the receiver clock jumps
            repaired (``t_gps_s``, ``code_jump_ms``, ``phase_jump_ms``).
    """

    t_epoch_gps_s: FloatArray
    pr: PseudorangeRows
    tdcp: TdcpRows
    n_bias: int
    bias_sigma_m: FloatArray
    n_slips: int
    clock_jumps: pd.DataFrame


def _signal_rows(obs: pd.DataFrame, systems: tuple[str, ...]) -> pd.DataFrame:
    """The observations of the preferred code/phase signal of each system."""
    sysc = obs["sat"].to_numpy().astype("U1")
    sig = obs["signal"].to_numpy().astype("U2")
    keep = np.zeros(len(obs), dtype=bool)
    prefs = dict(DEFAULT_SIGNALS)
    for s in systems:
        for g in prefs.get(s, ()):
            m = (sysc == s) & (sig == g)
            if m.any():
                keep |= m
                break
    return obs.loc[keep].sort_values(["t_gps_s", "sat"], kind="stable").reset_index(drop=True)


def gnss_rows(obs: pd.DataFrame, eph: pd.DataFrame | None, iono: Mapping[str, object],
              seed_t_gps_s: FloatArray, seed_r_ant_e_m: FloatArray, *,
              code_sigma_zenith_m: float, phase_sigma_m: float, elev_mask_deg: float = 10.0,
              block_s: float = 60.0, systems: tuple[str, ...] = ("G",)) -> GnssRows:
    """Corrected pseudorange and TDCP rows of an observation table.

    Args:
        obs: :data:`~mavpost.log.GNSS_OBS` table; eph: broadcast ephemerides;
        iono: broadcast ionosphere coefficients (``gps_alpha``, ``gps_beta``; the
            ionosphere correction is skipped without them).
        seed_t_gps_s, seed_r_ant_e_m: (K,) times and (K, 3) ECEF antenna positions of
            the seed (for elevation and atmosphere; NaN rows are interpolated over).
        code_sigma_zenith_m, phase_sigma_m: datasheet noise figures.
        elev_mask_deg: elevation mask; block_s: range-bias block length.
        systems: constellations to use.
    Raises:
        DataError: no observation of the systems with a valid ephemeris.
    """
    if eph is None or len(eph) == 0:
        raise DataError("the smoother needs broadcast ephemerides: give the navigation file")
    sel = _signal_rows(obs, systems)
    if len(sel) == 0:
        raise DataError(f"no GNSS observations of the systems {''.join(systems)} to smooth")
    jumps = detect_clock_jumps(sel)
    sel = repair_clock_jumps(sel, jumps)
    slip = detect_slips(sel).slip
    t = sel["t_gps_s"].to_numpy(dtype=np.float64)
    ep, _, first, _, _ = epoch_slots(t)
    t_ep = t[first]
    sat = sel["sat"].to_numpy().astype("U3")
    pr = sel["pr_m"].to_numpy(dtype=np.float64)
    cp = sel["cp_cyc"].to_numpy(dtype=np.float64)
    freq = sel["freq_hz"].to_numpy(dtype=np.float64)
    rows = select_ephemeris(eph, sat, t)
    st = transmit_states(eph, sat, t, np.where(np.isfinite(pr), pr, 2.2e7), rows=rows)
    tgd = np.zeros(len(sel))
    for g in np.unique(sel["signal"].to_numpy().astype("U2")):
        m = sel["signal"].to_numpy().astype("U2") == g
        tgd[m] = np.nan_to_num(group_delay_s(eph, rows[m], str(g)))
    dts_m = C_MPS * (st.clk_s - tgd)
    # seed antenna position at each epoch (interpolated over gaps)
    good = np.all(np.isfinite(seed_r_ant_e_m), axis=1)
    if not good.any():
        raise DataError("the smoother's seed has no position: the GNSS data give no fix")
    r_seed = np.stack([np.interp(t_ep, seed_t_gps_s[good], seed_r_ant_e_m[good, i])
                       for i in range(3)], axis=1)
    rr = r_seed[ep]
    el, az = elevation_azimuth(rr, st.r_e_m)
    lat, lon, h = lla_from_ecef(rr)
    a, b = iono.get("gps_alpha"), iono.get("gps_beta")
    if a is not None and b is not None:
        ion = klobuchar_delay(np.asarray(a), np.asarray(b), lat, lon, el, az, t) * iono_scale(
            np.where(freq > 0, freq, 1.57542e9))
    else:
        ion = np.zeros(len(sel))
    trop = saastamoinen_delay(lat, h, el, 0.7, mapping="sin", t_gps_s=t)
    ura = eph["accuracy_m"].to_numpy(dtype=np.float64)[np.maximum(rows, 0)]
    ok = (rows >= 0) & st.valid & np.isfinite(dts_m) & (el >= np.deg2rad(elev_mask_deg))
    sig_w = elevation_sigma_m(el, 0.0, code_sigma_zenith_m)
    sig_tot = code_sigma(el, a_m=0.0, b_m=code_sigma_zenith_m, ura_m=ura, iono_m=ion,
                         tropo_m=trop)
    sig_slow = np.sqrt(np.maximum(sig_tot**2 - sig_w**2, 0.0))
    lam = C_MPS / np.where(freq > 0, freq, np.nan)

    # pseudoranges
    mp = ok & np.isfinite(pr)
    _, sat_idx = np.unique(sat, return_inverse=True)
    block = np.floor((t - t_ep[0]) / max(block_s, 1e-9)).astype(np.int64)
    n_block = int(block.max()) + 1
    bkey = sat_idx * n_block + block
    if block_s > 0.0:
        used_keys, bias_id = np.unique(bkey[mp], return_inverse=True)
        bias_sig = np.zeros(used_keys.size)
        np.maximum.at(bias_sig, bias_id, sig_slow[mp])
    else:  # no range-bias states: the slow part goes into the white σ
        used_keys, bias_id, bias_sig = np.zeros(0), np.full(int(mp.sum()), -1), np.zeros(0)
        sig_w = sig_tot
    prr = PseudorangeRows(
        ep=ep[mp].astype(np.int64), sat=sat[mp], t_gps_s=t[mp], rs_e_m=st.r_e_m[mp],
        z_m=(pr + dts_m - ion - trop)[mp], sigma_m=sig_w[mp], bias_sigma_m=sig_slow[mp],
        bias_id=bias_id.astype(np.int64), el_rad=el[mp])

    # TDCP: consecutive epochs of a satellite, phase on both, no slip on the later one
    phase_m = lam * cp + dts_m + ion - trop
    order = np.lexsort((ep, sat_idx))
    so, eo = sat_idx[order], ep[order]
    c, p = order[1:], order[:-1]
    pair = (so[1:] == so[:-1]) & (eo[1:] == eo[:-1] + 1)
    pair &= ok[c] & ok[p] & np.isfinite(phase_m[c]) & np.isfinite(phase_m[p]) & ~slip[c]
    c, p = c[pair], p[pair]
    td = TdcpRows(ep0=ep[p].astype(np.int64), ep1=ep[c].astype(np.int64), sat=sat[c],
                  t_gps_s=t[c], rs0_e_m=st.r_e_m[p], rs1_e_m=st.r_e_m[c],
                  z_m=phase_m[c] - phase_m[p],
                  sigma_m=np.full(c.size, np.sqrt(2.0) * phase_sigma_m))
    if len(prr) == 0:
        raise DataError("no pseudorange with a valid ephemeris above the elevation mask")
    return GnssRows(t_epoch_gps_s=t_ep, pr=prr, tdcp=td, n_bias=int(used_keys.size),
                    bias_sigma_m=np.maximum(bias_sig, 1e-3), n_slips=int(slip.sum()),
                    clock_jumps=jumps)


# --- models and Jacobians ---------------------------------------------------------------


def antenna_e(frame: LocalFrame, C_wb: FloatArray, p_w: FloatArray, l_ba_b: FloatArray
              ) -> FloatArray:
    """(E, 3) ECEF antenna positions of poses C_wb (E, 3, 3), p_wb_w (E, 3)."""
    return frame.to_e(p_w + C_wb @ l_ba_b)


def _range_and_jacobian(frame: LocalFrame, rs: FloatArray, C_wb: FloatArray, p_w: FloatArray,
                        l_ba_b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Range (N,) with Sagnac and its (N, 6) Jacobian w.r.t. the pose tangent (δθ, δt)."""
    ra = antenna_e(frame, C_wb, p_w, l_ba_b)
    rho = geometric_range(rs, ra)
    d = rs - ra
    u = d / np.linalg.norm(d, axis=1)[:, None]
    g_e = design_matrix(rs, u, np.zeros((len(rs), 0)))          # (N, 3) ∂ρ/∂r_a
    g_b = np.einsum("ni,ij,njk->nk", g_e, frame.C_we.T, C_wb)  # ∂ρ/∂(C_wb x_b)
    h_rot = -g_b @ skew(l_ba_b)
    return rho, np.concatenate([h_rot, g_b], axis=1)


def pseudorange_model(rows: PseudorangeRows, frame: LocalFrame, C_wb: FloatArray,
                      p_w: FloatArray, clk_m: FloatArray, bias_m: FloatArray, l_ba_b: FloatArray
                      ) -> tuple[FloatArray, FloatArray]:
    """Residuals (N,) model − measurement and Jacobians (N, 6) w.r.t. the epoch's pose.

    Args:
        rows: the pseudorange rows; frame: the graph frame.
        C_wb (E, 3, 3), p_w (E, 3): poses of all epochs; clk_m (E,): receiver clocks;
        bias_m (n_bias,): range biases; l_ba_b (3,): lever arm.
    The Jacobians w.r.t. the clock bias and the range bias are 1.
    """
    e = rows.ep
    rho, h = _range_and_jacobian(frame, rows.rs_e_m, C_wb[e], p_w[e], l_ba_b)
    bias = bias_m[np.maximum(rows.bias_id, 0)] if bias_m.size else np.zeros(len(e))
    return rho + clk_m[e] + np.where(rows.bias_id >= 0, bias, 0.0) - rows.z_m, h


def tdcp_model(rows: TdcpRows, frame: LocalFrame, C_wb: FloatArray, p_w: FloatArray,
               clk_m: FloatArray, l_ba_b: FloatArray
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Residuals (M,) and Jacobians (M, 6) w.r.t. the poses at the interval's start and end.

    The Jacobians w.r.t. the clock biases are −1 (start) and +1 (end).
    """
    rho0, h0 = _range_and_jacobian(frame, rows.rs0_e_m, C_wb[rows.ep0], p_w[rows.ep0], l_ba_b)
    rho1, h1 = _range_and_jacobian(frame, rows.rs1_e_m, C_wb[rows.ep1], p_w[rows.ep1], l_ba_b)
    r = rho1 - rho0 + clk_m[rows.ep1] - clk_m[rows.ep0] - rows.z_m
    return r, -h0, h1
