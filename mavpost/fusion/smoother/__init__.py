"""Factor-graph smoother (gtsam): the best these sensors can tell after the flight.

:func:`run_smoother` turns a log with an IMU and raw GNSS into a
:class:`~mavpost.log.NavSolution` (same table as the forward filter) plus a record of
every GNSS measurement (used, down-weighted by the robust kernel, or rejected).

* The graph (:mod:`.graph`): pose, velocity, IMU bias and receiver clock per GNSS epoch,
  the IMU's scale factors and misalignments for the flight, ``ImuFactor`` from the IMU
  samples in between (Earth rate as Coriolis), bias and clock processes, pseudorange
  and TDCP factors (:mod:`.measurements`) with robust weights, priors from the initial
  alignment.  Every covariance comes from the datasheet (:mod:`.config`); the GNSS
  model (σ, mask, atmosphere) is the forward filter's ``FilterConfig.gnss``.
* The solver: Levenberg-Marquardt over the whole flight driven from Python (gtsam
  linearises its own factors and solves the damped sparse system), seeded by
  :mod:`.seed`; marginal covariances give the 1σ; ``solver="window"`` smooths long
  flights in overlapping windows, each held at its start by the previous window's
  marginals, so memory is bounded by the window.
* Pseudorange errors as the forward filter models them (:mod:`mavpost.fusion.rangebias`):
  white noise, the code multipath of each satellite as a Gauss–Markov process (σ from
  the log's code minus carrier, τ the filter's), weighted by its equivalent white noise
  (:func:`.measurements.multipath_equivalent_sigma_m`: the information a correlated
  track really holds about the slowly varying trajectory offset, no state per epoch), a
  range bias per satellite and half hour (orbit/clock, residual atmosphere; the GNSS
  layer's σ as prior) and one residual-ionosphere scale common to all satellites.
  With ``range_bias_block_s=0`` the slow part is white instead and the position's 1σ
  gets its consider covariance (:func:`.measurements.slow_error_covariance`).
* Gyro drift: the bias random walk between epochs, with a density that includes the
  temperature-driven bias change the datasheet allows over the logged temperature
  span, instead of extra bias-rate states (see :mod:`.config`): a ramp of the full
  datasheet size costs the random walk one σ², so the smoother follows it; on the
  sample flight its attitude error is below the 20-state filter's on every axis
  (benchmarks/RESULTS.md).

This package is the only place in mavpost that imports gtsam.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gtsam
import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import DataError, MavpostError
from mavpost.fusion.smoother.config import SmootherConfig, noise_figures
from mavpost.fusion.smoother.graph import (
    Marginal,
    Problem,
    SolveStats,
    bias_walk,
    extract,
    gravity_params,
    imu_segments,
    initial_values,
    levenberg_marquardt,
    marginals,
    preintegrate,
    priors,
)
from mavpost.fusion.smoother.measurements import (
    GnssRows,
    LocalFrame,
    gnss_rows,
    pseudorange_model,
    slow_error_covariance,
)
from mavpost.fusion.smoother.seed import Seed, seed_biases, seed_from_filter, seed_from_gnss
from mavpost.fusion.smoother.solution import measurement_records, solution_table
from mavpost.geo.rotations import C_from_euler
from mavpost.gnss.config import GnssModelConfig
from mavpost.log import FlightLog, NavSolution

if TYPE_CHECKING:
    from mavpost.fusion.config import FilterConfig
    from mavpost.fusion.filter import FilterResult

FloatArray = npt.NDArray[np.float64]

__all__ = ["Seed", "SmootherConfig", "SmootherResult", "run_smoother", "seed_from_filter",
           "seed_from_gnss"]


@dataclass(frozen=True, eq=False)
class SmootherResult:
    """What :func:`run_smoother` returns.

    Attributes:
        solution: the :class:`~mavpost.log.NavSolution` at the GNSS epochs (name ``gtsam``).
        measurements: one row per GNSS measurement, the forward filter's columns
            (``t_gps_s, sat, kind`` pr or tdcp, ``used, reason, innovation,
            innovation_var, sigma``) plus ``weight`` and ``status`` (used, down-weighted,
            rejected).
        stats: solver statistics; timings: seconds per stage.
        marginal: covariances per epoch (None when not computed).
        frame: the graph's local frame.
    """

    solution: NavSolution
    measurements: pd.DataFrame
    stats: SolveStats
    timings: dict[str, float]
    marginal: Marginal | None
    frame: LocalFrame


def _absolute(log: FlightLog, outages: Sequence[tuple[float, float]]
              ) -> list[tuple[float, float]]:
    """Outages (start s from the log start, duration) → (start, end) GPS times."""
    if not outages or log.gnss_obs is None or log.imu is None:
        return []
    t0 = float(min(log.imu["t_gps_s"].iloc[0], log.gnss_obs["t_gps_s"].iloc[0]))
    return [(t0 + a, t0 + a + d) for a, d in outages]


def _withhold(log: FlightLog, windows: Sequence[tuple[float, float]]) -> FlightLog:
    """The log without GNSS observations in the (start, end) GPS-time windows."""
    if not windows or log.gnss_obs is None:
        return log
    t = log.gnss_obs["t_gps_s"].to_numpy()
    drop = np.zeros(t.size, dtype=bool)
    for a, b in windows:
        drop |= (t >= a) & (t < b)
    return log.replace(gnss_obs=log.gnss_obs.loc[~drop].reset_index(drop=True))


def _window(log: FlightLog, t_start: float | None, t_end: float | None) -> FlightLog:
    if t_start is None and t_end is None:
        return log
    lo = -np.inf if t_start is None else t_start
    hi = np.inf if t_end is None else t_end

    def cut(df: pd.DataFrame | None) -> pd.DataFrame | None:
        if df is None:
            return None
        t = df["t_gps_s"].to_numpy()
        return df.loc[(t >= lo) & (t <= hi)].reset_index(drop=True)

    return log.replace(imu=cut(log.imu), gnss_obs=cut(log.gnss_obs),
                       gnss_epochs=cut(log.gnss_epochs))


def run_smoother(log: FlightLog, config: SmootherConfig | None = None, *,
                 seed: Seed | None = None, filter_result: FilterResult | None = None,
                 gnss: GnssModelConfig | None = None,
                 t_start_gps_s: float | None = None,
                 t_end_gps_s: float | None = None,
                 outages: Sequence[tuple[float, float]] = (),
                 progress: Callable[[int, float], None] | None = None) -> SmootherResult:
    """Smooth a flight with the factor graph.

    Args:
        log: a :class:`~mavpost.log.FlightLog` with ``imu``, ``gnss_obs`` and
            ``ephemeris`` (lever arm and datasheet figures from its metadata).
        config: :class:`SmootherConfig`.
        seed: the initial trajectory at the GNSS epochs; None → from
            ``filter_result`` when given, else from a run of the forward filter
            (``tdcp20``), else (a log the filter cannot start on) :func:`seed_from_gnss`.
        filter_result: a forward filter's result on the same log, to seed from.
        gnss: the GNSS measurement model (systems, signals, mask, atmosphere, σ), the
            forward filter's ``FilterConfig.gnss``; None: the one
            :func:`~mavpost.fusion.config.load_config` gives the ``tdcp20`` filter
            from the log's datasheet figures (the model of the default seed).
        outages: (start, duration) in s from the log start: GNSS withheld there (the
            graph then has no epoch in the outage; the IMU factor spans it).
        t_start_gps_s, t_end_gps_s: smooth only this window of the log.
        progress: called with (iteration, cost) after each accepted step.
    Raises:
        DataError: no IMU, no GNSS observations or ephemerides, or no overlap.
    """
    cfg = config or SmootherConfig()
    fcfg = filter_config(log, gnss)
    held = _absolute(log, outages)
    if cfg.solver == "window":
        return _run_windows(_window(log, t_start_gps_s, t_end_gps_s), cfg, fcfg,
                            filter_result, progress, outages, held)
    return _run_batch(log, cfg, fcfg, seed, filter_result, t_start_gps_s, t_end_gps_s,
                      progress, held_gps_s=held)


def filter_config(log: FlightLog, gnss: GnssModelConfig | None = None) -> FilterConfig:
    """The ``tdcp20`` filter configuration from the log's datasheet figures, with the
    GNSS model ``gnss`` when given: the seed's filter and the smoother's GNSS factors."""
    from mavpost.fusion.config import load_config

    cfg = load_config("tdcp20", log.meta.sensor_specs)
    return cfg if gnss is None else dataclasses.replace(cfg, gnss=gnss)


def _run_batch(log: FlightLog, cfg: SmootherConfig, fcfg: FilterConfig, seed: Seed | None,
               filter_result: FilterResult | None, t_start_gps_s: float | None,
               t_end_gps_s: float | None, progress: Callable[[int, float], None] | None,
               handover: SmootherResult | None = None,
               held_gps_s: Sequence[tuple[float, float]] = ()) -> SmootherResult:
    """The batch smoother of one graph (see :func:`run_smoother`); ``handover``: a
    previous window's result whose state and marginals at this graph's first epoch
    replace the seed's first state and the alignment priors.  Epochs inside the
    ``held_gps_s`` (start, end) GPS-time windows stay in the graph without GNSS factors."""
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    log = _window(log, t_start_gps_s, t_end_gps_s)
    if log.imu is None or len(log.imu) < 2:
        raise DataError("the smoother needs IMU samples; the log holds none")
    if log.gnss_obs is None or len(log.gnss_obs) == 0:
        raise DataError("the smoother needs raw GNSS observations; the log holds none")
    t_imu = log.imu["t_gps_s"].to_numpy(dtype=np.float64)
    temp = (log.imu["temp_degc"].to_numpy(dtype=np.float64) if "temp_degc" in log.imu
            else np.full(1, np.nan))
    span = float(np.nanmax(temp) - np.nanmin(temp)) if np.isfinite(temp).any() else 0.0
    noise = noise_figures(log.meta.sensor_specs, span, float(t_imu[-1] - t_imu[0]),
                          cfg.noise_overrides)
    l_ba = np.asarray(log.meta.lever_arm_ba_b_m or (0.0, 0.0, 0.0), dtype=np.float64)

    # epochs inside the IMU span
    obs = log.gnss_obs
    t_obs = obs["t_gps_s"].to_numpy(dtype=np.float64)
    obs = obs.loc[(t_obs > t_imu[0]) & (t_obs <= t_imu[-1])].reset_index(drop=True)
    t_ep_all = np.unique(np.round(obs["t_gps_s"].to_numpy(dtype=np.float64), 6))
    if t_ep_all.size < 2:
        raise DataError("fewer than two GNSS epochs inside the IMU log: nothing to smooth")
    if seed is None and filter_result is not None:
        seed = seed_from_filter(filter_result, t_ep_all)
    held = _withhold(log, held_gps_s)
    obs_held = held.gnss_obs
    assert obs_held is not None
    t_held = obs_held["t_gps_s"].to_numpy(dtype=np.float64)
    obs_held = obs_held.loc[(t_held > t_imu[0]) & (t_held <= t_imu[-1])].reset_index(drop=True)
    if seed is None and cfg.seed == "gnss":
        seed = seed_from_gnss(held.replace(gnss_obs=obs_held), t_ep_all,
                              noise.acc_bias_sigma_mps2)
    if seed is None:
        seed = default_seed(held.replace(gnss_obs=obs_held), t_ep_all,
                            noise.acc_bias_sigma_mps2, fcfg)
    if handover is not None:
        seed = _handover(seed, handover)
    times["seed"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    r_ant_seed = seed.r_eb_e  # the lever arm is < 0.2 m: irrelevant for the corrections
    # the code multipath σ: the seed filter's, measured on the whole log, else this log's
    by_filter = cfg.code_multipath and fcfg.code_multipath_from_log and math.isfinite(
        seed.code_multipath_sigma_m)
    sig_mp = (seed.code_multipath_sigma_m if by_filter else fcfg.code_multipath_sigma_m)
    rows = gnss_rows(obs_held, log.ephemeris, log.iono, seed.t_gps_s, r_ant_seed, seed.clk_m,
                     t_epochs=t_ep_all, model=fcfg.gnss, block_s=cfg.range_bias_block_s,
                     multipath_sigma_m=sig_mp if cfg.code_multipath else 0.0,
                     multipath_tau_s=fcfg.code_multipath_tau_s,
                     multipath_from_log=(cfg.code_multipath and fcfg.code_multipath_from_log
                                         and not by_filter),
                     iono_common_share=fcfg.iono_common_share, iono_scale=cfg.iono_scale)
    if by_filter:
        rows = dataclasses.replace(rows, multipath_source="forward filter: log (code minus "
                                   "carrier)")
    if rows.t_epoch_gps_s.size != seed.t_gps_s.size or np.max(
            np.abs(rows.t_epoch_gps_s - seed.t_gps_s)) > 1e-3:
        seed = _resample_seed(seed, rows.t_epoch_gps_s)
    frame = LocalFrame.at(seed.r_eb_e[0])
    seed = clock_on_code(seed, rows, frame, l_ba)
    times["gnss_rows"] = time.perf_counter() - t1

    t2 = time.perf_counter()
    seg = imu_segments(log.imu, rows.t_epoch_gps_s)
    params = gravity_params(seed, frame, noise)
    walk = bias_walk(seg, rows.t_epoch_gps_s, noise)
    n_ep = rows.t_epoch_gps_s.size
    b_seed = seed_biases(seed)
    pims = preintegrate(seg, n_ep, params,
                        [gtsam.imuBias.ConstantBias(b[:3], b[3:]) for b in b_seed[:-1]])
    prob = Problem(rows, frame, noise, cfg, l_ba, pims, priors(seed, frame, noise, rows, walk),
                   walk)
    values = initial_values(seed, frame, rows.n_bias, prob.has_scale, prob.has_iono)
    times["build"] = time.perf_counter() - t2

    t3 = time.perf_counter()
    prob.cfg = dataclasses.replace(cfg, reject_k=np.inf)
    values, stats = levenberg_marquardt(prob, values, cfg, progress)
    # re-preintegrate about the estimated biases (first-order bias correction exact again)
    st = extract(values, n_ep, rows.n_bias)
    if np.max(np.abs(st.bias - b_seed)) > 0.0:
        biases = [gtsam.imuBias.ConstantBias(b[:3], b[3:]) for b in st.bias[:-1]]
        pims = preintegrate(seg, n_ep, params, biases)
        prob = Problem(rows, frame, noise, cfg, l_ba, pims,
                       priors(seed, frame, noise, rows, walk), walk)
        values, stats2 = levenberg_marquardt(prob, values, cfg, progress)
        stats = SolveStats(stats.iterations + stats2.iterations, stats.cost_start,
                           stats2.cost_end, stats2.factorisation,
                           stats.time_s + stats2.time_s, stats.lambdas + stats2.lambdas)
    times["solve"] = time.perf_counter() - t3

    t4 = time.perf_counter()
    marg = marginals(prob, values) if cfg.marginals else None
    times["marginals"] = time.perf_counter() - t4
    result = _assemble(prob, values, seed, rows, frame, marg, cfg, stats, times, fcfg.gnss)
    times["total"] = time.perf_counter() - t0
    return result


MS_M = 299792458.0e-3
"""One millisecond of receiver clock, as a range (the step of a receiver's clock steering)."""


def clock_on_code(seed: Seed, rows: GnssRows, frame: LocalFrame, l_ba_b: FloatArray) -> Seed:
    """The seed with its receiver clock moved onto the graph's pseudoranges where they
    disagree by more than 1 km: a seed made with another clock convention (a forward
    filter that kept its clock continuous through a receiver's 1 ms steering step, while
    the graph's observations, cut to a window after the step, carry it) would start
    300 km off, which the robust kernel turns into a crawl.  Per epoch the offset is the
    median code residual at the seed, rounded to whole milliseconds when it is within
    1 km of one (the step itself); other epochs keep the seed's clock."""
    pr = rows.pr
    if len(pr) == 0:
        return seed
    vals = initial_values(seed, frame, 0)
    st = extract(vals, len(seed.t_gps_s), 0)
    r, _ = pseudorange_model(pr, frame, st.C_wb, st.p_w, st.clk[:, 0], np.zeros(0), l_ba_b)
    off = np.full(len(seed.t_gps_s), np.nan)
    order = np.argsort(pr.ep, kind="stable")
    ep, res = pr.ep[order], -r[order]
    starts = np.flatnonzero(np.r_[True, np.diff(ep) > 0])
    for a, b in zip(starts, np.r_[starts[1:], ep.size], strict=True):
        off[ep[a]] = float(np.median(res[a:b]))
    ok = np.isfinite(off)
    if not ok.any():
        return seed
    off = np.interp(seed.t_gps_s, seed.t_gps_s[ok], off[ok])
    ms = np.round(off / MS_M) * MS_M
    off = np.where(np.abs(off - ms) < 1e3, ms, off)
    off = np.where(np.abs(off) > 1e3, off, 0.0)
    if not np.any(off):
        return seed
    return dataclasses.replace(seed, clk_m=seed.clk_m + off,
                               source=seed.source + "; clock moved onto the pseudoranges")


def default_seed(log: FlightLog, t_gps_s: FloatArray, acc_bias_sigma_mps2: float,
                 fcfg: FilterConfig) -> Seed:
    """The forward filter's solution (configuration ``fcfg``) as the seed; the GNSS-only
    seed where the filter cannot run on the log."""
    from mavpost.fusion.filter import run_filter

    try:
        res = run_filter(log, fcfg)
        return seed_from_filter(res, t_gps_s)
    except MavpostError:
        return seed_from_gnss(log, t_gps_s, acc_bias_sigma_mps2)


def _handover(seed: Seed, prev: SmootherResult) -> Seed:
    """The seed with its first state and prior covariances from a previous window."""
    tab = prev.solution.table
    t = tab["t_gps_s"].to_numpy()
    j = int(np.argmin(np.abs(t - seed.t_gps_s[0])))
    if abs(t[j] - seed.t_gps_s[0]) > 1e-3 or prev.marginal is None:
        raise DataError("smoother windows do not share an epoch: make the overlap longer "
                        "than the GNSS interval")
    m = prev.marginal
    r = prev.solution.r_eb_e()[j]
    C_nw = prev.frame.C_nw(r)
    r_all, v_all, C_all = seed.r_eb_e.copy(), seed.v_eb_n.copy(), seed.C_nb.copy()
    r_all[0] = r
    v_all[0] = tab[["vn_mps", "ve_mps", "vd_mps"]].to_numpy()[j]
    C_all[0] = C_from_euler(tab["roll_rad"].iloc[j], tab["pitch_rad"].iloc[j],
                            tab["yaw_rad"].iloc[j])
    b = seed_biases(seed).copy()
    b[0] = tab[[f"ba_{a}_mps2" for a in "xyz"] + [f"bg_{a}_rps" for a in "xyz"]].to_numpy()[j]
    clk, drift = seed.clk_m.copy(), seed.clk_drift_mps.copy()
    clk[0], drift[0] = tab["clk_m"].iloc[j], tab["clk_drift_mps"].iloc[j]
    cov = {"pose": m.pose[j], "vel_n": C_nw @ m.vel[j] @ C_nw.T, "bias": m.bias[j],
           "clk": m.clk[j]}
    return dataclasses.replace(seed, r_eb_e=r_all, v_eb_n=v_all, C_nb=C_all,
                               acc_bias_mps2=b[:, :3], gyro_bias_rps=b[:, 3:], clk_m=clk,
                               clk_drift_mps=drift, prior_cov=cov,
                               source=seed.source + "; held by the previous window")


def _run_windows(log: FlightLog, cfg: SmootherConfig, fcfg: FilterConfig,
                 filter_result: FilterResult | None,
                 progress: Callable[[int, float], None] | None,
                 outages: Sequence[tuple[float, float]] = (),
                 held_gps_s: Sequence[tuple[float, float]] = ()) -> SmootherResult:
    """Overlapping batch windows; each keeps the epochs away from its ends.  ``outages``
    (s from the log start) reach the filter that seeds; ``held_gps_s`` the windows."""
    if log.imu is None or len(log.imu) < 2:
        raise DataError("the smoother needs IMU samples; the log holds none")
    t_imu = log.imu["t_gps_s"].to_numpy(dtype=np.float64)
    ta, tb = float(t_imu[0]), float(t_imu[-1])
    if cfg.seed == "filter" and filter_result is None:
        from mavpost.fusion.filter import run_filter

        try:
            filter_result = run_filter(log, fcfg, outages)
        except MavpostError:
            filter_result = None
    batch = dataclasses.replace(cfg, solver="batch", seed="gnss" if filter_result is None
                                else cfg.seed)
    step = cfg.window_s - cfg.overlap_s
    half = 0.5 * cfg.overlap_s
    prev: SmootherResult | None = None
    tabs, meas, margs = [], [], []
    iters, t_total = 0, 0.0
    s0 = ta
    while True:
        s1 = min(s0 + cfg.window_s, tb)
        last = s1 >= tb - 1e-6
        res = _run_batch(log, batch, fcfg, None, filter_result, s0, s1, progress,
                         handover=prev, held_gps_s=held_gps_s)
        t = res.solution.table["t_gps_s"].to_numpy()
        lo = -np.inf if prev is None else s0 + half
        hi = np.inf if last else s1 - half
        keep = (t >= lo) & (t < hi)
        tabs.append(res.solution.table.loc[keep])
        mt = res.measurements["t_gps_s"].to_numpy()
        meas.append(res.measurements.loc[(mt >= lo) & (mt < hi)])
        if res.marginal is not None:
            margs.append(Marginal(res.marginal.pose[keep], res.marginal.vel[keep],
                                  res.marginal.bias[keep], res.marginal.clk[keep]))
        iters += res.stats.iterations
        t_total += res.timings["total"]
        if last:
            break
        prev, s0 = res, s0 + step
    sol = NavSolution(pd.concat(tabs, ignore_index=True), name="gtsam",
                      config={**res.solution.config, "solver": "window",
                              "window_s": cfg.window_s, "overlap_s": cfg.overlap_s,
                              "windows": len(tabs)})
    marg = (Marginal(*(np.concatenate([getattr(m, f) for m in margs])
                       for f in ("pose", "vel", "bias", "clk"))) if margs else None)
    stats = SolveStats(iters, float("nan"), res.stats.cost_end, res.stats.factorisation,
                       t_total, [])
    return SmootherResult(sol, pd.concat(meas, ignore_index=True), stats,
                          {"total": t_total}, marg, res.frame)


def _resample_seed(seed: Seed, t: FloatArray) -> Seed:
    """The seed at other epochs (linear in position, velocity, clock; nearest attitude)."""
    def lin(a: FloatArray) -> FloatArray:
        if a.ndim == 1:
            return np.interp(t, seed.t_gps_s, a)
        return np.stack([np.interp(t, seed.t_gps_s, a[:, i]) for i in range(a.shape[1])], 1)
    k = np.clip(np.searchsorted(seed.t_gps_s, t), 0, len(seed.t_gps_s) - 1)
    return dataclasses.replace(seed, t_gps_s=t, r_eb_e=lin(seed.r_eb_e), v_eb_n=lin(seed.v_eb_n),
                               C_nb=seed.C_nb[k], clk_m=lin(seed.clk_m),
                               clk_drift_mps=lin(seed.clk_drift_mps))


def _assemble(prob: Problem, values: gtsam.Values, seed: Seed, rows: GnssRows,
              frame: LocalFrame, marg: Marginal | None, cfg: SmootherConfig,
              stats: SolveStats, times: dict[str, float], gnss_model: GnssModelConfig
              ) -> SmootherResult:
    n_ep = rows.t_epoch_gps_s.size
    st = extract(values, n_ep, rows.n_bias)
    r_e = frame.to_e(st.p_w)
    C_nw = frame.C_nw(r_e)
    C_nb = C_nw @ st.C_wb
    v_n = np.einsum("eij,ej->ei", C_nw, st.v_w)
    cov_p = cov_v = cov_a = bias_sd = None
    lin = prob.gnss(st)
    prob.weights(lin)
    pr, td = rows.pr, rows.tdcp
    if marg is not None:
        # the slowly varying range errors the graph took as white (consider covariance)
        slow_n = slow_error_covariance(pr, n_ep, r_e, prob.pr_w / pr.sigma_m**2)
        C_bn = np.swapaxes(C_nb, 1, 2)
        pose = marg.pose.copy()
        pose[:, 3:, 3:] += C_bn @ slow_n @ C_nb
        marg = dataclasses.replace(marg, pose=pose)
        rot = C_nb
        cov_a = rot @ marg.pose[:, :3, :3] @ np.swapaxes(rot, 1, 2)
        cov_p = rot @ marg.pose[:, 3:, 3:] @ np.swapaxes(rot, 1, 2)
        cov_v = C_nw @ marg.vel @ np.swapaxes(C_nw, 1, 2)
        bias_sd = np.sqrt(np.diagonal(marg.bias, axis1=1, axis2=2))
    used_pr = np.bincount(pr.ep[prob.pr_w > 0], minlength=n_ep)
    config: dict[str, Any] = {
        "filter": "gtsam", "point": "imu", "smoother": dataclasses.asdict(cfg),
        "gnss": dataclasses.asdict(gnss_model),
        "seed": seed.source, "heading_valid_gps_s": seed.heading_valid_gps_s,
        "noise_figures": dict(prob.noise.specs),
        "frame_origin_e_m": frame.r0_e_m.tolist(),
        "iterations": stats.iterations, "factorisation": stats.factorisation,
        "cost_start": stats.cost_start, "cost_end": stats.cost_end,
        "n_epochs": int(n_ep), "n_pseudorange": len(pr), "n_tdcp": len(td),
        "n_range_biases": rows.n_bias, "n_slips": rows.n_slips,
        "iono_scale": st.iono_scale if prob.has_iono else None,
        "code_multipath_sigma_m": rows.multipath_sigma_m,
        "code_multipath_tau_s": rows.multipath_tau_s,
        "code_multipath_source": rows.multipath_source,
        "clock_jumps": len(rows.clock_jumps), "timings_s": times,
    }
    sol = solution_table(rows.t_epoch_gps_s, r_e, v_n, C_nb, st.bias, st.clk, cov_p, cov_v,
                         cov_a, bias_sd, used_pr, config)
    meas = pd.concat([
        measurement_records("pr", pr.t_gps_s, pr.sat, lin.pr_r, pr.robust_sigma_m,
                            prob.pr_w),
        measurement_records("tdcp", td.t_gps_s, td.sat, lin.td_r, td.sigma_m, prob.td_w),
    ], ignore_index=True)
    return SmootherResult(sol, meas, stats, times, marg, frame)
