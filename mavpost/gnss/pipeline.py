"""GNSS-only navigation solution: SPP position + TDCP or Doppler velocity → NavSolution.

* Position: :func:`~mavpost.gnss.spp.spp` (one row per observation epoch; NaN where
  SPP has no solution), converted to geodetic latitude, longitude and height, with
  1σ north/east/down from the SPP covariance rotated into NED.
* Velocity: time-differenced carrier phase where carrier phases exist
  (:func:`~mavpost.gnss.tdcp.velocity_tdcp`), else Doppler
  (:func:`~mavpost.gnss.tdcp.velocity_doppler`).  TDCP gives the mean velocity over
  each interval between epochs; at an epoch the two adjacent interval velocities are
  averaged: the central difference (r(t₊) − r(t₋)) / 2Δt, whose truncation error is
  −Δt²/6 · d³r/dt³ (in a coordinated turn a speed deficit of a ω Δt² / 6: 0.12 m/s at
  17 m/s² and 0.68 rad/s with Δt = 0.25 s).  Where only one of the two intervals has a
  solution the epoch velocity is NaN: that interval's mean is the velocity at its
  midpoint, Δt/2 away, and differs from the epoch's by about a Δt/2 (2 m/s in a 60°
  turn at 4 Hz), which nothing in the interval can tell.
* Attitude: not observable from one antenna — NaN.

The position is that of the antenna phase centre: a GNSS-only solution has no
attitude to carry a lever arm to the body point, so the lever arm is not applied
(``NavSolution.point`` is ``SolutionPoint("antenna", lever arm)``; also
``config["point"] == "antenna"`` for readers of older files).

Extra columns: ``clk_m`` (receiver clock × c of the first system; ``clk_E_m`` … for
the others), ``clk_drift_mps``, ``n_sat``, ``gdop``, ``pdop``, ``hdop``, ``vdop``,
``pl_m``, ``spp_flags`` (:class:`~mavpost.gnss.spp.SppFlag` bits) and ``vel_n_sat``
(observations of the velocity solution: the larger count of the two TDCP intervals;
0 where the velocity is NaN).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from mavpost.errors import ConfigError, DataError
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import CorrectedObs, corrected_observations
from mavpost.gnss.obsindex import epoch_index, observation_index, phase_intervals, signal_codes
from mavpost.gnss.slips import SlipConfig, SlipResult, detect_slips_coded
from mavpost.gnss.spp import SppConfig, SppResult, spp_log
from mavpost.gnss.tdcp import (
    VelocityConfig,
    VelocityResult,
    velocity_doppler_table,
    velocity_tdcp_table,
)
from mavpost.log import EPOCHS, NAV_SOLUTION, FlightLog, NavSolution, SolutionPoint

FloatArray = npt.NDArray[np.float64]

VELOCITY_METHODS = ("auto", "tdcp", "doppler", "none")


@dataclass(frozen=True)
class GnssConfig:
    """Options of :func:`gnss_solution`.

    Attributes:
        spp: position options (:class:`~mavpost.gnss.spp.SppConfig`); its ``model`` is
            the one measurement model of the whole solution.
        velocity: ``"auto"`` (TDCP where carrier phase is present, else Doppler, else
            none), ``"tdcp"``, ``"doppler"`` or ``"none"``.
        velocity_options: :class:`~mavpost.gnss.tdcp.VelocityConfig` (residual test,
            slips); None → the defaults.  Its ``model`` is replaced by ``spp.model``.
    """

    spp: SppConfig = field(default_factory=SppConfig)
    velocity: str = "auto"
    velocity_options: VelocityConfig | None = None

    def __post_init__(self) -> None:
        if self.velocity not in VELOCITY_METHODS:
            raise ConfigError(f"GNSS velocity {self.velocity!r}: use one of "
                              f"{', '.join(VELOCITY_METHODS)}")

    @property
    def model(self) -> GnssModelConfig:
        """The measurement model (shared by position and velocity)."""
        return self.spp.model

    def velocity_config(self) -> VelocityConfig:
        """The velocity options, on the same measurement model as SPP."""
        return dataclasses.replace(self.velocity_options or VelocityConfig(),
                                   model=self.spp.model)


def prepare_table(log: FlightLog, model: GnssModelConfig, slips: SlipConfig | None
                  ) -> tuple[CorrectedObs, SlipResult | None]:
    """Slips, observation index and corrected table of a log, computed once."""
    if log.gnss_obs is None or len(log.gnss_obs) == 0:
        src = ", ".join(log.meta.sources)
        raise DataError(f"GNSS processing needs observations, but {src or 'the log'} holds "
                        "none: give a RINEX observation file (or a raw receiver log)")
    obs = log.gnss_obs
    codes = signal_codes(obs)
    ep, t_ep = epoch_index(obs["t_gps_s"].to_numpy())
    gap = slips.max_gap_s if slips is not None else SlipConfig().max_gap_s
    iv = phase_intervals(obs, gap, "cp_cyc", codes, ep, t_ep)  # once, for slips and index
    sl = detect_slips_coded(obs, slips, codes, iv) if slips is not None else None
    index = observation_index(obs, None if sl is None else sl.reasons, gap, codes, iv)
    table = corrected_observations(obs, log.ephemeris, log.iono, model, index=index,
                                   source=", ".join(log.meta.sources))
    return table, sl


def epoch_series(t_epoch_s: FloatArray, t_gps_s: FloatArray, values: npt.ArrayLike,
                 max_gap_s: float = 10.0) -> FloatArray:
    """Values (N, ...) given at times t_gps_s, linearly interpolated to the epochs (NaN
    rows skipped; NaN where the nearest valid value is more than ``max_gap_s`` away)."""
    v = np.asarray(values, dtype=np.float64)
    v2 = v.reshape(v.shape[0], -1)
    ok = np.isfinite(t_gps_s) & np.all(np.isfinite(v2), axis=1)
    out = np.full((t_epoch_s.size, v2.shape[1]), np.nan)
    if ok.any():
        tp, vp = t_gps_s[ok], v2[ok]
        for j in range(v2.shape[1]):
            out[:, j] = np.interp(t_epoch_s, tp, vp[:, j])
        k = np.clip(np.searchsorted(tp, t_epoch_s), 1, max(tp.size - 1, 1))
        near = np.minimum(np.abs(tp[k - 1] - t_epoch_s),
                          np.abs(tp[np.minimum(k, tp.size - 1)] - t_epoch_s))
        out[near > max_gap_s] = np.nan
    return out.reshape((t_epoch_s.size, *v.shape[1:]))


def receiver_table(table: CorrectedObs, pos: SppResult) -> CorrectedObs:
    """The table with its receiver columns at the SPP positions, and SPP's clock (of the
    first system) as the log's one receiver clock."""
    r = epoch_series(table.t_epoch_s, pos.t_gps_s, pos.r_e_m)
    clk = epoch_series(table.t_epoch_s, pos.t_gps_s, pos.clk_s[:, 0]).reshape(-1)
    return table.with_receiver(r, clk)


def gnss_measurements(log: FlightLog, model: GnssModelConfig | None = None,
                      slips: SlipConfig | None = None) -> CorrectedObs:
    """The corrected-observation table of a log, ready for an estimator.

    Runs, once: slip detection (``slips``; None: the default tests), the observation
    index (tracks broken at the slips), the corrected table, SPP for the approximate
    receiver position and the receiver clock (the log's one clock: ``rcv_clock_s`` of
    the result), and fills the receiver-dependent columns (elevation, atmosphere, σ,
    TDCP intervals) there.

    Args:
        log: a :class:`~mavpost.log.FlightLog` with ``gnss_obs`` and ``ephemeris``.
        model: :class:`~mavpost.gnss.config.GnssModelConfig` (``iono="auto"`` resolved
            from ``log.iono``).
        slips: :class:`~mavpost.gnss.slips.SlipConfig`.
    Returns:
        :class:`~mavpost.gnss.corrected.CorrectedObs` with the receiver columns.
    """
    cfg, _ = (model or GnssModelConfig()).resolve_iono(log.iono)
    table, _ = prepare_table(log, cfg, slips or SlipConfig())
    pos = spp_log(log, SppConfig(model=cfg), table=table)
    return receiver_table(table, pos)


def with_receiver_clock(log: FlightLog, table: CorrectedObs) -> FlightLog:
    """The log with ``gnss_epochs.rcv_clock_s`` holding the table's receiver clock
    (where the file gave none): the one receiver clock every estimator uses."""
    t = table.t_epoch_s
    clk = np.where(np.isfinite(table.rcv_clock_s), table.rcv_clock_s, np.nan)
    ep = log.gnss_epochs
    if ep is None:
        new = EPOCHS.make({"t_gps_s": t, "flag": np.zeros(t.size, dtype=np.uint8),
                           "rcv_clock_s": clk, "n_sat": np.bincount(
                               table.epoch, minlength=t.size).astype(np.int32)})
        return log.replace(gnss_epochs=new)
    out = ep.copy()
    k = table.index.epoch_of(out["t_gps_s"].to_numpy(dtype=np.float64))
    old = (out["rcv_clock_s"].to_numpy(dtype=np.float64) if "rcv_clock_s" in out
           else np.full(len(out), np.nan))
    est = np.where(k >= 0, clk[np.maximum(k, 0)], np.nan)
    out["rcv_clock_s"] = np.where(np.isfinite(old), old, est)
    return log.replace(gnss_epochs=out)


def _velocity(table: CorrectedObs, slips: SlipResult | None, cfg: GnssConfig
              ) -> tuple[VelocityResult | None, str]:
    """The velocity solution and a note of the method used (and why)."""
    if cfg.velocity == "none":
        return None, "none"
    vcfg = cfg.velocity_config()
    order = ("tdcp", "doppler") if cfg.velocity == "auto" else (cfg.velocity,)
    notes = []
    for method in order:
        try:
            if method == "tdcp":
                return velocity_tdcp_table(table, vcfg, slips), "tdcp"
            return velocity_doppler_table(table, vcfg), "doppler"
        except DataError as err:
            if cfg.velocity != "auto":
                raise
            notes.append(f"{method}: {err}")
    return None, "none (" + "; ".join(notes) + ")"


def _match(t: FloatArray, t_ref: FloatArray, tol_s: float = 1e-3) -> npt.NDArray[np.int64]:
    """Index into sorted ``t_ref`` of the entry within ``tol_s`` of each t (−1: none)."""
    if t_ref.size == 0:
        return np.full(t.size, -1, dtype=np.int64)
    j = np.minimum(np.searchsorted(t_ref, t - tol_s), t_ref.size - 1)
    return np.where(np.abs(t_ref[j] - t) <= tol_s, j, -1).astype(np.int64)


def _pair_cov(vel: VelocityResult, ka: npt.NDArray[np.int64], kb: npt.NDArray[np.int64],
              adjacent: bool) -> FloatArray:
    """(P, 4, 4) covariance between the solutions of intervals ka and kb (ka before kb).

    Adjacent (kb starts where ka ends): the epoch's phase enters a with + and b with −
    (−σ²_φ), the satellite's unmodelled change rate both alike (+r_a r_b):
    C = Σ_s K_a,s K_b,sᵀ (r_a,s r_b,s − σ²_φ,s), over the phases both use.  Not
    adjacent: no phase in common, the rate term only, over the satellites both use.
    Both: + Σ_c g_a,c g_b,cᵀ over the errors common to an interval's satellites
    (:attr:`VelocityResult.common_gain`), all scaled by √(f_a f_b), f the a-posteriori
    variance factors."""
    out = np.zeros((ka.size, 4, 4))
    if vel.gain is None or vel.row0 is None or vel.row1 is None or vel.phase_var0_m2 is None:
        return out
    if adjacent:
        id_a, id_b = vel.row1, vel.row0
    elif vel.sat is not None:
        id_a = id_b = vel.sat
    else:
        id_a = id_b = np.full_like(vel.row0, -1)
    n_id = int(max(id_a.max(initial=0), id_b.max(initial=0))) + 1
    p_a, s_a = np.nonzero(id_a[ka] >= 0)
    p_b, s_b = np.nonzero(id_b[kb] >= 0)
    key_a = p_a * n_id + id_a[ka[p_a], s_a]
    key_b = p_b * n_id + id_b[kb[p_b], s_b]
    _, ia, ib = np.intersect1d(key_a, key_b, assume_unique=True, return_indices=True)
    pa, sa, sb = p_a[ia], s_a[ia], s_b[ib]
    k_a = vel.gain[ka[pa], sa]
    k_b = vel.gain[kb[pa], sb]
    var = -vel.phase_var0_m2[kb[pa], sb] if adjacent else np.zeros(pa.size)
    if vel.rate_sd_m is not None:
        var = var + vel.rate_sd_m[ka[pa], sa] * vel.rate_sd_m[kb[pa], sb]
    np.add.at(out, pa, np.einsum("ni,nj,n->nij", k_a, k_b, var))
    if vel.common_gain is not None:  # the atmosphere's scale error persists: shared
        out += np.einsum("kci,kcj->kij", vel.common_gain[ka], vel.common_gain[kb])
    if vel.var_factor is not None:
        out *= np.sqrt(vel.var_factor[ka] * vel.var_factor[kb])[:, None, None]
    return out


FOURTH_ORDER = np.array([-1.0, 7.0, 7.0, -1.0]) / 12.0
"""Weights of the four interval means m₋₂, m₋₁, m₀, m₁ around an epoch: the
fourth-order central difference r'(t) = [8(r₁ − r₋₁) − (r₂ − r₋₂)] / 12Δt."""

CURVATURE_Z = 2.576
"""Normal 99 % (two-sided): above it |d|/σ_d the curvature term of an epoch velocity
axis is significant."""


def velocity_at_epochs(vel: VelocityResult, t_gps_s: FloatArray
                       ) -> tuple[FloatArray, FloatArray, FloatArray, npt.NDArray[np.int64]]:
    """Velocity (NED), its 1σ (NED), clock drift and n_sat at the epochs ``t_gps_s``.

    Doppler rows are taken at their own epoch.  TDCP interval velocities (means over
    each interval) are combined around each epoch: with the two intervals before and
    the two after it, all solved and of one length Δt, and a significant curvature
    term, by the fourth-order central difference (:data:`FOURTH_ORDER`, error of order
    Δt⁴, where the mean of the two adjacent intervals is off by Δt²/6 · d³r/dt³:
    0.12 m/s in a 60° turn at 4 Hz); otherwise by the mean of the two adjacent
    intervals; with fewer, not at all (NaN, 0 observations: one interval's mean
    refers to its midpoint).  The intervals share
    phases, unmodelled rates and the atmosphere's scale error, so their errors are
    correlated: Var = Σ_j Σ_l w_j w_l C_jl (:func:`_pair_cov`).
    Returns (E, 3) v_n m/s, (E, 3) σ m/s, (E,) drift m/s, (E,) observations used.
    """
    ok = vel.ok
    n = t_gps_s.size
    v_n, sd = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    drift, n_sat = np.full(n, np.nan), np.zeros(n, dtype=np.int64)

    def find(t: FloatArray, t_end: FloatArray) -> tuple[npt.NDArray[np.int64],
                                                        npt.NDArray[np.bool_]]:
        order = np.argsort(t_end, kind="stable")
        j = _match(t, t_end[order])
        k = np.where(j >= 0, order[np.maximum(j, 0)], 0)
        return k.astype(np.int64), (j >= 0) & ok[k]

    if vel.method == "doppler":
        k, use = find(t_gps_s, vel.t1_gps_s)
        e = np.flatnonzero(use)
        cne = vel.C_ne[k[e]]
        v_n[e] = np.einsum("kij,kj->ki", cne, vel.v_e_mps[k[e]])
        cov_n = np.einsum("kij,kjl,kml->kim", cne, vel.cov_e[k[e], :3, :3], cne)
        sd[e] = np.sqrt(np.abs(np.diagonal(cov_n, axis1=1, axis2=2)))
        drift[e] = vel.clk_drift_mps[k[e]]
        n_sat[e] = vel.n_used[k[e]]
        return v_n, sd, drift, n_sat
    ka, ua = find(t_gps_s, vel.t1_gps_s)   # the interval ending at the epoch
    kb, ub = find(t_gps_s, vel.t0_gps_s)   # the interval starting there
    e = np.flatnonzero(ua & ub)
    a, b = ka[e], kb[e]
    # the outer intervals: ending where a starts, starting where b ends
    kp, up = find(vel.t0_gps_s[a], vel.t1_gps_s)
    kn, un = find(vel.t1_gps_s[b], vel.t0_gps_s)
    dt = vel.t1_gps_s - vel.t0_gps_s
    tol = 1e-3 * dt[a]
    four = (up & un & (np.abs(dt[kp] - dt[a]) < tol) & (np.abs(dt[kn] - dt[a]) < tol)
            & (np.abs(dt[b] - dt[a]) < tol))
    idx = np.stack([np.where(four, kp, a), a, b, np.where(four, kn, b)])   # (4, P)
    cne = vel.C_ne[a]
    # C[j, l]: (P, 3, 3) NED covariance of the interval velocities idx[j], idx[l]
    blocks = np.zeros((4, 4, e.size, 3, 3))
    for j in range(4):
        blocks[j, j] = np.nan_to_num(vel.cov_e[idx[j], :3, :3])
        for m in range(j + 1, 4):
            blocks[j, m] = _pair_cov(vel, idx[j], idx[m], adjacent=m == j + 1)[:, :3, :3]
            blocks[m, j] = np.transpose(blocks[j, m], (0, 2, 1))
    blocks = np.einsum("pab,jlpbc,pdc->jlpad", cne, blocks, cne)
    vn_j = np.einsum("pab,jpb->jpa", cne, np.nan_to_num(vel.v_e_mps[idx]))   # (4, P, 3)

    def combine(w: FloatArray) -> tuple[FloatArray, FloatArray]:
        """w (P, 3, 4): per NED axis the interval weights → (P, 3) velocity, (P, 3, 3)
        covariance."""
        return (np.einsum("pij,jpi->pi", w, vn_j),
                np.einsum("pij,pkl,jlpik->pik", w, w, blocks))

    mean2 = np.broadcast_to(np.array([0.0, 0.5, 0.5, 0.0]), (e.size, 3, 4))
    # The fourth-order difference removes the Δt²/6 d³r/dt³ error of the mean but adds
    # noise (σ × 1.35 with white phase noise): each NED axis uses it where its
    # curvature term d = Σ (1, −1, −1, 1)/12 · m is significant (|d|/σ_d > 2.58, 99 %).
    d, cov_d = combine(np.where(four[:, None, None], mean2 - FOURTH_ORDER, 0.0))
    sd_d = np.sqrt(np.abs(np.diagonal(cov_d, axis1=1, axis2=2)))
    fourth = four[:, None] & (np.abs(d) > CURVATURE_Z * sd_d)
    w = np.where(fourth[..., None], FOURTH_ORDER, mean2)
    ve_n, cov_n = combine(w)
    v_n[e] = ve_n
    sd[e] = np.sqrt(np.abs(np.diagonal(cov_n, axis1=1, axis2=2)))
    drift[e] = 0.5 * (vel.clk_drift_mps[a] + vel.clk_drift_mps[b])
    n_sat[e] = np.maximum(vel.n_used[a], vel.n_used[b])
    return v_n, sd, drift, n_sat


def nav_solution_from(pos: SppResult, vel: VelocityResult | None,
                      config: dict[str, Any] | None = None, name: str = "spp",
                      point: SolutionPoint | None = None) -> NavSolution:
    """A :class:`~mavpost.log.NavSolution` from SPP positions and (optional) velocities."""
    t = pos.t_gps_s
    n = t.size
    x = pos.r_e_m
    good = np.all(np.isfinite(x), axis=1)
    lat, lon, h = (np.full(n, np.nan) for _ in range(3))
    sd_p = np.full((n, 3), np.nan)
    if good.any():
        la, lo, hh = (np.atleast_1d(a) for a in lla_from_ecef(x[good]))
        lat[good], lon[good], h[good] = la, lo, hh
        cne = C_ne(la, lo)
        cov_n = np.einsum("eij,ejk,elk->eil", cne, pos.cov_e_m2[good], cne)
        sd_p[good] = np.sqrt(np.abs(np.diagonal(cov_n, axis1=1, axis2=2)))
    if vel is not None:
        v_n, sd_v, drift, vel_n = velocity_at_epochs(vel, t)
    else:
        v_n, sd_v = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
        drift, vel_n = np.full(n, np.nan), np.zeros(n, dtype=np.int64)
    nan = np.full(n, np.nan)
    cols: dict[str, Any] = {
        "t_gps_s": t, "lat_rad": lat, "lon_rad": lon, "h_m": h,
        "vn_mps": v_n[:, 0], "ve_mps": v_n[:, 1], "vd_mps": v_n[:, 2],
        "roll_rad": nan, "pitch_rad": nan, "yaw_rad": nan,
        "pn_sigma_m": sd_p[:, 0], "pe_sigma_m": sd_p[:, 1], "pd_sigma_m": sd_p[:, 2],
        "vn_sigma_mps": sd_v[:, 0], "ve_sigma_mps": sd_v[:, 1], "vd_sigma_mps": sd_v[:, 2],
    }
    for i, s in enumerate(pos.systems):
        cols["clk_m" if i == 0 else f"clk_{s}_m"] = pos.clk_s[:, i] * C_MPS
    cols.update({
        "clk_drift_mps": drift, "n_sat": pos.n_sat, "gdop": pos.gdop, "pdop": pos.pdop,
        "hdop": pos.hdop, "vdop": pos.vdop, "pl_m": pos.pl_m, "spp_flags": pos.flags,
        "vel_n_sat": vel_n,
    })
    return NavSolution(NAV_SOLUTION.make(cols), name=name, config=config or {},
                       point=point or SolutionPoint("antenna"))


def gnss_solution(log: FlightLog, config: GnssConfig | None = None) -> NavSolution:
    """GNSS-only navigation solution of a log (antenna position, velocity, no attitude).

    The ionosphere model is decided first (``iono="auto"``: Klobuchar when the log has
    the GPS coefficients, else none, with a warning in the solution's config); then the
    slips, the observation index and the corrected table are computed once, SPP runs on
    the table, and the velocity on the same table at the SPP positions with SPP's
    receiver clock.

    Args:
        log: a :class:`~mavpost.log.FlightLog` with ``gnss_obs`` and ``ephemeris``
            (and ``iono`` for the Klobuchar model).
        config: :class:`GnssConfig`.
    Returns:
        :class:`~mavpost.log.NavSolution` named ``"spp"``, one row per epoch, describing
        the antenna (``point``); its config echoes the options (the resolved model),
        warnings, the satellites used per system, the velocity method and the inputs.
    Raises:
        DataError: no observations, no ephemeris valid for them (e.g. a navigation
            file of another day), ...
        ConfigError: ``iono="klobuchar"`` without the coefficients.
    """
    cfg = config or GnssConfig()
    model, note = cfg.model.resolve_iono(log.iono)
    cfg = dataclasses.replace(cfg, spp=dataclasses.replace(cfg.spp, model=model))
    vcfg = cfg.velocity_config()
    need_slips = cfg.velocity in ("auto", "tdcp") and vcfg.slips is not None
    table, slips = prepare_table(log, model, vcfg.slips if need_slips else None)
    pos = spp_log(log, cfg.spp, table=table)
    vel, method = (_velocity(receiver_table(table, pos), slips, cfg)
                   if cfg.velocity != "none" else (None, "none"))
    echo = {
        "filter": "spp",
        "point": "antenna",
        "model": dataclasses.asdict(model),
        "spp": dataclasses.asdict(cfg.spp),
        "velocity": cfg.velocity,
        "velocity_method": method,
        "velocity_options": dataclasses.asdict(vcfg),
        "warnings": [note] if note else [],
        "satellites_used": dict(pos.sats_per_system),
        "bands": dict(table.band),
        "n_epochs": len(pos),
        "n_no_solution": int((~pos.ok).sum()),
        "n_no_ephemeris": pos.n_no_ephemeris,
        "sources": list(log.meta.sources),
    }
    lever = log.meta.lever_arm_ba_b_m
    return nav_solution_from(pos, vel, echo, point=SolutionPoint("antenna", lever))
