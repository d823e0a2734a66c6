"""Cycle-slip and receiver clock-jump detection on carrier-phase observations.

The receiver's loss-of-lock indicator is not trusted alone: many slips come without
it (and the LLI of a RINEX file is only as good as the converter that wrote it).  The
tests here work on the observations themselves, between consecutive epochs of one
satellite and signal (an *interval*):

(i) **Doppler–phase consistency.**  The phase change over the interval is predicted
    by the mean of the two Dopplers: ΔΦ ≈ −½(D₀ + D₁) Δt cycles (Doppler positive for
    approaching satellites, phase growing with range).  The residual, in metres, has
    its common part over the satellites of the interval (receiver clock effects)
    removed by the median, and is compared with a threshold built from the noise:
    ``k · sqrt(2 σ_φ² + ½ (λ σ_D Δt)²) + ρ⃛_max Δt³ / 12`` (phase noise, Doppler noise
    integrated over the interval, and the trapezoid-rule error for the largest range
    jerk), or ``k`` times the robust running σ of the residual of that signal (receivers
    differ in Doppler quality), whichever is larger, never below ``doppler_min_cyc``
    cycles.
(ii) **Geometry-free.**  For two phase signals of a satellite, G = λ_a Φ_a − λ_b Φ_b
    (metres) is free of geometry and clocks; over an interval it changes only with
    the ionosphere (slowly) and with slips.  The change is compared with its
    prediction from the previous interval (linear ionosphere trend); a jump above a
    threshold that follows the local ionospheric activity (between 5 and 15 cm by
    default) flags the interval.  Signals on the same band give an
    ionosphere-free difference too, so any second phase signal helps.  Which signal
    slipped: with two or more partners, the reference is blamed when every
    combination jumps by the same amount, otherwise the partners that jump; with one
    partner both are flagged.
(iii) **TDCP residuals** are tested inside :func:`mavpost.gnss.tdcp.velocity_tdcp`
    (after estimating displacement and clock drift, the observation with the largest
    standardised residual above k·σ is excluded, and the interval solved again); it
    reports its exclusions with :data:`SlipReason.TDCP_RESIDUAL`.

**Receiver clock jumps.**  Receivers that keep their clock within ±1 ms of GPS time
step it by whole milliseconds; all pseudoranges and/or all phases of the epoch then
jump by k · 299 792.458 m.  :func:`detect_clock_jumps` finds the epochs where the
median (over satellites) of the code-minus-phase change, the phase-minus-Doppler and
the code-minus-Doppler change is a non-zero whole number of light-milliseconds while
most satellites agree with it; :func:`repair_clock_jumps` removes them.  The slip
tests above remove the common mode of each interval before thresholding, so a clock
jump never shows up as slips on every satellite, and TDCP absorbs a jump common to
all phases in its clock term.  Without Doppler a jump common to code *and* phase is
invisible to observation-only tests (and harmless to them).

Written here because no maintained PyPI package offers these tests on a long-form
observation table; they are short, and their thresholds need to be stated and tuned
on the data mavpost reads.  All tests are vectorised over the whole table (no
per-epoch Python loop).
Reasons are :class:`SlipReason` bits per observation row; a flag on a row means "the
phase of this row is not continuous with the previous epoch of this signal", the
meaning of RINEX LLI bit 0.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss._median import (
    group_median,
    group_medians,
    running_median,
    segment_bounds,
    segment_median,
    sort_by,
)
from mavpost.gnss.obsindex import Intervals, SignalCodes, phase_intervals, signal_codes
from mavpost.log import GNSS_OBS, LLI_LOSS_OF_LOCK, require_columns

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

LIGHT_MS_M = C_MPS * 1e-3
"""One light-millisecond, m (the size of a 1 ms receiver clock jump)."""


class SlipReason(enum.IntFlag):
    """Why a phase observation is flagged (bits, combined with ``|``)."""

    LLI = 1
    """The receiver set loss of lock (LLI bit 0)."""
    DOPPLER = 2
    """Phase change disagrees with the integrated Doppler."""
    GEOMETRY_FREE = 4
    """Geometry-free combination jumped."""
    TDCP_RESIDUAL = 8
    """Excluded by the residual test of the TDCP solution."""


@dataclass(frozen=True)
class SlipConfig:
    """Options of :func:`detect_slips`.

    Attributes:
        use_lli: flag rows whose LLI has the loss-of-lock bit.
        doppler: run the Doppler–phase test (rows without Doppler are skipped).
        doppler_k: multiplier of the noise σ for the Doppler threshold.
        phase_sigma_m: 1σ phase noise of one observation, m.
        doppler_sigma_hz: 1σ Doppler noise, Hz (used where the table has no
            ``dop_std_hz`` column or it is NaN).
        range_jerk_mps3: largest |d³ρ/dt³| expected (satellite motion plus receiver
            dynamics), m/s³, for the trapezoid error of the Doppler integration.
        doppler_min_cyc: the Doppler threshold is never below this, cycles; it must
            stay well below one cycle, or a single-cycle slip is missed whenever the
            noise makes it look smaller than it is.
        geometry_free: run the geometry-free test (satellites with two phase signals).
        gf_threshold_m, gf_max_threshold_m: the geometry-free threshold is
            ``gf_k`` times the local robust σ of the combination (1.4826 × the running
            median of |residual| over 21 intervals: the ionosphere's activity),
            clipped to [gf_threshold_m, gf_max_threshold_m]; the upper bound stays
            below one L1 wavelength (0.19 m) so a single-cycle slip is always seen.
        gf_k: multiplier of the local σ.
        max_gap_s: intervals longer than this are not tested (the arc restarts).
        clock_jump_tol_m: a clock jump is accepted when the common offset is within
            this of a whole number of light-milliseconds.
    """

    use_lli: bool = True
    doppler: bool = True
    doppler_k: float = 5.0
    phase_sigma_m: float = 0.005
    doppler_sigma_hz: float = 0.02
    range_jerk_mps3: float = 2e-4
    doppler_min_cyc: float = 0.5
    geometry_free: bool = True
    gf_threshold_m: float = 0.05
    gf_k: float = 6.0
    gf_max_threshold_m: float = 0.15
    max_gap_s: float = 120.0
    clock_jump_tol_m: float = 1000.0


@dataclass(frozen=True)
class SlipResult:
    """Slip flags of an observation table.

    Attributes:
        reasons: (N,) :class:`SlipReason` bits per row of the input table (positional,
            0 = continuous or not tested).
        tested: (N,) True where a row had a previous phase of its signal within
            ``max_gap_s`` (an interval that the tests could look at).
        clock_jumps: one row per detected receiver clock jump: ``t_gps_s`` (first epoch
            after the jump), ``code_jump_ms``, ``phase_jump_ms`` (whole ms, signed).
        config: the options used.
    """

    reasons: npt.NDArray[np.uint8]
    tested: npt.NDArray[np.bool_]
    clock_jumps: pd.DataFrame
    config: SlipConfig = field(default_factory=SlipConfig)

    @property
    def slip(self) -> npt.NDArray[np.bool_]:
        """(N,) True where any test flagged the row."""
        return self.reasons != 0

    def counts(self) -> dict[str, int]:
        """Number of flagged rows in total and per reason."""
        out = {"flagged": int(self.slip.sum()), "tested": int(self.tested.sum())}
        for r in SlipReason:
            out[str(r.name).lower()] = int(((self.reasons & r) != 0).sum())
        return out

    def table(self, obs: pd.DataFrame) -> pd.DataFrame:
        """The flagged rows of ``obs`` (``t_gps_s, sat, signal, lli``) with ``reasons``."""
        m = self.slip
        out = obs.loc[m, ["t_gps_s", "sat", "signal", "lli"]].reset_index(drop=True)
        out["reasons"] = self.reasons[m]
        return out


# --- intervals: see mavpost.gnss.obsindex ------------------------------------------


def _wavelength(obs: pd.DataFrame) -> FloatArray:
    f = obs["freq_hz"].to_numpy(dtype=np.float64)
    return np.where(f > 0, C_MPS / np.where(f > 0, f, 1.0), np.nan)


# --- receiver clock jumps ------------------------------------------------------------------


def _common_jump(values: FloatArray, ep: IntArray, n_ep: int, tol_m: float,
                 min_agree: float = 0.75) -> IntArray:
    """Whole-ms common offset per epoch (0 where none): median ≈ k·c·1ms, k ≠ 0, and at
    least ``min_agree`` of the satellites within ``tol_m`` of the median."""
    out = np.zeros(n_ep, dtype=np.int64)
    ok = np.isfinite(values)
    if not ok.any():
        return out
    v, e = values[ok], ep[ok]
    gid, med, which = group_medians(v, e)
    near = (np.abs(v - med[which]) < tol_m).astype(np.float64)
    agree = np.bincount(which, weights=near, minlength=gid.size) / np.bincount(
        which, minlength=gid.size)
    k = np.round(med / LIGHT_MS_M).astype(np.int64)
    good = (k != 0) & (np.abs(med - k * LIGHT_MS_M) < tol_m) & (agree >= min_agree)
    out[gid[good]] = k[good]
    return out


def detect_clock_jumps(obs: pd.DataFrame, config: SlipConfig | None = None) -> pd.DataFrame:
    """Receiver clock jumps of whole milliseconds in code and/or phase.

    With Doppler, the code jump is the common code-minus-Doppler offset and the phase
    jump the common phase-minus-Doppler offset of an interval; without Doppler only
    code-minus-phase is observable and its offset is taken as a code jump (phase kept
    continuous, as RINEX asks of receivers that steer their clock).

    Args:
        obs: :data:`~mavpost.log.GNSS_OBS` table.
        config: :class:`SlipConfig` (``max_gap_s``, ``clock_jump_tol_m``).
    Returns:
        DataFrame ``t_gps_s`` (first epoch after the jump), ``code_jump_ms``,
        ``phase_jump_ms`` (signed whole milliseconds; ms × c metres).
    """
    cfg = config or SlipConfig()
    require_columns(obs, GNSS_OBS, "gnss_obs")
    return _clock_jumps_of(obs, phase_intervals(obs, cfg.max_gap_s, "cp_cyc"), cfg)


def _clock_jumps_of(obs: pd.DataFrame, iv: Intervals, cfg: SlipConfig) -> pd.DataFrame:
    """:func:`detect_clock_jumps` on the phase intervals ``iv`` of ``obs``."""
    n_ep = len(iv.t_epoch)
    t_ep = iv.t_epoch
    lam = _wavelength(obs)
    pr = obs["pr_m"].to_numpy(dtype=np.float64)
    cp = obs["cp_cyc"].to_numpy(dtype=np.float64)
    dop = obs["dop_hz"].to_numpy(dtype=np.float64)
    c, p = iv.cur, iv.prev
    d_code = pr[c] - pr[p]
    d_phase = (cp[c] - cp[p]) * lam[c]
    d_dop = -0.5 * (dop[c] + dop[p]) * lam[c] * iv.dt
    tol = cfg.clock_jump_tol_m
    has_dop = np.isfinite(d_dop)
    k_code = np.zeros(n_ep, dtype=np.int64)
    k_phase = np.zeros(n_ep, dtype=np.int64)
    if has_dop.any():
        k_code = _common_jump(np.where(has_dop, d_code - d_dop, np.nan), iv.ep, n_ep, tol)
        k_phase = _common_jump(np.where(has_dop, d_phase - d_dop, np.nan), iv.ep, n_ep, tol)
    # Intervals without Doppler: code minus phase.
    no_dop_ep = np.ones(n_ep, dtype=bool)
    no_dop_ep[iv.ep[has_dop]] = False
    k_cmp = _common_jump(np.where(~has_dop, d_code - d_phase, np.nan), iv.ep, n_ep, tol)
    k_code = np.where(no_dop_ep & (k_code == 0), k_cmp, k_code)
    jump = (k_code != 0) | (k_phase != 0)
    return pd.DataFrame({
        "t_gps_s": t_ep[jump],
        "code_jump_ms": k_code[jump],
        "phase_jump_ms": k_phase[jump],
    })


def repair_clock_jumps(obs: pd.DataFrame, jumps: pd.DataFrame) -> pd.DataFrame:
    """A copy of ``obs`` with the clock jumps removed from code and phase.

    Every epoch at or after a jump gets the cumulative jump subtracted
    (``pr_m −= k·c·1ms``, ``cp_cyc −= k·c·1ms / λ``), so the series are continuous
    and aligned with the first epoch.  The jump also offsets the receiver clock, which
    positioning estimates anyway.
    """
    out = obs.copy()
    if len(jumps) == 0:
        return out
    t = obs["t_gps_s"].to_numpy(dtype=np.float64)
    tj = jumps["t_gps_s"].to_numpy(dtype=np.float64)
    pos = np.searchsorted(tj - 1e-6, t, side="right")  # number of jumps at or before t
    cum_code = np.concatenate([[0], np.cumsum(jumps["code_jump_ms"].to_numpy())])[pos]
    cum_phase = np.concatenate([[0], np.cumsum(jumps["phase_jump_ms"].to_numpy())])[pos]
    lam = _wavelength(obs)
    out["pr_m"] = obs["pr_m"].to_numpy(dtype=np.float64) - cum_code * LIGHT_MS_M
    out["cp_cyc"] = obs["cp_cyc"].to_numpy(dtype=np.float64) - cum_phase * LIGHT_MS_M / lam
    return out


# --- the slip tests ---------------------------------------------------------------------------


def _doppler_test(obs: pd.DataFrame, iv: Intervals, cfg: SlipConfig) -> npt.NDArray[np.bool_]:
    """(M,) True where an interval fails the Doppler–phase test."""
    lam = _wavelength(obs)
    cp = obs["cp_cyc"].to_numpy(dtype=np.float64)
    dop = obs["dop_hz"].to_numpy(dtype=np.float64)
    c, p = iv.cur, iv.prev
    resid = (cp[c] - cp[p] + 0.5 * (dop[c] + dop[p]) * iv.dt) * lam[c]
    resid = resid - group_median(resid, iv.ep)
    if "dop_std_hz" in obs.columns:
        sd = obs["dop_std_hz"].to_numpy(dtype=np.float64)
        sig_d = np.sqrt(0.5 * (sd[c] ** 2 + sd[p] ** 2))
        sig_d = np.where(np.isfinite(sig_d), sig_d, cfg.doppler_sigma_hz)
    else:
        sig_d = np.full(c.size, cfg.doppler_sigma_hz)
    sig = np.sqrt(2.0 * cfg.phase_sigma_m**2 + 0.5 * (lam[c] * sig_d * iv.dt) ** 2)
    thr = cfg.doppler_k * sig + cfg.range_jerk_mps3 * iv.dt**3 / 12.0
    local = _local_sigma(resid, iv)
    thr = np.maximum(np.maximum(thr, cfg.doppler_k * local), cfg.doppler_min_cyc * lam[c])
    return np.isfinite(resid) & (np.abs(resid) > thr)


def _local_sigma(resid: FloatArray, iv: Intervals, window: int = 21) -> FloatArray:
    """Robust running σ (1.4826 × median |r| over ``window`` intervals) of a residual
    series per satellite and signal, returned per interval."""
    starts, ends = segment_bounds(iv.trk)  # intervals are in track, epoch order
    out = 1.4826 * running_median(np.abs(resid), starts, ends, window)
    return np.where(np.isfinite(out), out, 0.0)


@dataclass(frozen=True)
class _GfResiduals:
    """Geometry-free residuals, one per (partner signal, interval) (P entries).

    ``ref``/``part``: rows of the reference and partner signal at the later epoch;
    ``combo``: (satellite, partner signal) code; ``ep``: later epoch; ``resid``: m;
    ``group``: (satellite, epoch) number, non-decreasing (entries are in satellite,
    epoch, signal order); ``by_combo``: the order sorting by combination, then epoch.
    """

    ref: IntArray
    part: IntArray
    combo: IntArray
    ep: IntArray
    resid: FloatArray
    group: IntArray
    by_combo: IntArray


def _gf_residuals(obs: pd.DataFrame, iv: Intervals, cfg: SlipConfig, tracks: SignalCodes
                  ) -> _GfResiduals | None:
    """Geometry-free change minus its prediction per (partner signal, interval), or
    None when no satellite has two phase signals."""
    if iv.cur.size == 0:
        return None
    lam = _wavelength(obs)
    lphi = obs["cp_cyc"].to_numpy(dtype=np.float64) * lam
    # Per (satellite, later epoch): the reference signal is the first in sort order
    # (band 1 first), the others are partners.
    sat_i, sig_i = tracks.sat[iv.cur], tracks.sig[iv.cur]
    o = sort_by(sat_i, iv.ep, sig_i)
    cur, prev, ep, sat_i, sig_i = (a[o] for a in (iv.cur, iv.prev, iv.ep, sat_i, sig_i))
    dt = iv.dt[o]
    first = np.ones(o.size, dtype=bool)
    first[1:] = (sat_i[1:] != sat_i[:-1]) | (ep[1:] != ep[:-1])
    part = ~first
    if not part.any():
        return None
    group = (np.cumsum(first) - 1)[part]
    ref_pos = np.flatnonzero(first)[group]
    r_cur, r_prev = cur[ref_pos], prev[ref_pos]
    pc, pp = cur[part], prev[part]
    dgf = (lphi[r_cur] - lphi[pc]) - (lphi[r_prev] - lphi[pp])
    dtp = dt[part]
    # Prediction: the same combination's change over the previous interval, scaled.
    combo = sat_i[part] * len(tracks.signals) + sig_i[part]
    ep = ep[part]
    order = sort_by(combo, ep)
    rate = dgf / dtp
    o_c, o_e = combo[order], ep[order]
    contiguous = (o_c[1:] == o_c[:-1]) & (o_e[1:] == o_e[:-1] + 1)
    prev_rate = np.full(pc.size, np.nan)
    prev_rate[order[1:][contiguous]] = rate[order[:-1][contiguous]]
    pred = np.where(np.isfinite(prev_rate), prev_rate * dtp, 0.0)
    resid = dgf - pred
    bad = np.abs(resid) > cfg.gf_threshold_m
    # A slip in the previous interval spoils the prediction: test against no change.
    prev_bad = np.zeros(pc.size, dtype=bool)
    prev_bad[order[1:][contiguous]] = bad[order[:-1][contiguous]]
    resid = np.where(prev_bad, dgf, resid)
    return _GfResiduals(r_cur.astype(np.int64), pc.astype(np.int64), combo, ep.astype(np.int64),
                        resid, group.astype(np.int64), order.astype(np.int64))


def _gf_test(obs: pd.DataFrame, iv: Intervals, cfg: SlipConfig, tracks: SignalCodes
             ) -> npt.NDArray[np.bool_]:
    """(N,) True on rows blamed by the geometry-free test."""
    flagged = np.zeros(len(obs), dtype=bool)
    gf = _gf_residuals(obs, iv, cfg, tracks)
    if gf is None:
        return flagged
    resid, order = gf.resid, gf.by_combo
    starts, ends = segment_bounds(gf.combo[order])
    local = running_median(np.abs(resid[order]), starts, ends, 21)
    thr = np.empty(resid.size)
    thr[order] = np.clip(cfg.gf_k * 1.4826 * local, cfg.gf_threshold_m,
                         cfg.gf_max_threshold_m)
    bad = np.abs(resid) > thr
    # Blame: per (sat, epoch), all partners jump by the same amount → reference;
    # otherwise the partners that jump; a single partner → both.
    gs, ge = segment_bounds(gf.group)
    which = np.repeat(np.arange(gs.size), ge - gs)
    n_part = (ge - gs)[which]
    n_bad = np.add.reduceat(bad.astype(np.int64), gs)[which]
    med = segment_median(resid, gs, ge)[which]
    all_same = (n_bad == n_part) & (np.abs(resid - med) <= thr)
    blame_ref = bad & ((n_part == 1) | all_same)
    blame_part = bad & ((n_part == 1) | ~all_same)
    flagged[gf.ref[blame_ref]] = True
    flagged[gf.part[blame_part]] = True
    return flagged


def detect_slips(obs: pd.DataFrame, config: SlipConfig | None = None) -> SlipResult:
    """Flag carrier-phase discontinuities (tests (i) LLI, Doppler, (ii) geometry-free).

    Args:
        obs: :data:`~mavpost.log.GNSS_OBS` table (any row order; may hold an extra
            ``dop_std_hz`` column, used for the Doppler threshold).
        config: :class:`SlipConfig`.
    Returns:
        :class:`SlipResult` with reasons per row (positions of ``obs``) and the
        receiver clock jumps found (which are not slips: see the module docstring).
    """
    cfg = config or SlipConfig()
    require_columns(obs, GNSS_OBS, "gnss_obs")
    return detect_slips_coded(obs, cfg, signal_codes(obs))


def detect_slips_coded(obs: pd.DataFrame, cfg: SlipConfig, tracks: SignalCodes) -> SlipResult:
    """:func:`detect_slips` with the satellite and signal codes of ``obs`` given
    (:func:`~mavpost.gnss.obsindex.signal_codes`)."""
    n = len(obs)
    reasons = np.zeros(n, dtype=np.uint8)
    iv = phase_intervals(obs, cfg.max_gap_s, "cp_cyc", tracks)
    tested = np.zeros(n, dtype=bool)
    tested[iv.cur] = True
    if cfg.use_lli:
        lli = obs["lli"].to_numpy().astype(np.uint8)
        reasons[tested & ((lli & LLI_LOSS_OF_LOCK) != 0)] |= np.uint8(SlipReason.LLI)
    if cfg.doppler:
        bad = _doppler_test(obs, iv, cfg)
        reasons[iv.cur[bad]] |= np.uint8(SlipReason.DOPPLER)
    if cfg.geometry_free:
        reasons[_gf_test(obs, iv, cfg, tracks)] |= np.uint8(SlipReason.GEOMETRY_FREE)
    return SlipResult(reasons=reasons, tested=tested, clock_jumps=_clock_jumps_of(obs, iv, cfg),
                      config=cfg)


def slip_summary(result: SlipResult, obs: pd.DataFrame) -> dict[str, Any]:
    """Counts for reports: flagged rows by reason, and how many of them had LLI set."""
    lli = (obs["lli"].to_numpy().astype(np.uint8) & LLI_LOSS_OF_LOCK) != 0
    out: dict[str, Any] = result.counts()
    out["flagged_with_lli"] = int((result.slip & lli).sum())
    out["clock_jumps"] = len(result.clock_jumps)
    return out
