"""GNSS measurement rows of the smoother and their models on the graph's state (numpy only).

The graph's navigation frame w is a local north-east-down tangent frame fixed to the
Earth at an origin r₀ near the start of the flight (:class:`LocalFrame`); a pose holds
C_wb and the IMU point p_wb_w.  The antenna is at r_a = r₀ + C_ew (p + C_wb l_ba_b).

Pseudorange of satellite s at epoch k (residual = model − measurement):

    e = ρ(r_s, r_a,k) + b_k + β_s,j + α I − z,    z = P + c(δt_s − TGD) − I − T

with ρ the geometric range with the Sagnac term (:func:`mavpost.gnss.ephemeris.geometric_range`,
satellite at transmission in the ECEF frame of transmission), b_k the receiver clock
(m), β_s,j the slowly varying range bias of satellite s over block j (orbit and clock
of the broadcast ephemeris, residual ionosphere and troposphere) with the GNSS
layer's σ as its prior (less the common share of the residual ionosphere), α the
residual-ionosphere scale common to all satellites (prior √share · ``iono_frac``, the
forward filter's), and I, T the broadcast ionosphere and the troposphere at the seed
position.  σ of the white part: the datasheet's zenith code noise / sin(el), with the
code multipath's equivalent white noise (:func:`multipath_equivalent_sigma_m`) added
for the weight; the robust kernel measures the residual in σ_w² + σ_mp².

Time-differenced carrier phase over the interval k−1 → k (no slip on either epoch):

    e = ρ(r_s,k, r_a,k) − ρ(r_s,k−1, r_a,k−1) + b_k − b_{k−1} − z,
    z = λ(Φ_k − Φ_{k−1}) + c(δt_s,k − δt_s,k−1) + (I_k − I_{k−1}) − (T_k − T_{k−1})

plus the change of the carrier-phase wind-up of the antenna turning with the airframe
(:func:`tdcp_windup_m`); σ = √2 × the datasheet phase noise.  Jacobians w.r.t. the pose
tangent of gtsam's Pose3 (rotation δθ then translation δt, both in the body frame: C ← C Exp(δθ),
p ← p + C δt): ∂r_a/∂δθ = −C_ew C [l×], ∂r_a/∂δt = C_ew C; ∂ρ/∂r_a from
:func:`mavpost.gnss.spp.design_matrix` (line of sight and Sagnac gradient).

The epoch's states are at the receiver's time tag; the true sampling instant differs by
the receiver clock (≤ 1 ms: ≤ 3 cm at 30 m/s, below the code noise; over a TDCP interval
the difference changes by the drift × Δt / c, < 1 µm), so it is not modelled.

The corrected observations and the predictions come from the GNSS measurement layer:
:func:`mavpost.gnss.corrected.corrected_observations` (satellite states, clocks, group
delays, atmosphere, σ, valid TDCP pairs of one track) and the row kernels of
:mod:`mavpost.gnss.models` (``pseudorange_kernel``, ``tdcp_kernel``: range with the Sagnac
term and its gradient); receiver clock jumps and slips from :mod:`mavpost.gnss.slips`.
Only the chain rule from the antenna to the graph's pose is written here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import DataError
from mavpost.fusion import rangebias
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.geo.rotations import skew
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import code_sigma_m, corrected_observations
from mavpost.gnss.ephemeris import F_L1_HZ
from mavpost.gnss.models import pseudorange_kernel, tdcp_kernel
from mavpost.gnss.slips import detect_clock_jumps, detect_slips, repair_clock_jumps
from mavpost.gnss.windup import C_BA_UP, windup_cycles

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
        z_m: (N,) pseudorange; dts_m: (N,) c(δt_s − TGD); delay_m: (N,) I + T.
        sigma_m: (N,) 1σ white part; bias_sigma_m: (N,) 1σ of the slow part.
        bias_id: (N,) index of the (satellite, block) range bias (−1: none).
        el_rad: (N,) elevation at the seed position.
        common_m: (N, 2) the parts of the slow error common to the satellites of an
            epoch (the share ``iono_common_share`` of the GNSS layer's residual
            ionosphere ``iono_frac`` · I, and its troposphere ``tropo_frac`` · T, each
            one error of the epoch's model; the rest of ``bias_sigma_m`` is independent
            per satellite); None: none.
        iono_m: (N,) the broadcast (Klobuchar) slant ionosphere delay, m: the row's
            derivative by the common residual-ionosphere scale α; None: no α.
        kernel_sigma_m: (N,) 1σ of a row's residual at one epoch, in which the robust
            kernel and the rejection measure it (``sigma_m`` is the σ of its weight,
            larger where a correlated error is weighted by its equivalent white noise,
            :func:`multipath_equivalent_sigma_m`); None: ``sigma_m``.
    """

    ep: IntArray
    sat: npt.NDArray[np.str_]
    t_gps_s: FloatArray
    rs_e_m: FloatArray
    z_m: FloatArray
    dts_m: FloatArray
    delay_m: FloatArray
    sigma_m: FloatArray
    bias_sigma_m: FloatArray
    bias_id: IntArray
    el_rad: FloatArray
    common_m: FloatArray | None = None
    kernel_sigma_m: FloatArray | None = None
    iono_m: FloatArray | None = None

    def __len__(self) -> int:
        return len(self.ep)

    @property
    def robust_sigma_m(self) -> FloatArray:
        """(N,) the σ of the robust kernel (``kernel_sigma_m``, else ``sigma_m``)."""
        return self.sigma_m if self.kernel_sigma_m is None else self.kernel_sigma_m


@dataclass(frozen=True, eq=False)
class TdcpRows:
    """Time-differenced carrier phases, one per (interval, satellite).

    Attributes:
        ep0, ep1: (M,) epoch indices of the interval's ends; sat: (M,) ids;
        t_gps_s: (M,) time of the interval's end.
        rs0_e_m, rs1_e_m: (M, 3) satellite at transmission at both ends.
        z_m: (M,) λ(Φ₁ − Φ₀), m; ddts_m: (M,) satellite clock change c Δδt_s;
        ddelay_m: (M,) ΔT − ΔI; sigma_m: (M,) 1σ.
    """

    ep0: IntArray
    ep1: IntArray
    sat: npt.NDArray[np.str_]
    t_gps_s: FloatArray
    rs0_e_m: FloatArray
    rs1_e_m: FloatArray
    z_m: FloatArray
    ddts_m: FloatArray
    ddelay_m: FloatArray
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
        multipath_sigma_m, multipath_tau_s: the code multipath's Gauss–Markov 1σ (m,
            0: not modelled) and correlation time (s); multipath_source: where the σ
            came from (``"log (code minus carrier)"``, ``"profile"``, ``"none"``).
        iono_scale_sigma: prior 1σ of the residual-ionosphere scale α common to all
            satellites (√share · ``iono_frac``; 0: no α variable).
    """

    t_epoch_gps_s: FloatArray
    pr: PseudorangeRows
    tdcp: TdcpRows
    n_bias: int
    bias_sigma_m: FloatArray
    n_slips: int
    clock_jumps: pd.DataFrame
    multipath_sigma_m: float = 0.0
    multipath_tau_s: float = math.inf
    multipath_source: str = "none"
    iono_scale_sigma: float = 0.0


def multipath_equivalent_sigma_m(t_s: FloatArray, sat: npt.NDArray[np.str_],
                                 sigma_mp_m: float, tau_s: float) -> FloatArray:
    """(N,) 1σ of the white noise that carries the information a Gauss–Markov code
    multipath (σ_mp, τ) leaves in a track sampled every Δt: σ_mp √((1 + a)/(1 − a)),
    a = exp(−Δt/τ).

    A first-order Gauss–Markov error e_k = a e_{k−1} + w_k averaged over N samples has
    the variance σ_mp² (1 + a)/(1 − a) / N (its spectral density at zero frequency: about
    σ_mp² 2τ/Δt, 240 σ_mp² at 4 Hz and τ = 30 s), so white rows of that variance give
    the slowly varying quantities a factor graph takes from pseudoranges — the
    trajectory's offset, which the IMU and the carrier phases do not fix — the
    information the correlated rows really hold, without a state per satellite and
    epoch.  What they lose is the information of short tracks and of the
    epoch-to-epoch changes, which the IMU and the carrier phases give far better.
    Δt is the time since the same satellite's previous row (first row of a satellite,
    or after a gap of more than 5τ: the full σ_mp).

    Args:
        t_s: (N,) row times; sat: (N,) satellite ids; sigma_mp_m: σ_mp, m; tau_s: τ, s.
    """
    t = np.asarray(t_s, dtype=np.float64)
    out = np.full(t.size, float(sigma_mp_m))
    if t.size == 0 or not sigma_mp_m > 0.0 or not math.isfinite(tau_s):
        return out if sigma_mp_m > 0.0 else np.zeros(t.size)
    order = np.lexsort((t, np.asarray(sat)))
    ts, ss = t[order], np.asarray(sat)[order]
    dt = np.full(t.size, np.inf)
    same = ss[1:] == ss[:-1]
    dt[1:] = np.where(same, np.diff(ts), np.inf)
    a = np.exp(-np.minimum(dt, 5.0 * tau_s) / tau_s)
    a = np.where(dt > 5.0 * tau_s, 0.0, a)
    out[order] = sigma_mp_m * np.sqrt((1.0 + a) / np.maximum(1.0 - a, 1e-12))
    return out


def gnss_rows(obs: pd.DataFrame, eph: pd.DataFrame | None, iono: Mapping[str, object],
              seed_t_gps_s: FloatArray, seed_r_ant_e_m: FloatArray, seed_clk_m: FloatArray, *,
              model: GnssModelConfig, block_s: float = 60.0,
              t_epochs: FloatArray | None = None, multipath_sigma_m: float = 0.0,
              multipath_tau_s: float = 30.0, multipath_from_log: bool = False,
              iono_common_share: float | None = None, iono_scale: bool = False
              ) -> GnssRows:
    """Pseudorange and TDCP rows of an observation table, from the GNSS layer.

    Args:
        obs: :data:`~mavpost.log.GNSS_OBS` table; eph: broadcast ephemerides;
        iono: broadcast ionosphere coefficients (Klobuchar when GPS α/β are there).
        seed_t_gps_s, seed_r_ant_e_m, seed_clk_m: (K,) times, (K, 3) ECEF antenna positions
            and (K,) receiver clocks (m) of the seed, for elevation, atmosphere and σ.
        model: the GNSS measurement model (the forward filter's ``FilterConfig.gnss``:
            systems, signals, mask, atmosphere, σ model with the datasheet's white
            noise); the first system's clock is the receiver clock.
        block_s: range-bias block length (0: none).
        t_epochs: the graph's epochs (a superset of the observations' epochs, e.g. with
            the epochs of a GNSS outage); None: the observations' epochs.  A TDCP pair
            is kept only between consecutive graph epochs.
        multipath_sigma_m, multipath_tau_s: the code multipath as a Gauss–Markov
            process per satellite (the forward filter's ``code_multipath_sigma_m`` and
            ``code_multipath_tau_s``; σ 0: none), weighted by its equivalent white
            noise (:func:`multipath_equivalent_sigma_m`); multipath_from_log: measure
            σ from the log's code minus carrier as the filter does
            (:func:`mavpost.fusion.rangebias.multipath_from_log`), ``multipath_sigma_m``
            where the log has too few long tracks.
        iono_common_share: share of the residual ionosphere's variance common to an
            epoch's satellites; None takes the GNSS model's ``iono_common_share``.
        iono_scale: with range biases (``block_s`` > 0), that common share is one scale
            α of the broadcast delay for the whole graph, as in the forward filter
            (:mod:`mavpost.fusion.rangebias`), and the biases' prior holds the rest.
    Raises:
        DataError: no navigation data, or no usable pseudorange.
    """
    if eph is None or len(eph) == 0:
        raise DataError("the smoother needs broadcast ephemerides: give the navigation file")
    cfg = model
    obs = obs.sort_values(["t_gps_s", "sat"], kind="stable").reset_index(drop=True)
    jumps = detect_clock_jumps(obs)
    obs = repair_clock_jumps(obs, jumps)
    slips = detect_slips(obs).reasons
    tab0 = corrected_observations(obs, eph, dict(iono), cfg, slip_reasons=slips)  # type: ignore[arg-type]
    t_ep = tab0.t_epoch_s
    good = np.all(np.isfinite(seed_r_ant_e_m), axis=1)
    if not good.any():
        raise DataError("the smoother's seed has no position: the GNSS data give no fix")
    r_seed = np.stack([np.interp(t_ep, seed_t_gps_s[good], seed_r_ant_e_m[good, i])
                       for i in range(3)], axis=1)
    clk_seed = np.interp(t_ep, seed_t_gps_s, seed_clk_m) / 299792458.0
    tab = tab0.with_receiver(r_seed, clk_seed)
    grid = t_ep if t_epochs is None else np.asarray(t_epochs, dtype=np.float64)
    gi = np.clip(np.searchsorted(grid, t_ep - 1e-4), 0, grid.size - 1)
    if np.any(np.abs(grid[gi] - t_ep) > 1e-3):
        raise DataError("GNSS epochs outside the smoother's epoch grid")
    sysok = tab.sys == 0  # one receiver clock: the first system
    i = tab.pr_idx[sysok[tab.pr_idx]]
    if i.size == 0:
        raise DataError("no pseudorange with a valid ephemeris above the elevation mask")
    ep, el = gi[tab.epoch[i]].astype(np.int64), tab.el_rad[i]
    sig_tot = tab.sigma_pr_m[i]
    sig_w = code_sigma_m(tab.config, el)
    sig_slow = np.sqrt(np.maximum(sig_tot**2 - sig_w**2, 0.0))
    sat_str = np.asarray(tab.sat_ids).astype("U3")  # (M,) per table row
    sat = sat_str[i]
    sig_mp, mp_source = float(multipath_sigma_m), "profile" if multipath_sigma_m > 0 else "none"
    if multipath_from_log and math.isfinite(multipath_tau_s):
        white_all = code_sigma_m(tab.config, np.nan_to_num(tab.el_rad, nan=math.pi / 2))
        est, excess, _ = rangebias.multipath_from_log(
            tab.t_rx_s, tab.pr_m - tab.cp_cyc * tab.lam_m,
            rangebias.carrier_tracks(tab.prev, tab.slip), white_all, multipath_tau_s)
        # the fit is physical only if the white noise it leaves, σ_w² + c, is ≥ 0 on
        # every row: a log spanning a few τ cannot separate the two (a 90 s window of
        # the sample flight: σ_mp 10.9 m with c = −11.3 m²; the whole flight 1.50 m, c 0.04)
        if math.isfinite(est) and excess + float(np.nanmin(white_all**2)) >= 0.0:
            sig_mp, mp_source = est, "log (code minus carrier)"
    sig_mp_eq = multipath_equivalent_sigma_m(grid[ep], sat, sig_mp, multipath_tau_s)
    sig_kernel = np.sqrt(sig_w**2 + sig_mp**2)
    if iono_common_share is None:
        iono_common_share = cfg.iono_common_share
    iono_i = np.nan_to_num(tab.iono_m[i])
    common_iono = math.sqrt(iono_common_share) * cfg.iono_frac * iono_i
    with_alpha = bool(iono_scale and block_s > 0.0 and iono_common_share > 0.0
                      and cfg.iono_frac > 0.0)
    if block_s > 0.0:
        if with_alpha:  # α carries the common share: the biases the rest
            sig_slow = np.sqrt(np.maximum(sig_slow**2 - common_iono**2, 0.0))
        block = np.floor((grid[ep] - grid[0]) / block_s).astype(np.int64)
        bkey = tab.sat[i].astype(np.int64) * (int(block.max()) + 1) + block
        used_keys, bias_id = np.unique(bkey, return_inverse=True)
        bias_sig = np.zeros(used_keys.size)
        np.maximum.at(bias_sig, bias_id, sig_slow)
    else:  # no range-bias states: the slow part goes into the white σ
        bias_id, bias_sig = np.full(i.size, -1), np.zeros(0)
        sig_kernel = np.sqrt(sig_tot**2 + sig_mp**2)
        sig_w = sig_tot
    sig_w = np.sqrt(sig_w**2 + sig_mp_eq**2)
    prr = PseudorangeRows(ep=ep, sat=np.asarray(sat), t_gps_s=grid[ep],
                          rs_e_m=np.ascontiguousarray(tab.r_s_e_m[i]), z_m=tab.pr_m[i],
                          dts_m=tab.dts_code_m[i], delay_m=tab.iono_m[i] + tab.tropo_m[i],
                          sigma_m=sig_w, bias_sigma_m=sig_slow,
                          bias_id=np.asarray(bias_id, dtype=np.int64), el_rad=el,
                          common_m=np.stack([common_iono,
                                             cfg.tropo_frac * np.nan_to_num(tab.tropo_m[i])],
                                            axis=1),
                          kernel_sigma_m=sig_kernel, iono_m=iono_i if with_alpha else None)
    iv = tab.iv
    if iv is None or len(iv.row1) == 0:
        td = TdcpRows(*(np.zeros(0, dtype=np.int64),) * 2, np.zeros(0, dtype="U3"),
                      np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), *(np.zeros(0),) * 4)
    else:
        e0 = gi[tab.epoch[iv.row0]].astype(np.int64)
        e1 = gi[tab.epoch[iv.row1]].astype(np.int64)
        k = np.flatnonzero((iv.sys == 0) & (e1 == e0 + 1))
        ep1 = e1[k]
        s1 = sat_str[iv.row1[k]]
        td = TdcpRows(ep0=e0[k], ep1=ep1, sat=np.asarray(s1), t_gps_s=grid[ep1],
                      rs0_e_m=np.ascontiguousarray(iv.r_s0_e_m[k]),
                      rs1_e_m=np.ascontiguousarray(iv.r_s1_e_m[k]), z_m=iv.z_m[k],
                      ddts_m=iv.ddts_m[k], ddelay_m=iv.ddelay_m[k], sigma_m=iv.sigma_m[k])
    return GnssRows(t_epoch_gps_s=grid, pr=prr, tdcp=td, n_bias=int(bias_sig.size),
                    bias_sigma_m=np.maximum(bias_sig, 1e-3),
                    n_slips=int(np.count_nonzero(slips)), clock_jumps=jumps,
                    multipath_sigma_m=sig_mp, multipath_tau_s=float(multipath_tau_s),
                    multipath_source=mp_source,
                    iono_scale_sigma=(math.sqrt(iono_common_share) * cfg.iono_frac
                                      if with_alpha else 0.0))


# --- models and Jacobians ---------------------------------------------------------------


def antenna_e(frame: LocalFrame, C_wb: FloatArray, p_w: FloatArray, l_ba_b: FloatArray
              ) -> FloatArray:
    """(E, 3) ECEF antenna positions of poses C_wb (E, 3, 3), p_wb_w (E, 3)."""
    return frame.to_e(p_w + C_wb @ l_ba_b)


def _pose_jacobian(frame: LocalFrame, g_e: FloatArray, C_wb: FloatArray, l_ba_b: FloatArray
                   ) -> FloatArray:
    """(N, 6) ∂/∂(δθ, δt) of the pose tangent from (N, 3) gradients w.r.t. r_a (ECEF)."""
    g_b = np.einsum("ni,ij,njk->nk", g_e, frame.C_we.T, C_wb)  # ∂/∂(C_wb x_b)
    return np.concatenate([-g_b @ skew(l_ba_b), g_b], axis=1)


def pseudorange_model(rows: PseudorangeRows, frame: LocalFrame, C_wb: FloatArray,
                      p_w: FloatArray, clk_m: FloatArray, bias_m: FloatArray, l_ba_b: FloatArray,
                      iono_scale: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Residuals (N,) model − measurement and Jacobians (N, 6) w.r.t. the epoch's pose.

    Args:
        rows: the pseudorange rows; frame: the graph frame.
        C_wb (E, 3, 3), p_w (E, 3): poses of all epochs; clk_m (E,): receiver clocks;
        bias_m (n_bias,): range biases; l_ba_b (3,): lever arm; iono_scale: the
        common residual-ionosphere scale α (used where ``rows.iono_m`` is given).
    The Jacobians w.r.t. the clock bias and the range bias are 1, w.r.t. α ``rows.iono_m``.
    """
    e = rows.ep
    r_a = np.ascontiguousarray(antenna_e(frame, C_wb[e], p_w[e], l_ba_b))
    bias = bias_m[np.maximum(rows.bias_id, 0)] if bias_m.size else np.zeros(len(e))
    clk = clk_m[e] + np.where(rows.bias_id >= 0, bias, 0.0)
    if rows.iono_m is not None:
        clk = clk + iono_scale * rows.iono_m
    clk = np.ascontiguousarray(clk)
    z_hat, g = pseudorange_kernel(r_a, clk, rows.rs_e_m, rows.dts_m, rows.delay_m)
    return z_hat - rows.z_m, _pose_jacobian(frame, g, C_wb[e], l_ba_b)


def tdcp_windup_m(rows: TdcpRows, frame: LocalFrame, C_wb: FloatArray, r_a0_e: FloatArray,
                  r_a1_e: FloatArray) -> FloatArray:
    """(M,) change of the carrier-phase wind-up over each TDCP interval, λ(w₁ − w₀), m.

    The antenna (boresight −z_b, :data:`~mavpost.gnss.windup.C_BA_UP`) turns with the
    airframe: in a 60° turn about 0.11 cycle per second, a range-rate error of ~2 cm/s
    if left out (:mod:`mavpost.gnss.windup`).  Evaluated at the graph's attitudes; its
    derivative with respect to the attitude (λ/2π per radian about the boresight,
    ≈ 3 cm/rad) is left out of the Jacobian: at the solution's 0.1° it is < 0.1 mm.
    """
    C_ea = frame.C_we.T @ C_wb @ C_BA_UP
    w0 = windup_cycles(r_a0_e, C_ea[rows.ep0], rows.rs0_e_m, rows.t_gps_s)
    w1 = windup_cycles(r_a1_e, C_ea[rows.ep1], rows.rs1_e_m, rows.t_gps_s, previous_cyc=w0)
    return np.asarray((w1 - w0) * (C_MPS / F_L1_HZ))


def tdcp_model(rows: TdcpRows, frame: LocalFrame, C_wb: FloatArray, p_w: FloatArray,
               clk_m: FloatArray, l_ba_b: FloatArray, windup: bool = True
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Residuals (M,) and Jacobians (M, 6) w.r.t. the poses at the interval's start and end.

    The Jacobians w.r.t. the clock biases are −1 (start) and +1 (end).  ``windup``: the
    model includes the phase wind-up change (:func:`tdcp_windup_m`).
    """
    e0, e1 = rows.ep0, rows.ep1
    r_a0 = np.ascontiguousarray(antenna_e(frame, C_wb[e0], p_w[e0], l_ba_b))
    r_a1 = np.ascontiguousarray(antenna_e(frame, C_wb[e1], p_w[e1], l_ba_b))
    dclk = np.ascontiguousarray(clk_m[e1] - clk_m[e0])
    dd = rows.ddelay_m
    if windup and len(rows):
        dd = dd + tdcp_windup_m(rows, frame, C_wb, r_a0, r_a1)
    z_hat, g0, g1 = tdcp_kernel(r_a0, r_a1, dclk, rows.rs0_e_m, rows.rs1_e_m, rows.ddts_m,
                                np.ascontiguousarray(dd))
    return (z_hat - rows.z_m, _pose_jacobian(frame, g0, C_wb[e0], l_ba_b),
            _pose_jacobian(frame, g1, C_wb[e1], l_ba_b))


def slow_error_covariance(rows: PseudorangeRows, n_epoch: int, r_ant_e_m: FloatArray,
                          weight: FloatArray) -> FloatArray:
    """(E, 3, 3) NED covariance of the position error that the slowly varying range errors
    leave, where the graph has no range-bias state for them.

    Without range-bias states the graph takes every pseudorange error as white, so over a
    flight it averages the broadcast orbit/clock and residual atmosphere errors (τ of
    tens of minutes to hours, each satellite's nearly constant over the flight) as if
    independent, and its marginal position 1σ shrinks far below their effect.  That effect
    is added back as a consider covariance: per epoch, the weighted least-squares response
    G = (Hᵀ W H)⁻¹ Hᵀ W of position and clock to the epoch's pseudoranges (H rows
    [−u_n, 1], u_n the line of sight in NED; W the graph's weights) applied to the
    covariance of the rows' slow errors: G R Gᵀ, R = diag(σ² − Σ_c c²) + Σ_c c cᵀ with
    σ the rows' slow 1σ (``bias_sigma_m``) and c the parts common to the satellites of
    the epoch (``common_m``: residual ionosphere and troposphere, one error of each
    epoch's model as the GNSS layer takes them; the receiver clock absorbs most of
    them).  Epochs with fewer than four weighted pseudoranges take the nearest epoch's.

    Args:
        rows: the pseudorange rows; n_epoch: E; r_ant_e_m: (E, 3) ECEF antenna (or IMU)
            positions; weight: (N,) robust weight / σ² of each row (0: not used).
    """
    out = np.zeros((n_epoch, 3, 3))
    use = (weight > 0) & (rows.bias_id < 0) & np.isfinite(weight)
    if not use.any():
        return out
    ep = rows.ep[use]
    r = r_ant_e_m[ep]
    los = rows.rs_e_m[use] - r
    u_e = los / np.linalg.norm(los, axis=1, keepdims=True)
    lat, lon, _ = lla_from_ecef(r)
    u_n = np.einsum("nij,nj->ni", np.asarray(C_ne(lat, lon)), u_e)
    h = np.concatenate([-u_n, np.ones((u_n.shape[0], 1))], axis=1)        # (M, 4)
    w = weight[use]
    normal = np.zeros((n_epoch, 4, 4))
    np.add.at(normal, ep, w[:, None, None] * h[:, :, None] * h[:, None, :])
    count = np.bincount(ep, minlength=n_epoch)
    full = (count >= 4) & (np.linalg.matrix_rank(normal) == 4)
    if not full.any():
        return out
    ninv = np.zeros_like(normal)
    ninv[full] = np.linalg.inv(normal[full])
    g = np.einsum("nij,nj->ni", ninv[ep], h) * w[:, None]                 # (M, 4)
    s2 = rows.bias_sigma_m[use] ** 2
    common = (np.zeros((int(use.sum()), 0)) if rows.common_m is None
              else np.asarray(rows.common_m[use]))
    s2 = np.maximum(s2 - np.sum(common**2, axis=1), 0.0)
    cov4 = np.zeros((n_epoch, 4, 4))
    np.add.at(cov4, ep, s2[:, None, None] * g[:, :, None] * g[:, None, :])
    for c in common.T:   # one error per epoch: its response sums over the rows first
        resp = np.zeros((n_epoch, 4))
        np.add.at(resp, ep, g * c[:, None])
        cov4 += resp[:, :, None] * resp[:, None, :]
    good = np.flatnonzero(full)
    near = good[np.clip(np.searchsorted(good, np.arange(n_epoch)), 0, good.size - 1)]
    prev = good[np.clip(np.searchsorted(good, np.arange(n_epoch)) - 1, 0, good.size - 1)]
    idx = np.where(np.abs(prev - np.arange(n_epoch)) < np.abs(near - np.arange(n_epoch)),
                   prev, near)
    return cov4[idx][:, :3, :3]
