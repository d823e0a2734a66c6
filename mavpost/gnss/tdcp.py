"""Receiver velocity from time-differenced carrier phases (TDCP) and from Doppler.

**TDCP** (van Graas & Soloviev; Wendel et al.; the seed paper §2.2).  Between two
consecutive epochs t₀, t₁ of one satellite the phase range changes by

    λ ΔΦ = |r_s(t₁') − r₁| − |r_s(t₀') − r₀| + c Δδt_r − c Δδt_s + ΔT − ΔI + ε,

with r_s(t') the satellite at transmission time in the ECEF frame of reception
(light time and Earth rotation: :func:`~mavpost.gnss.ephemeris.satellite_states`),
r₀ the receiver at t₀ (an approximate position or SPP: its error enters only through
the change of the line of sight, e.g. 5 m → < 1 mm/s at 30 s), r₁ = r₀ + d, Δδt_s
the satellite clock change (broadcast polynomial and relativistic term, one
ephemeris record for both epochs, so no jump at an ephemeris change), ΔT and ΔI the
changes of the modelled troposphere (Saastamoinen/Niell) and ionosphere (Klobuchar;
phase advance, hence −ΔI).  The ambiguity cancels.  Unknowns are the displacement d
(ECEF) and c Δδt_r; the equation is solved exactly (Gauss-Newton on |r_s − r₀ − d|,
so the full satellite motion and the line-of-sight change are in the model, not
only the projection of the satellite velocity).  Velocity = d / Δt, referred to the
interval's midpoint; clock drift = c Δδt_r / Δt.

**Doppler**: −λ D = e·(v_s − v_r) + c δṫ_r − c δṫ_s + ε per satellite, D positive for
approaching satellites (the :data:`~mavpost.log.GNSS_OBS` convention), e the unit
vector receiver → satellite, v_s in the ECEF frame at reception; first order in v/c.
Unknowns v_r and c δṫ_r at each epoch.

Both solutions are weighted least squares with the σ model of
:class:`~mavpost.gnss.config.GnssModelConfig` and a residual test: after each
solve, Baarda's w-test (|v_i| / σ_{v_i}, σ_{v_i}² the diagonal of R − H N⁻¹ Hᵀ) —
the worst observation above ``k_sigma`` is excluded while two or more redundant
observations remain (with only one, a failed test marks the
solution not ok).  The a-posteriori variance factor of the covariance comes from the
residuals of the intervals with a rejection tested again against the σ̂₀ of their
neighbours (Pope's τ-test, Pope 1976, NOAA TR NOS 65 NGS 1; see ``variance_window``),
not from what the a-priori test left.  TDCP exclusions are cycle slips the other tests missed
(:data:`~mavpost.gnss.slips.SlipReason.TDCP_RESIDUAL`).  Before solving, TDCP runs
:func:`~mavpost.gnss.slips.detect_slips` (LLI, Doppler, geometry-free) unless given
its result, and drops flagged intervals.

Written here rather than taken from a library: no maintained PyPI package computes
TDCP velocities on a long-form observation table with these options, and the model
must share the ephemeris, atmosphere and time conventions of the rest of mavpost.

Both run on the measurement layer: the corrected-observation table
(:mod:`~mavpost.gnss.corrected`: satellite states at transmission from the
pseudorange, so a receiver clock step of whole milliseconds moves no satellite; the
earlier epoch of an interval with the later epoch's ephemeris record) and the
per-epoch models (:mod:`~mavpost.gnss.models`: TDCP and range-rate kernels, whose
Jacobians are tested against finite differences).  The receiver clock is the table's
(SPP's, in the pipeline): the interval's true duration is Δt_tag − Δδt_r, and a step
of whole milliseconds common to all phases is absorbed in the clock term and reported
in ``clock_jump_ms``.

Everything is vectorised over satellites *and* epochs: observations are packed into
(K, S) arrays (intervals × satellite slots) and every solve is one batched numpy
operation; a full day at 30 s takes well under a second.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import ConfigError, DataError
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss._median import group_median
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import CorrectedObs, corrected_observations, tdcp_rate_sigma_m
from mavpost.gnss.models import doppler_kernel, range_kernel, tdcp_kernel
from mavpost.gnss.obsindex import observation_index, signal_codes
from mavpost.gnss.slips import (
    LIGHT_MS_M,
    SlipConfig,
    SlipReason,
    SlipResult,
    detect_slips_coded,
)
from mavpost.gnss.spp import wls_covariance
from mavpost.log import GNSS_OBS, require_columns

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


TAU_TEST_ROUNDS = 4
"""Most rounds of the TDCP residual test against the a-posteriori σ̂₀ for the variance
factor (each round re-solves only the intervals with a rejection whose threshold rose by
more than 5 %)."""


@dataclass(frozen=True)
class VelocityConfig:
    """Options of :func:`velocity_tdcp` and :func:`velocity_doppler`.

    Attributes:
        model: :class:`~mavpost.gnss.config.GnssModelConfig` (systems, signals, mask,
            atmosphere, phase and Doppler σ) — the same object SPP and the filters use.
            One receiver clock drift is estimated for all systems.
        k_sigma: w-test threshold of the residual test.
        max_exclusions: most observations the residual test may exclude per solution.
        max_gap_s: TDCP intervals longer than this are not used.
        slips: options of the slip detection TDCP runs first; None: no detection
            (only the residual test).
        variance_window: TDCP: the covariance of each interval is scaled by the
            a-posteriori variance factor σ̂₀² = Σ vᵀWv / Σ dof of the ``variance_window``
            intervals centred on it, when that exceeds 1 (never below the a-priori
            model); 0: the a-priori covariance only.  The a-priori rate term cannot know
            how disturbed the ionosphere is (polar or equatorial scintillation, storms:
            on NYA1 the dual-frequency phase shows a 30-s change of the residual
            ionosphere 4 × ESBC's) or how strong the phase multipath is; the residuals
            of the neighbouring intervals do.
    """

    model: GnssModelConfig = field(default_factory=GnssModelConfig)
    k_sigma: float = 4.0
    max_exclusions: int = 4
    max_gap_s: float = 60.0
    slips: SlipConfig | None = field(default_factory=SlipConfig)
    variance_window: int = 21

    def __post_init__(self) -> None:
        if not self.k_sigma > 0 or not self.max_gap_s > 0:
            raise ConfigError("velocity: the residual-test threshold and the longest "
                              "interval must be positive")
        if self.max_exclusions < 0:
            raise ConfigError("velocity: the number of exclusions must be zero or more")
        if self.variance_window < 0:
            raise ConfigError("velocity: the variance-factor window must be 0 (off) or a "
                              "positive number of intervals")

    @property
    def systems(self) -> tuple[str, ...]:
        """The constellations of the model."""
        return self.model.systems


@dataclass(frozen=True)
class VelocityResult:
    """Receiver velocities, one row per TDCP interval or Doppler epoch (K rows).

    Attributes:
        method: ``"tdcp"`` or ``"doppler"``.
        t_gps_s: (K,) time the velocity refers to: the interval midpoint (TDCP; the
            velocity is the mean over the interval) or the epoch (Doppler), GPS s.
        t0_gps_s, t1_gps_s: (K,) interval start and end (equal for Doppler).
        v_e_mps: (K, 3) receiver velocity v_ea_e, ECEF, m/s (NaN where not ok).
        v_n_mps: (K, 3) the same resolved in NED at the receiver position.
        clk_drift_mps: (K,) receiver clock drift c·dδt/dt, m/s.
        cov_e: (K, 4, 4) covariance of ``[v_e, clk_drift]`` from the a-priori σ, (m/s)².
        n_used: (K,) observations in the final solution.
        n_excluded: (K,) observations excluded by the residual test.
        sigma0: (K,) a-posteriori σ of unit weight sqrt(vᵀWv / dof) (NaN for dof 0).
        ok: (K,) solution exists and passed the residual test (or could not be tested,
            dof 0 — see ``dof``).
        dof: (K,) degrees of freedom n − 4.
        clock_jump_ms: (K,) TDCP: whole milliseconds of a receiver clock jump absorbed
            in the interval's clock term (0 = none); Doppler: 0.
        residuals: one row per observation (TDCP: per interval and satellite):
            ``t0_gps_s, t1_gps_s, sat, signal, row`` (position in the input table of
            the later observation), ``resid_m`` (TDCP, m) or ``resid_mps`` (Doppler),
            ``sigma``, ``el_rad``, ``used``, ``excluded``.
        C_ne: (K, 3, 3) ECEF → NED rotation at the receiver used for ``v_n_mps``.
        slips: the slip detection TDCP used (None for Doppler or when disabled).
        config: the options used.
        gain: TDCP: (K, S, 4) ∂[v_e, drift]/∂z of each interval's solution per used
            observation slot (1/s; zero where unused), for the covariance of
            quantities that share an observation (two intervals share an epoch's phase).
        row0, row1: TDCP: (K, S) corrected-table rows of the earlier and later phase of
            each slot (−1 unused).
        phase_var0_m2: TDCP: (K, S) variance of the earlier epoch's phase of each slot.
        rate_sd_m: TDCP: (K, S) the σ model's satellite-specific unmodelled-change term
            of each slot (``phase_rate_mps``), m (a slowly varying rate: taken as fully
            correlated between consecutive intervals of a satellite).
        common_gain: TDCP: (K, C, 4) the solution's response N⁻¹ Hᵀ W c / Δt to each of
            the C = 2 errors common to the interval's satellites (the residual
            ionosphere and troposphere: a share of each model's change, one scale error
            of the model, see :func:`~mavpost.gnss.spp.wls_covariance`), m/s; the
            scale error persists, so consecutive intervals share it.
        var_factor: TDCP: (K,) the a-posteriori variance factor ``cov_e`` holds
            (:func:`variance_factor`; the gains and variances above are a-priori).
        sat: TDCP: (K, S) satellite code of each used slot (−1 unused).
    """

    method: str
    t_gps_s: FloatArray
    t0_gps_s: FloatArray
    t1_gps_s: FloatArray
    v_e_mps: FloatArray
    v_n_mps: FloatArray
    clk_drift_mps: FloatArray
    cov_e: FloatArray
    n_used: IntArray
    n_excluded: IntArray
    sigma0: FloatArray
    ok: BoolArray
    dof: IntArray
    clock_jump_ms: IntArray
    residuals: pd.DataFrame
    C_ne: FloatArray
    slips: SlipResult | None = None
    config: VelocityConfig = field(default_factory=VelocityConfig)
    gain: FloatArray | None = None
    row0: IntArray | None = None
    row1: IntArray | None = None
    phase_var0_m2: FloatArray | None = None
    rate_sd_m: FloatArray | None = None
    common_gain: FloatArray | None = None
    var_factor: FloatArray | None = None
    sat: IntArray | None = None

    def __len__(self) -> int:
        return len(self.t_gps_s)

    def table(self) -> pd.DataFrame:
        """Velocities as a table: ``t_gps_s, vn_mps, ve_mps, vd_mps, clk_drift_mps``, the
        1σ NED velocity ``vn_sigma_mps, ve_sigma_mps, vd_sigma_mps``, ``n_used, ok``."""
        cov_n = np.einsum("kij,kjl,kml->kim", self.C_ne, self.cov_e[:, :3, :3], self.C_ne)
        sd = np.sqrt(np.abs(np.diagonal(cov_n, axis1=1, axis2=2)))
        return pd.DataFrame({
            "t_gps_s": self.t_gps_s, "vn_mps": self.v_n_mps[:, 0],
            "ve_mps": self.v_n_mps[:, 1], "vd_mps": self.v_n_mps[:, 2],
            "clk_drift_mps": self.clk_drift_mps, "vn_sigma_mps": sd[:, 0],
            "ve_sigma_mps": sd[:, 1], "vd_sigma_mps": sd[:, 2],
            "n_used": self.n_used, "ok": self.ok,
        })


# --- shared helpers ------------------------------------------------------------------------


def _interp_rows(t: FloatArray, values: npt.ArrayLike, t_pos: npt.ArrayLike | None,
                 name: str, tol_s: float = 1.0) -> FloatArray:
    """Values at times t from a constant (3,)/scalar or a series given at t_pos."""
    v = np.asarray(values, dtype=np.float64)
    if t_pos is None:
        if v.ndim <= 1 and v.size in (1, 3):
            return np.broadcast_to(v, (t.size, *v.shape)).astype(np.float64)
        raise DataError(f"{name}: {v.shape} values need their times (t_pos_gps_s)")
    tp = np.asarray(t_pos, dtype=np.float64).ravel()
    if v.shape[0] != tp.size:
        raise DataError(f"{name}: {v.shape[0]} values for {tp.size} times")
    v2 = v.reshape(tp.size, -1)
    ok = np.isfinite(tp) & np.all(np.isfinite(v2), axis=1)
    if not ok.any():
        return np.full((t.size, *v.shape[1:]), np.nan)
    order = np.argsort(tp[ok])
    tpo, vo = tp[ok][order], v2[ok][order]
    out = np.stack([np.interp(t, tpo, vo[:, j]) for j in range(vo.shape[1])], axis=-1)
    outside = (t < tpo[0] - tol_s) | (t > tpo[-1] + tol_s)
    out[outside] = np.nan
    return out.reshape((t.size, *v.shape[1:]))


def _pack(group: IntArray) -> tuple[IntArray, IntArray, int, int, IntArray, IntArray]:
    """Slots for rows grouped by ``group``.

    Returns (group index per row, slot per row, number of groups, slots per group,
    group values, first row of each group)."""
    gid, first, inv = np.unique(group, return_index=True, return_inverse=True)
    order = np.argsort(inv, kind="stable")
    start = np.searchsorted(inv[order], np.arange(gid.size))
    slot = np.empty(group.size, dtype=np.int64)
    slot[order] = np.arange(group.size) - start[inv[order]]
    n_slot = int(slot.max()) + 1 if slot.size else 1
    return inv.astype(np.int64), slot, gid.size, n_slot, gid.astype(np.int64), first


@dataclass
class _Wls:
    x: FloatArray        # (K, 4)
    ninv: FloatArray     # (K, 4, 4)
    v: FloatArray        # (K, S) residuals y − H x
    used: BoolArray      # (K, S)
    excluded: BoolArray  # (K, S)
    dof: IntArray        # (K,)
    omega: FloatArray    # (K,)
    failed: BoolArray    # (K,) test failed and no exclusion possible
    H: FloatArray | None = None  # (K, S, P) design matrix (set by the caller)


def _wls(H: FloatArray, y: FloatArray, sig: FloatArray, valid: BoolArray,
         excluded: BoolArray, k_sigma: float | FloatArray, max_excl: int) -> _Wls:
    """Batched weighted least squares with Baarda w-test exclusion (see module docstring).

    H (K, S, P), y (K, S), sig (K, S) 1σ, valid (K, S); ``k_sigma`` scalar or (K,);
    ``excluded`` is updated in place.
    """
    kk, _, pp = H.shape
    k_lim = np.broadcast_to(np.asarray(k_sigma, dtype=np.float64), (kk,))
    rows = np.arange(kk)
    n_excl = excluded.sum(axis=1)
    while True:
        used = valid & ~excluded
        w = np.where(used, 1.0 / np.where(used, sig, 1.0) ** 2, 0.0)
        hz = np.where(used[..., None], H, 0.0)
        yz = np.where(used, y, 0.0)
        n_mat = np.einsum("ksi,ks,ksj->kij", hz, w, hz)
        rhs = np.einsum("ksi,ks,ks->ki", hz, w, yz)
        n_obs = used.sum(axis=1)
        solvable = n_obs >= pp
        n_mat[~solvable] = np.eye(pp)
        try:
            ninv = np.linalg.inv(n_mat)
        except np.linalg.LinAlgError:
            ninv = np.linalg.pinv(n_mat)
        x = np.einsum("kij,kj->ki", ninv, rhs)
        v = np.where(valid, y - np.einsum("ksi,ki->ks", H, x), 0.0)
        qv = np.where(used, sig**2 - np.einsum("ksi,kij,ksj->ks", hz, ninv, hz), 1.0)
        wstat = np.where(used, np.abs(v) / np.sqrt(np.maximum(qv, 1e-30)), 0.0)
        dof = np.where(solvable, n_obs - pp, 0)
        worst = np.argmax(wstat, axis=1)
        fail = (dof >= 1) & (wstat[rows, worst] > k_lim) & solvable
        can = fail & (dof >= 2) & (n_excl < max_excl)
        if not can.any():
            break
        excluded[rows[can], worst[can]] = True
        n_excl = excluded.sum(axis=1)
    omega = np.einsum("ks,ks,ks->k", np.where(used, v, 0.0), w, v)
    x[~solvable] = np.nan
    v[~solvable] = np.nan  # no solution: no residuals
    omega[~solvable] = np.nan
    return _Wls(x, ninv, v, used & solvable[:, None], excluded.copy(), dof.astype(np.int64),
                omega, fail)


def _epoch_values(tab: CorrectedObs, values: npt.ArrayLike, t_pos: npt.ArrayLike | None,
                  name: str) -> FloatArray:
    """A constant or a series at t_pos, at the table's epochs."""
    return _interp_rows(tab.t_epoch_s, values, t_pos, name)


def _code_clock(tab: CorrectedObs) -> FloatArray:
    """(E,) receiver clock per epoch from the median code residual at the table's
    receiver position, s (0 where none)."""
    ok = tab.usable_pr() & np.all(np.isfinite(tab.r_rx_e_m[tab.epoch]), axis=1)
    i = np.flatnonzero(ok)
    out = np.zeros(tab.n_epochs)
    if i.size == 0:
        return out
    rho, _ = range_kernel(np.ascontiguousarray(tab.r_s_e_m[i]),
                          np.ascontiguousarray(tab.r_rx_e_m[tab.epoch[i]]))
    res = (tab.pr_m[i] - rho + tab.dts_code_m[i]) / C_MPS
    med = group_median(res, tab.epoch[i])
    clk = np.full(tab.n_epochs, np.nan)
    clk[tab.epoch[i]] = med
    return np.where(np.isfinite(clk), clk, 0.0)


def velocity_table(obs: pd.DataFrame, eph: pd.DataFrame | None, r_rcv_e_m: npt.ArrayLike,
                   cfg: VelocityConfig, *, t_pos_gps_s: npt.ArrayLike | None,
                   rcv_clk_s: npt.ArrayLike | None,
                   iono: Mapping[str, Sequence[float]] | None,
                   slip_reasons: npt.ArrayLike | None) -> CorrectedObs:
    """The corrected-observation table of ``obs`` at the given receiver (positions and
    clock interpolated to its epochs; the clock from the code when not given)."""
    require_columns(obs, GNSS_OBS, "gnss_obs")
    codes = signal_codes(obs)
    index = observation_index(obs, slip_reasons, cfg.max_gap_s, codes)
    tab = corrected_observations(obs, eph, iono, cfg.model, index=index)
    r = _epoch_values(tab, r_rcv_e_m, t_pos_gps_s, "receiver position")
    if rcv_clk_s is None:
        tab = tab.with_receiver(r, 0.0)
        return tab.with_receiver(r, _code_clock(tab))
    clk = _epoch_values(tab, rcv_clk_s, t_pos_gps_s, "receiver clock").reshape(-1)
    return tab.with_receiver(r, clk)


def _ned(v_e: FloatArray, r_e: FloatArray) -> tuple[FloatArray, FloatArray]:
    ok = np.all(np.isfinite(r_e), axis=1)
    lat, lon, _ = (np.atleast_1d(a) for a in lla_from_ecef(np.where(ok[:, None], r_e,
                                                                    [6378137.0, 0, 0])))
    cne = C_ne(lat, lon).reshape(-1, 3, 3)
    cne[~ok] = np.nan
    return np.einsum("kij,kj->ki", cne, v_e), cne


# --- TDCP -----------------------------------------------------------------------------------


def velocity_tdcp(
    obs: pd.DataFrame,
    eph: pd.DataFrame | None,
    r_rcv_e_m: npt.ArrayLike,
    config: VelocityConfig | None = None,
    *,
    t_pos_gps_s: npt.ArrayLike | None = None,
    rcv_clk_s: npt.ArrayLike | None = None,
    iono: Mapping[str, Sequence[float]] | None = None,
    slips: SlipResult | None = None,
) -> VelocityResult:
    """Receiver velocity and clock drift from carrier phases of consecutive epochs.

    Args:
        obs: :data:`~mavpost.log.GNSS_OBS` table (long form).
        eph: :data:`~mavpost.log.EPHEMERIS` broadcast ephemerides.
        r_rcv_e_m: receiver (antenna) ECEF position, m: (3,) for a static or roughly
            known receiver, or (M, 3) positions at the times ``t_pos_gps_s`` (e.g.
            ``SppResult.r_e_m``; NaN rows are skipped, linear interpolation between).
        config: :class:`VelocityConfig`.
        t_pos_gps_s: (M,) times of ``r_rcv_e_m`` (and ``rcv_clk_s``), GPS s.
        rcv_clk_s: receiver clock offset (receiver − GPS time), s: scalar or (M,) at
            ``t_pos_gps_s``; None → estimated per epoch from the pseudoranges.
        iono: broadcast ionosphere coefficients (``gps_alpha``, ``gps_beta``).
        slips: a :func:`~mavpost.gnss.slips.detect_slips` result for ``obs`` (same row
            positions); None → run it with ``config.slips``.
    Returns:
        :class:`VelocityResult` with one row per interval of consecutive epochs.
    Raises:
        DataError: no phase observations of the chosen signals, or no ephemeris valid
            for them.
    """
    cfg = config or VelocityConfig()
    require_columns(obs, GNSS_OBS, "gnss_obs")
    if slips is None and cfg.slips is not None:
        slips = detect_slips_coded(obs, cfg.slips, signal_codes(obs))
    tab = velocity_table(obs, eph, r_rcv_e_m, cfg, t_pos_gps_s=t_pos_gps_s,
                         rcv_clk_s=rcv_clk_s, iono=iono,
                         slip_reasons=None if slips is None else slips.reasons)
    return velocity_tdcp_table(tab, cfg, slips)


def velocity_tdcp_table(tab: CorrectedObs, config: VelocityConfig | None = None,
                        slips: SlipResult | None = None) -> VelocityResult:
    """TDCP velocity from a corrected-observation table with receiver columns.

    Args:
        tab: :class:`~mavpost.gnss.corrected.CorrectedObs` after
            :meth:`~mavpost.gnss.corrected.CorrectedObs.with_receiver` (its tracks
            broken at the slips, its receiver clock used for the interval durations).
        config: :class:`VelocityConfig` (its model should be the table's).
        slips: the slip result the table's tracks came from (echoed in the result).
    """
    cfg = config or VelocityConfig()
    iv = tab.iv
    if iv is None or iv.z_m.size == 0 or not np.isfinite(tab.cp_cyc).any():
        if not np.isfinite(tab.cp_cyc).any():
            raise DataError("TDCP: no carrier phases of the chosen signals "
                            f"({', '.join(f'{s}: band {b}' for s, b in tab.band.items())})")
        raise DataError("TDCP: no pair of consecutive epochs with phase of one satellite (check "
                        "the signals, the longest interval and the slip flags)")
    ep1 = tab.epoch[iv.row1]
    dt_tag = tab.t_rx_s[iv.row1] - tab.t_rx_s[iv.row0]
    keep = dt_tag <= cfg.max_gap_s
    sel = np.flatnonzero(keep)
    grp = ep1[sel]
    g, slot, n_g, n_s, gid, first = _pack(grp)
    ep0_g = tab.epoch[iv.row0[sel[first]]]
    r0 = tab.r_rx_e_m[ep0_g]
    r1 = tab.r_rx_e_m[gid]
    dclk_tab = C_MPS * (tab.rcv_clock_s[gid] - tab.rcv_clock_s[ep0_g])
    dt_true = (tab.t_epoch_s[gid] - tab.t_epoch_s[ep0_g]) - dclk_tab / C_MPS

    def grid(v: FloatArray, fill: float = 0.0) -> FloatArray:
        out = np.full((n_g, n_s, *v.shape[1:]), fill)
        out[g, slot] = v[sel]
        return out

    Z, SG = grid(iv.z_m), grid(iv.sigma_m, 1.0)
    RS0, RS1 = grid(iv.r_s0_e_m), grid(iv.r_s1_e_m)
    DDTS, DDEL = grid(iv.ddts_m), grid(iv.ddelay_m)
    V = np.zeros((n_g, n_s), dtype=bool)
    V[g, slot] = True
    ok_g = np.all(np.isfinite(r0), axis=1) & np.all(np.isfinite(r1), axis=1)
    V &= ok_g[:, None]
    r0s = np.where(ok_g[:, None], r0, 0.0)
    d0 = np.where(ok_g[:, None], r1 - r0, 0.0)  # prior displacement (0 for a static position)
    excluded = np.zeros_like(V)
    x, sol = _gauss_newton(Z, SG, RS0, RS1, DDTS, DDEL, V, r0s, d0, excluded, cfg)
    good = np.all(np.isfinite(x), axis=1) & (sol.used.sum(axis=1) >= 4) & ~sol.failed & ok_g

    # A receiver clock step of whole ms between the two epochs (in the code-derived clock)
    # may be a step of the sampling instant (the satellites from the pseudoranges are
    # right) or of the code numbers only (the sampling instant did not move: the later
    # satellites are k ms earlier than the code says).  Solve such intervals both ways
    # and keep the hypothesis with more observations, then the smaller residuals.
    alt = np.zeros(n_g, dtype=bool)
    rate = (pd.Series(dclk_tab / dt_true).rolling(11, center=True, min_periods=1).median()
            .to_numpy(dtype=np.float64))  # the local drift of the clock (it may change)
    k_ms = np.round((dclk_tab - rate * dt_true) / LIGHT_MS_M)
    cand = np.flatnonzero((k_ms != 0) & (np.abs(dclk_tab - rate * dt_true - k_ms * LIGHT_MS_M)
                                         < 15.0) & ok_g)
    if cand.size:
        rows1 = np.where(V[cand], np.where(V, grid(iv.row1.astype(np.float64), -1.0),
                                           -1.0)[cand], -1.0).astype(np.int64)
        m = rows1 >= 0
        rs1_alt = RS1[cand].copy()
        ddts_alt = DDTS[cand].copy()
        shift = np.broadcast_to(k_ms[cand][:, None], m.shape)[m] * LIGHT_MS_M
        r_alt, clk_alt = tab.satellite_states_of(rows1[m], tab.pr_m[rows1[m]] - shift)
        rs1_alt[m] = r_alt
        ddts_alt[m] = DDTS[cand][m] + C_MPS * (clk_alt - tab.clk_s[rows1[m]])
        exc_alt = np.zeros_like(V[cand])
        x_alt, sol_alt = _gauss_newton(Z[cand], SG[cand], RS0[cand], rs1_alt, ddts_alt,
                                       DDEL[cand], V[cand], r0s[cand], d0[cand], exc_alt, cfg)
        good_alt = (np.all(np.isfinite(x_alt), axis=1) & (sol_alt.used.sum(axis=1) >= 4)
                    & ~sol_alt.failed)
        better = good_alt & (_score(sol_alt, good_alt) < _score(sol, good)[cand])
        if better.any():
            c = cand[better]
            alt[c] = True
            x[c] = x_alt[better]
            good[c] = True
            for name in ("ninv", "v", "used", "excluded", "dof", "omega", "failed"):
                getattr(sol, name)[c] = getattr(sol_alt, name)[better]
            excluded[c] = exc_alt[better]
            if sol.H is not None and sol_alt.H is not None:
                sol.H[c] = sol_alt.H[better]

    # The variance factor from residuals the test has not censored: where the data show
    # larger errors than the a-priori σ (a disturbed ionosphere: σ̂₀² ≈ 2 on NYA1), the
    # 4σ a-priori test rejects rows far more often than its false-alarm rate and the
    # factor of what it leaves is biased low.  Intervals with a rejection are solved again
    # against the a-posteriori σ̂₀ of their neighbours (Pope's τ-test), repeated until the
    # test and the factor agree; their residuals give the factor.  The solutions keep the
    # a-priori test, so a slip is caught as before.
    omega_t, dof_t, good_t = sol.omega.copy(), sol.dof.copy(), good.copy()
    busy = (sol.excluded.sum(axis=1) > 0) | sol.failed
    k_used = np.full(n_g, cfg.k_sigma)
    for _ in range(TAU_TEST_ROUNDS):
        k_new = cfg.k_sigma * np.sqrt(variance_factor(omega_t, dof_t, good_t,
                                                      cfg.variance_window))
        redo = np.flatnonzero(busy & (k_new > 1.05 * k_used) & ok_g & ~alt)
        if redo.size == 0:
            break
        k_used[redo] = k_new[redo]
        _, sol_r = _gauss_newton(Z[redo], SG[redo], RS0[redo], RS1[redo], DDTS[redo],
                                 DDEL[redo], V[redo], r0s[redo], d0[redo],
                                 np.zeros_like(V[redo]), cfg, k_sigma=k_used[redo])
        omega_t[redo], dof_t[redo] = sol_r.omega, sol_r.dof
        good_t[redo] = (np.all(np.isfinite(sol_r.x), axis=1) & (sol_r.used.sum(axis=1) >= 4)
                        & ~sol_r.failed)
        busy[redo] = (sol_r.excluded.sum(axis=1) > 0) | sol_r.failed

    t1g = tab.t_epoch_s[gid]
    t0g = tab.t_epoch_s[ep0_g]
    v_e = np.where(good[:, None], x[:, :3] / dt_true[:, None], np.nan)
    drift = np.where(good, x[:, 3] / dt_true, np.nan)
    # The residual atmosphere is a share of each model (one scale error per epoch,
    # common to the satellites, as in SPP; of the ionosphere's the part
    # iono_common_share): its change over the interval is the same share of the
    # model's change, common to the rows — the sandwich covariance.
    d_iono = tab.iono_m[iv.row1] - tab.iono_m[iv.row0]
    d_tropo = tab.tropo_m[iv.row1] - tab.tropo_m[iv.row0]
    mcfg = tab.config
    used_w = np.where(sol.used, 1.0 / SG ** 2, 0.0)
    common = tuple(np.where(sol.used, grid(np.nan_to_num(frac * dd)), 0.0)
                   for frac, dd in ((np.sqrt(mcfg.iono_common_share) * mcfg.iono_frac, d_iono),
                                    (mcfg.tropo_frac, d_tropo)))
    h_last = sol.H if sol.H is not None else np.zeros((n_g, n_s, 4))
    cov = wls_covariance(sol.ninv, h_last, used_w, common) / (dt_true[:, None, None] ** 2)
    common_gain = np.stack([np.einsum("gij,gsj,gs->gi", sol.ninv, h_last, used_w * c)
                            for c in common], axis=1) / dt_true[:, None, None]
    factor = variance_factor(omega_t, dof_t, good_t & good, cfg.variance_window)
    cov *= factor[:, None, None]
    cov[~good] = np.nan
    v_n, cne = _ned(v_e, r0)
    jump = _clock_jumps(x[:, 3], dt_true, good)
    sigma0 = np.where(sol.dof > 0, np.sqrt(sol.omega / np.maximum(sol.dof, 1)), np.nan)
    used = sol.used[g, slot]
    exc = sol.excluded[g, slot]
    resid = pd.DataFrame({
        "t0_gps_s": tab.t_rx_s[iv.row0[sel]], "t1_gps_s": tab.t_rx_s[iv.row1[sel]],
        "sat": tab.sat_ids[iv.row1[sel]], "signal": tab.signal[iv.row1[sel]],
        "row": tab.row[iv.row1[sel]], "resid_m": np.where(V[g, slot], sol.v[g, slot], np.nan),
        "sigma": iv.sigma_m[sel], "el_rad": tab.el_rad[iv.row1[sel]], "used": used,
        "excluded": exc,
        "reasons": np.where(exc, int(SlipReason.TDCP_RESIDUAL), 0).astype(np.uint8),
    })
    return VelocityResult(
        method="tdcp", t_gps_s=0.5 * (t0g + t1g), t0_gps_s=t0g, t1_gps_s=t1g, v_e_mps=v_e,
        v_n_mps=v_n, clk_drift_mps=drift, cov_e=cov,
        n_used=sol.used.sum(axis=1).astype(np.int64),
        n_excluded=sol.excluded.sum(axis=1).astype(np.int64), sigma0=sigma0, ok=good,
        dof=sol.dof, clock_jump_ms=jump, residuals=resid, slips=slips, C_ne=cne, config=cfg,
        gain=None if sol.H is None else _gain(sol.H, SG, sol.used, sol.ninv, dt_true),
        row0=np.where(sol.used, grid(iv.row0.astype(np.float64), -1.0), -1.0).astype(np.int64),
        row1=np.where(sol.used, grid(iv.row1.astype(np.float64), -1.0), -1.0).astype(np.int64),
        phase_var0_m2=grid(tab.sigma_cp_m[iv.row0] ** 2),
        rate_sd_m=grid(tdcp_rate_sigma_m(tab.config, tab.el_rad[iv.row1], dt_tag)),
        common_gain=common_gain, var_factor=factor,
        sat=np.where(sol.used, grid(tab.sat[iv.row1].astype(np.float64), -1.0),
                     -1.0).astype(np.int64))


def variance_factor(omega: FloatArray, dof: IntArray, good: BoolArray, window: int
                    ) -> FloatArray:
    """(K,) max(1, σ̂₀²) per solution, σ̂₀² = Σ Ω / Σ dof pooled over the ``window``
    solutions centred on each (in order; those with dof ≥ 1 that are ``good``); 1 where
    the window holds no redundancy or ``window`` is 0."""
    if window <= 0 or omega.size == 0:
        return np.ones(omega.size)
    use = good & (dof >= 1) & np.isfinite(omega)
    om = pd.Series(np.where(use, omega, 0.0)).rolling(window, center=True, min_periods=1).sum()
    df = pd.Series(np.where(use, dof, 0).astype(np.float64)).rolling(
        window, center=True, min_periods=1).sum()
    s02 = (om / df.where(df > 0)).to_numpy(dtype=np.float64)
    return np.asarray(np.where(np.isfinite(s02), np.maximum(s02, 1.0), 1.0))


def _score(sol: _Wls, good: BoolArray) -> FloatArray:
    """Lower is better: more observations kept by the residual test first, then the
    smaller a-posteriori variance factor."""
    n = sol.used.sum(axis=1)
    s0 = sol.omega / np.maximum(sol.dof, 1)
    return np.where(good, np.nan_to_num(s0, nan=1e6) - 1e6 * n, np.inf)


def _gauss_newton(Z: FloatArray, SG: FloatArray, RS0: FloatArray, RS1: FloatArray,
                  DDTS: FloatArray, DDEL: FloatArray, V: BoolArray, r0: FloatArray,
                  d0: FloatArray, excluded: BoolArray, cfg: VelocityConfig,
                  k_sigma: FloatArray | None = None) -> tuple[FloatArray, _Wls]:
    """Gauss-Newton + w-test solution of (G, S) TDCP groups on the layer's model:
    unknowns the displacement d (r_a1 = r_a0 + d) and the clock change c Δδt_r.
    ``k_sigma``: (G,) test thresholds (None: ``cfg.k_sigma``).
    Returns (G, 4) [d, cΔδt_r] (NaN where unsolvable) and the last WLS step."""
    n_g, n_s = Z.shape
    d = d0.copy()
    b = np.zeros(n_g)
    H = np.zeros((n_g, n_s, 4))
    H[..., 3] = 1.0
    flat = (n_g * n_s, 3)
    ra0 = np.ascontiguousarray(np.repeat(r0, n_s, axis=0))
    rs0 = np.ascontiguousarray(RS0.reshape(flat))
    rs1 = np.ascontiguousarray(RS1.reshape(flat))
    sol: _Wls | None = None
    for _ in range(4):  # 2 iterations suffice
        ra1 = np.ascontiguousarray(np.repeat(r0 + d, n_s, axis=0))
        z_hat, _, g1 = tdcp_kernel(ra0, ra1, np.repeat(b, n_s), rs0, rs1, DDTS.reshape(-1),
                                   DDEL.reshape(-1))
        H[..., :3] = g1.reshape(n_g, n_s, 3)
        y = Z - z_hat.reshape(n_g, n_s)
        sol = _wls(H, np.where(V, y, 0.0), SG, V, excluded,
                   cfg.k_sigma if k_sigma is None else k_sigma, cfg.max_exclusions)
        step = np.nan_to_num(sol.x[:, :3])
        d = d + step
        b = b + np.nan_to_num(sol.x[:, 3])
        if np.nanmax(np.abs(step), initial=0.0) < 1e-6:
            break
    assert sol is not None
    x = np.column_stack([d, b])
    x[~np.all(np.isfinite(sol.x), axis=1)] = np.nan
    sol.H = H  # the design matrix of the last step (for the gains)
    return x, sol


def _gain(H: FloatArray, sig: FloatArray, used: BoolArray, ninv: FloatArray,
          dt: FloatArray) -> FloatArray:
    """(G, S, 4) ∂x̂/∂z of each interval's solution (v, drift per m of observation):
    N⁻¹ Hᵀ W / Δt, zero for unused slots (to propagate correlated observation errors)."""
    w = np.where(used, 1.0 / sig**2, 0.0)
    k = np.einsum("gij,gsj,gs->gsi", ninv, H, w)
    return np.asarray(k / dt[:, None, None])


def _clock_jumps(dclk_m: FloatArray, dt: FloatArray, good: BoolArray) -> IntArray:
    """Whole-ms receiver clock jumps in the TDCP clock terms: an interval whose clock
    change departs from the median drift of its neighbours by ≈ k·c·1ms, k ≠ 0."""
    rate = pd.Series(np.where(good, dclk_m / dt, np.nan))
    ref = rate.rolling(11, center=True, min_periods=1).median().to_numpy()
    dev = np.where(good, dclk_m - ref * dt, 0.0)
    k = np.round(dev / LIGHT_MS_M).astype(np.int64)
    close = np.abs(dev - k * LIGHT_MS_M) < 1000.0
    return np.where(close & good, k, 0).astype(np.int64)


# --- Doppler ---------------------------------------------------------------------------------


def velocity_doppler(
    obs: pd.DataFrame,
    eph: pd.DataFrame | None,
    r_rcv_e_m: npt.ArrayLike,
    config: VelocityConfig | None = None,
    *,
    t_pos_gps_s: npt.ArrayLike | None = None,
    rcv_clk_s: npt.ArrayLike | None = None,
) -> VelocityResult:
    """Receiver velocity and clock drift at each epoch from Doppler observations.

    Args:
        obs: :data:`~mavpost.log.GNSS_OBS` table (``dop_hz`` positive for approaching
            satellites).
        eph: :data:`~mavpost.log.EPHEMERIS` broadcast ephemerides.
        r_rcv_e_m: receiver ECEF position, m: (3,) or (M, 3) at ``t_pos_gps_s``.
        config: :class:`VelocityConfig` (the model's Doppler σ, mask, residual test).
        t_pos_gps_s: (M,) times of ``r_rcv_e_m`` / ``rcv_clk_s``.
        rcv_clk_s: receiver clock offset, s, or None (estimated from pseudoranges).
    Returns:
        :class:`VelocityResult`, one row per epoch (``t0 = t1 = t``).
    Raises:
        DataError: no Doppler of the chosen signals, or no valid ephemeris.
    """
    cfg = config or VelocityConfig()
    tab = velocity_table(obs, eph, r_rcv_e_m, cfg, t_pos_gps_s=t_pos_gps_s,
                         rcv_clk_s=rcv_clk_s, iono=None, slip_reasons=None)
    return velocity_doppler_table(tab, cfg)


def velocity_doppler_table(tab: CorrectedObs, config: VelocityConfig | None = None
                           ) -> VelocityResult:
    """Doppler velocity from a corrected-observation table with receiver columns."""
    cfg = config or VelocityConfig()
    i = tab.dop_idx
    if i.size == 0:
        raise DataError("Doppler velocity: no Doppler observations of the chosen signals "
                        f"({', '.join(f'{s}: band {b}' for s, b in tab.band.items())}) above "
                        "the elevation mask")
    ep = tab.epoch[i]
    r = tab.r_rx_e_m[ep]
    n = i.size
    z0, _, gv = doppler_kernel(np.ascontiguousarray(r), np.zeros((n, 3)), np.zeros(n),
                               np.ascontiguousarray(tab.r_s_e_m[i]),
                               np.ascontiguousarray(tab.v_s_e_mps[i]),
                               C_MPS * tab.clk_drift_sps[i])
    y = -tab.lam_m[i] * tab.dop_hz[i] - z0  # the model is linear in (v, drift)
    sig = tab.sigma_dop_mps[i]
    g, slot, n_g, n_s, gid, _ = _pack(ep)
    H = np.zeros((n_g, n_s, 4))
    H[g, slot, :3] = gv
    H[g, slot, 3] = 1.0
    Y = np.zeros((n_g, n_s))
    SG = np.ones((n_g, n_s))
    V = np.zeros((n_g, n_s), dtype=bool)
    vis = np.isfinite(y)
    Y[g, slot], SG[g, slot], V[g, slot] = np.where(vis, y, 0.0), sig, vis
    excluded = np.zeros_like(V)
    sol = _wls(H, Y, SG, V, excluded, cfg.k_sigma, cfg.max_exclusions)
    good = np.all(np.isfinite(sol.x), axis=1) & (sol.used.sum(axis=1) >= 4) & ~sol.failed
    v_e = np.where(good[:, None], sol.x[:, :3], np.nan)
    drift = np.where(good, sol.x[:, 3], np.nan)
    cov = sol.ninv.copy()
    cov[~good] = np.nan
    v_n, cne = _ned(v_e, tab.r_rx_e_m[gid])
    dof = sol.dof
    sigma0 = np.where(dof > 0, np.sqrt(sol.omega / np.maximum(dof, 1)), np.nan)
    tg = tab.t_epoch_s[gid]
    resid = pd.DataFrame({
        "t0_gps_s": tab.t_rx_s[i], "t1_gps_s": tab.t_rx_s[i], "sat": tab.sat_ids[i],
        "signal": tab.signal[i], "row": tab.row[i],
        "resid_mps": np.where(V[g, slot], sol.v[g, slot], np.nan), "sigma": sig,
        "el_rad": tab.el_rad[i], "used": sol.used[g, slot], "excluded": excluded[g, slot],
    })
    return VelocityResult(
        method="doppler", t_gps_s=tg, t0_gps_s=tg, t1_gps_s=tg, v_e_mps=v_e, v_n_mps=v_n,
        clk_drift_mps=drift, cov_e=cov, n_used=sol.used.sum(axis=1).astype(np.int64),
        n_excluded=excluded.sum(axis=1).astype(np.int64), sigma0=sigma0, ok=good, dof=dof,
        clock_jump_ms=np.zeros(n_g, dtype=np.int64), residuals=resid, slips=None, C_ne=cne,
        config=cfg)
