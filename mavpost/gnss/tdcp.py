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

Both solutions are weighted least squares with the elevation model σ² = a² + b²/sin²el
and a residual test: after each solve, Baarda's w-test (|v_i| / σ_{v_i}, σ_{v_i}² the
diagonal of R − H N⁻¹ Hᵀ) — the worst observation above ``k_sigma`` is excluded while
two or more redundant observations remain (with only one, a failed test marks the
solution not ok).  TDCP exclusions are cycle slips the other tests missed
(:data:`~mavpost.gnss.slips.SlipReason.TDCP_RESIDUAL`).  Before solving, TDCP runs
:func:`~mavpost.gnss.slips.detect_slips` (LLI, Doppler, geometry-free) unless given
its result, and drops flagged intervals.

Written here rather than taken from a library: no maintained PyPI package computes
TDCP velocities on a long-form observation table with these options, and the model
must share the ephemeris, atmosphere and time conventions of the rest of mavpost.

A receiver clock step of whole milliseconds between the two epochs (seen in the
code-derived receiver clock) is ambiguous: either the sampling instant moved (use the
stepped clock for the satellite positions) or only the numbers did.  The interval is
solved both ways and the hypothesis keeping more observations (then the smaller
residuals) wins; ``clock_jump_ms`` reports the step.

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
from mavpost.geo.frames import C_ne, elevation_azimuth, elevation_azimuth_ned, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss._median import group_median
from mavpost.gnss.atmosphere import iono_scale, klobuchar_delay, saastamoinen_delay
from mavpost.gnss.ephemeris import coverage_error, satellite_states, select_ephemeris
from mavpost.gnss.obsindex import SignalCodes, epoch_index, phase_intervals, signal_codes
from mavpost.gnss.slips import (
    LIGHT_MS_M,
    SlipConfig,
    SlipReason,
    SlipResult,
    detect_slips_coded,
)
from mavpost.gnss.weights import elevation_sigma_m
from mavpost.log import GNSS_OBS, require_columns

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

DEFAULT_PHASE_SIGNALS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("G", ("1C",)),
    ("J", ("1C",)),
    ("E", ("1C", "1X", "1B")),
    ("C", ("2I", "1P", "1X", "1D")),
)
"""Phase/Doppler signal of each system in order of preference (first present is used)."""


@dataclass(frozen=True)
class VelocityConfig:
    """Options of :func:`velocity_tdcp` and :func:`velocity_doppler`.

    Attributes:
        systems: constellations to use, e.g. ``("G",)`` or ``("G", "E")``.  One receiver
            clock drift is estimated for all (inter-system biases are constant).
        signals: per system the signals in order of preference.
        elev_mask_deg: elevation mask (both epochs of a TDCP interval), degrees.
        phase_sigma_a_m, phase_sigma_b_m: elevation model of one phase, m
            (σ² = a² + b²/sin²el; a TDCP observation has σ₀² + σ₁²).
        phase_sigma_rate_mps: unmodelled change of the phase range per second
            (ionosphere, orbit, multipath), mapped with 1/sin el: adds
            (rate · Δt / sin el)² to the variance of a TDCP observation.
        doppler_sigma_a_mps, doppler_sigma_b_mps: the same for −λD, m/s.
        k_sigma: w-test threshold of the residual test.
        max_exclusions: most observations the residual test may exclude per solution.
        max_gap_s: TDCP intervals longer than this are not used.
        tropo: model the troposphere change (Saastamoinen, Niell mapping).
        iono: ``"klobuchar"`` (when ``gps_alpha``/``gps_beta`` are given) or ``"none"``.
        slips: options of the slip detection TDCP runs first; None: no detection
            (only the residual test).
        galileo: Galileo ephemeris preference (``"inav"``, ``"fnav"``, ``"any"``).
    """

    systems: tuple[str, ...] = ("G",)
    signals: tuple[tuple[str, tuple[str, ...]], ...] = DEFAULT_PHASE_SIGNALS
    elev_mask_deg: float = 10.0
    phase_sigma_a_m: float = 0.003
    phase_sigma_b_m: float = 0.003
    phase_sigma_rate_mps: float = 2e-4
    doppler_sigma_a_mps: float = 0.03
    doppler_sigma_b_mps: float = 0.03
    k_sigma: float = 4.0
    max_exclusions: int = 4
    max_gap_s: float = 60.0
    tropo: bool = True
    iono: str = "klobuchar"
    slips: SlipConfig | None = field(default_factory=SlipConfig)
    galileo: str = "inav"

    def __post_init__(self) -> None:
        bad = [s for s in self.systems if s not in dict(self.signals)]
        if not self.systems or bad:
            raise ConfigError(f"velocity systems {self.systems!r}: no signals for {bad}; "
                              f"use a subset of {[s for s, _ in self.signals]}")
        if self.iono not in ("klobuchar", "none"):
            raise ConfigError(f"velocity iono {self.iono!r}: use 'klobuchar' or 'none'")
        if self.k_sigma <= 0 or self.max_gap_s <= 0:
            raise ConfigError("velocity k_sigma and max_gap_s must be positive")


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


def _choose_signals(present: BoolArray, tr: SignalCodes, cfg: VelocityConfig) -> dict[str, str]:
    """Per system the first preferred signal present; ``present``: (satellites,
    signals) table of the pairs with observations."""
    pref = dict(cfg.signals)
    sys_u = tr.systems
    out: dict[str, str] = {}
    for s in cfg.systems:
        have = set(tr.signals[present[sys_u == s].any(axis=0)].tolist())
        for cand in pref[s]:
            if cand in have:
                out[s] = cand
                break
    return out


def _select(obs: pd.DataFrame, cfg: VelocityConfig, column: str, what: str,
            tracks: SignalCodes | None = None) -> tuple[pd.DataFrame, IntArray]:
    """Rows of the chosen signals with ``column`` finite, and their input positions.

    ``tracks``: the satellite and signal codes of ``obs`` when already known."""
    require_columns(obs, GNSS_OBS, "gnss_obs")
    tr = tracks if tracks is not None else signal_codes(obs)
    n_sat, n_sig = len(tr.sat_ids), len(tr.signals)
    finite = np.isfinite(obs[column].to_numpy(dtype=np.float64))
    present = (np.bincount(tr.key[finite], minlength=n_sat * n_sig) > 0).reshape(n_sat, n_sig)
    sigs = _choose_signals(present, tr, cfg)
    if not sigs:
        have = sorted(set(tr.systems.tolist()))
        raise DataError(f"{what}: no {column} observations of systems {cfg.systems} with "
                        f"signals {[dict(cfg.signals)[s] for s in cfg.systems]} "
                        f"(systems present: {have}); choose other systems or signals")
    wanted = np.zeros((n_sat, n_sig), dtype=bool)
    sys_u = tr.systems
    for s, g in sigs.items():
        wanted[np.ix_(sys_u == s, tr.signals == g)] = True
    pos = np.flatnonzero(wanted[tr.sat, tr.sig] & finite)
    return obs.iloc[pos].reset_index(drop=True), pos.astype(np.int64)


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


def _wls(H: FloatArray, y: FloatArray, sig: FloatArray, valid: BoolArray,
         excluded: BoolArray, k_sigma: float, max_excl: int) -> _Wls:
    """Batched weighted least squares with Baarda w-test exclusion (see module docstring).

    H (K, S, P), y (K, S), sig (K, S) 1σ, valid (K, S); ``excluded`` is updated in place.
    """
    kk, _, pp = H.shape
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
        fail = (dof >= 1) & (wstat[rows, worst] > k_sigma) & solvable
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


def _atmosphere(r_rcv: FloatArray, rs: FloatArray, t: FloatArray, freq: FloatArray,
                cfg: VelocityConfig, alpha: FloatArray | None, beta: FloatArray | None
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Elevation, slant troposphere (m) and L-band ionosphere group delay (m) per row."""
    lat, lon, h = (np.atleast_1d(a) for a in lla_from_ecef(r_rcv))
    el, az = (np.atleast_1d(a) for a in elevation_azimuth_ned(
        np.einsum("kij,kj->ki", C_ne(lat, lon).reshape(-1, 3, 3), rs - r_rcv)))
    tropo = (saastamoinen_delay(lat, h, el, t_gps_s=t) if cfg.tropo
             else np.zeros(el.size))
    iono = np.zeros(el.size)
    if alpha is not None and beta is not None:
        scale = np.where(np.isfinite(freq) & (freq > 0),
                         iono_scale(np.where(freq > 0, freq, 1.0)), 1.0)
        iono = klobuchar_delay(alpha, beta, lat, lon, el, az, t) * scale
    return el, np.asarray(tropo), np.asarray(iono)


def _klobuchar(iono: Mapping[str, Sequence[float]] | None, cfg: VelocityConfig
               ) -> tuple[FloatArray | None, FloatArray | None]:
    if cfg.iono == "none" or not iono:
        return None, None
    a, b = iono.get("gps_alpha"), iono.get("gps_beta")
    if a is None or b is None or len(a) != 4 or len(b) != 4:
        return None, None
    return np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)


def _rcv_clock(t: FloatArray, ep: IntArray, pr: FloatArray, rng: FloatArray,
               clk_sat_s: FloatArray) -> FloatArray:
    """Receiver clock offset per row from the median pseudorange residual of its epoch, s."""
    res = (pr - rng) / C_MPS + clk_sat_s
    med = group_median(res, ep)
    return np.where(np.isfinite(med), med, 0.0)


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
    alpha, beta = _klobuchar(iono, cfg)
    require_columns(obs, GNSS_OBS, "gnss_obs")
    tracks = signal_codes(obs)
    sel, pos_in = _select(obs, cfg, "cp_cyc", "TDCP", tracks)
    if eph is None or len(eph) == 0:
        raise coverage_error(eph, sel["sat"].to_numpy(), sel["t_gps_s"].to_numpy())
    if slips is None and cfg.slips is not None:
        slips = detect_slips_coded(obs, cfg.slips, tracks)
    slip_row = (slips.reasons[pos_in] if slips is not None
                else np.zeros(len(sel), dtype=np.uint8))

    t = sel["t_gps_s"].to_numpy(dtype=np.float64)
    sat = sel["sat"].to_numpy().astype("U3")
    freq = sel["freq_hz"].to_numpy(dtype=np.float64)
    lam = C_MPS / freq
    ep_row, t_ep = epoch_index(t)
    r_rcv = _interp_rows(t, r_rcv_e_m, t_pos_gps_s, "receiver position")
    if rcv_clk_s is not None:
        clk = _interp_rows(t, rcv_clk_s, t_pos_gps_s, "receiver clock").reshape(-1)
    else:
        clk = np.zeros(t.size)

    rows = select_ephemeris(eph, sat, t, galileo=cfg.galileo)
    ok_row = (rows >= 0) & np.all(np.isfinite(r_rcv), axis=1)
    r_safe = np.where(ok_row[:, None], r_rcv, 0.0)
    st = satellite_states(eph, sat, t, r_safe, clk, rows=rows)
    if rcv_clk_s is None:
        pr = sel["pr_m"].to_numpy(dtype=np.float64)
        rng = np.linalg.norm(st.r_e_m - r_safe, axis=1)
        clk = _rcv_clock(t, ep_row, np.where(ok_row, pr, np.nan), rng, st.clk_s)
        st = satellite_states(eph, sat, t, r_safe, clk, rows=rows)

    iv = phase_intervals(sel, cfg.max_gap_s, "cp_cyc", tracks.take(pos_in))
    c, p = iv.cur, iv.prev
    keep = ok_row[c] & ok_row[p] & (slip_row[c] == 0)
    c, p, dt, grp = c[keep], p[keep], iv.dt[keep], iv.ep[keep]
    if c.size == 0:
        raise coverage_error(eph, sat, t) if not ok_row.any() else DataError(
            "TDCP: no pair of consecutive epochs with phase of one satellite (check the "
            "signals, max_gap_s and the slip flags)")
    ctx = _Ctx(eph=eph, sat=sat, t=t, freq=freq, lam=lam, r=r_safe, rows=rows,
               cp=sel["cp_cyc"].to_numpy(dtype=np.float64), cfg=cfg, alpha=alpha, beta=beta)
    geo = _interval_geometry(ctx, c, p, dt, st.r_e_m[c], st.clk_s[c], clk[p])
    sol = _solve_groups(geo, grp, cfg)

    # A receiver clock step of whole ms between the two epochs of an interval may be a
    # real step of the sampling instant (the code-derived clock is then right) or a
    # step of the numbers only (the sampling instant did not move): solve the interval
    # both ways and keep the hypothesis with the smaller weighted residual sum.
    dclk = clk[c] - clk[p]
    rate = float(np.nanmedian(dclk / dt)) if dclk.size else 0.0
    k_ms = np.round((dclk - rate * dt) / 1e-3)
    near = np.abs(dclk - rate * dt - k_ms * 1e-3) < 5e-5
    cand = (k_ms != 0) & near
    code_jump = np.zeros(sol.gid.size, dtype=np.int64)
    if cand.any():
        cand_groups = np.unique(grp[cand])
        m = np.isin(grp, cand_groups)
        clk_alt = clk[c[m]] - k_ms[m] * 1e-3
        st_alt = satellite_states(eph, sat[c[m]], t[c[m]], r_safe[c[m]], clk_alt,
                                  rows=rows[c[m]])
        geo_alt = _interval_geometry(ctx, c[m], p[m], dt[m], st_alt.r_e_m, st_alt.clk_s,
                                     clk[p[m]])
        alt = _solve_groups(geo_alt, grp[m], cfg)
        where = np.searchsorted(sol.gid, alt.gid)
        better = (alt.score < sol.score[where]) & alt.good
        sol.take_from(alt, where[better], np.flatnonzero(better))
        code_jump[where] = pd.Series(k_ms[m]).groupby(grp[m]).first().reindex(
            alt.gid).to_numpy().astype(np.int64)
        # interval rows of replaced groups: use the alternative geometry in the table
        rep = np.isin(grp, alt.gid[better])
        geo.replace_rows(rep, geo_alt, np.isin(grp[m], alt.gid[better]))

    t1g = t_ep[sol.gid]
    dtg = sol.dt
    t0g = t1g - dtg
    good = sol.good
    v_e = np.where(good[:, None], sol.x[:, :3] / dtg[:, None], np.nan)
    drift = np.where(good, sol.x[:, 3] / dtg, np.nan)
    cov = sol.ninv / (dtg[:, None, None] ** 2)
    cov[~good] = np.nan
    v_n, cne = _ned(v_e, sol.r0)
    jump = _clock_jumps(sol.x[:, 3], dtg, good)
    jump = np.where(jump != 0, jump, code_jump)
    sigma0 = np.where(sol.dof > 0, np.sqrt(sol.omega / np.maximum(sol.dof, 1)), np.nan)

    gi = np.searchsorted(sol.gid, grp)
    slot = sol.slot
    used = sol.used[gi, slot]
    exc = sol.excluded[gi, slot]
    resid = pd.DataFrame({
        "t0_gps_s": t[p], "t1_gps_s": t[c], "sat": sat[c], "signal": sel["signal"].to_numpy()[c],
        "row": pos_in[c], "resid_m": np.where(geo.vis, sol.v[gi, slot], np.nan),
        "sigma": geo.sig, "el_rad": geo.el1, "used": used, "excluded": exc,
        "reasons": np.where(exc, int(SlipReason.TDCP_RESIDUAL), 0).astype(np.uint8),
    })
    return VelocityResult(
        method="tdcp", t_gps_s=0.5 * (t0g + t1g), t0_gps_s=t0g, t1_gps_s=t1g, v_e_mps=v_e,
        v_n_mps=v_n, clk_drift_mps=drift, cov_e=cov,
        n_used=sol.used.sum(axis=1).astype(np.int64),
        n_excluded=sol.excluded.sum(axis=1).astype(np.int64), sigma0=sigma0, ok=good,
        dof=sol.dof, clock_jump_ms=jump, residuals=resid, slips=slips, C_ne=cne, config=cfg)


@dataclass(frozen=True)
class _Ctx:
    """Per-row inputs shared by the TDCP steps."""

    eph: pd.DataFrame
    sat: npt.NDArray[np.str_]
    t: FloatArray
    freq: FloatArray
    lam: FloatArray
    r: FloatArray
    rows: IntArray
    cp: FloatArray
    cfg: VelocityConfig
    alpha: FloatArray | None
    beta: FloatArray | None


@dataclass
class _Geo:
    """Per-interval TDCP observation and model terms (M intervals)."""

    z: FloatArray       # λΔΦ, m
    known: FloatArray   # −|r_s0 − r0| − cΔδt_s + ΔT − ΔI, m
    sig: FloatArray     # 1σ, m
    vis: BoolArray      # above the mask at both epochs, finite
    rs1: FloatArray     # (M, 3) satellite at the later epoch
    r0: FloatArray      # (M, 3) receiver prior, earlier epoch
    r1: FloatArray      # (M, 3) receiver prior, later epoch
    dt: FloatArray
    el1: FloatArray

    def replace_rows(self, dst: BoolArray, src: _Geo, src_rows: BoolArray) -> None:
        for name in ("z", "known", "sig", "vis", "rs1", "r0", "r1", "dt", "el1"):
            getattr(self, name)[dst] = getattr(src, name)[src_rows]


def _interval_geometry(ctx: _Ctx, c: IntArray, p: IntArray, dt: FloatArray, rs1: FloatArray,
                       dts1: FloatArray, clk_p: FloatArray) -> _Geo:
    """Model terms of the intervals (p → c); the earlier end with the later ephemeris."""
    cfg = ctx.cfg
    st0 = satellite_states(ctx.eph, ctx.sat[p], ctx.t[p], ctx.r[p], clk_p, rows=ctx.rows[c])
    rs0, dts0 = st0.r_e_m, st0.clk_s
    r0, r1 = ctx.r[p], ctx.r[c]
    el0, trop0, ion0 = _atmosphere(r0, rs0, ctx.t[p], ctx.freq[p], cfg, ctx.alpha, ctx.beta)
    el1, trop1, ion1 = _atmosphere(r1, rs1, ctx.t[c], ctx.freq[c], cfg, ctx.alpha, ctx.beta)
    mask = np.deg2rad(cfg.elev_mask_deg)
    vis = (el0 >= mask) & (el1 >= mask) & np.isfinite(dts0) & np.isfinite(dts1)
    z = (ctx.cp[c] - ctx.cp[p]) * ctx.lam[c]
    known = (-np.linalg.norm(rs0 - r0, axis=1) - C_MPS * (dts1 - dts0)
             + (trop1 - trop0) - (ion1 - ion0))
    sig = np.sqrt(elevation_sigma_m(el0, cfg.phase_sigma_a_m, cfg.phase_sigma_b_m) ** 2
                  + elevation_sigma_m(el1, cfg.phase_sigma_a_m, cfg.phase_sigma_b_m) ** 2
                  + elevation_sigma_m(el1, 0.0, cfg.phase_sigma_rate_mps * dt) ** 2)
    vis &= np.isfinite(z) & np.isfinite(known)
    return _Geo(z, np.where(vis, known, 0.0), sig, vis, rs1.copy(), r0.copy(), r1.copy(),
                dt.copy(), el1)


@dataclass
class _GroupSol:
    """TDCP solutions of G intervals (groups of observations sharing an epoch pair)."""

    gid: IntArray        # (G,) later-epoch index
    x: FloatArray        # (G, 4) displacement d (m, ECEF), clock change c·Δδt (m)
    ninv: FloatArray     # (G, 4, 4)
    v: FloatArray        # (G, S) residuals
    used: BoolArray
    excluded: BoolArray
    dof: IntArray
    omega: FloatArray
    good: BoolArray
    dt: FloatArray       # (G,)
    r0: FloatArray       # (G, 3)
    slot: IntArray       # (M,) slot of each input interval within its group

    @property
    def score(self) -> FloatArray:
        """Lower is better: more observations kept by the residual test first, then the
        smaller a-posteriori variance factor."""
        n = self.used.sum(axis=1)
        s0 = self.omega / np.maximum(self.dof, 1)
        return np.where(self.good, s0 - 1e6 * n, np.inf)

    def take_from(self, other: _GroupSol, dst: IntArray, src: IntArray) -> None:
        """Replace groups ``dst`` with ``other``'s groups ``src`` (same slot layout)."""
        ns = min(self.v.shape[1], other.v.shape[1])
        for name in ("x", "ninv", "dof", "omega", "good", "dt", "r0"):
            getattr(self, name)[dst] = getattr(other, name)[src]
        for name in ("v", "used", "excluded"):
            a = getattr(self, name)
            a[dst] = 0
            a[dst, :ns] = getattr(other, name)[src, :ns]


def _solve_groups(geo: _Geo, grp: IntArray, cfg: VelocityConfig) -> _GroupSol:
    """Gauss-Newton + w-test solution of every epoch pair (see the module docstring)."""
    g, slot, n_g, n_s, gid, first = _pack(grp)
    Z = np.zeros((n_g, n_s))
    KN = np.zeros((n_g, n_s))
    SG = np.ones((n_g, n_s))
    V = np.zeros((n_g, n_s), dtype=bool)
    RS1 = np.zeros((n_g, n_s, 3))
    Z[g, slot], KN[g, slot], SG[g, slot], V[g, slot] = geo.z, geo.known, geo.sig, geo.vis
    RS1[g, slot] = geo.rs1
    R0 = geo.r0[first]
    DT = geo.dt[first]
    d = geo.r1[first] - R0  # prior displacement (0 for a static position)
    excluded = np.zeros_like(V)
    sol: _Wls | None = None
    H = np.zeros((n_g, n_s, 4))
    H[..., 3] = 1.0
    b = np.zeros(n_g)
    for _ in range(4):  # Gauss-Newton on |r_s1 − r0 − d|; 2 iterations suffice
        rng, H[..., :3] = tdcp_range_jacobian(RS1, R0 + d)
        y = Z - (rng + KN) - b[:, None]
        sol = _wls(H, np.where(V, y, 0.0), SG, V, excluded, cfg.k_sigma, cfg.max_exclusions)
        step = np.nan_to_num(sol.x[:, :3])
        d = d + step
        b = b + np.nan_to_num(sol.x[:, 3])
        if np.nanmax(np.abs(step), initial=0.0) < 1e-6:
            break
    assert sol is not None
    x = np.column_stack([d, b])
    x[~np.all(np.isfinite(sol.x), axis=1)] = np.nan
    good = np.all(np.isfinite(x), axis=1) & (sol.used.sum(axis=1) >= 4) & ~sol.failed
    return _GroupSol(gid=gid, x=x, ninv=sol.ninv, v=sol.v, used=sol.used,
                     excluded=sol.excluded, dof=sol.dof, omega=sol.omega, good=good, dt=DT,
                     r0=R0, slot=slot)


def tdcp_range_jacobian(rs1: FloatArray, r1: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Range |r_s1 − r1| of the later epoch and its Jacobian w.r.t. the displacement d.

    With r1 = r0 + d the TDCP model is λΔΦ = |r_s1 − r0 − d| + c Δδt_r + known terms,
    so ∂/∂d = −e1 (e1 the unit line of sight r1 → r_s1) and ∂/∂(c Δδt_r) = 1.

    Args:
        rs1: (G, S, 3) satellite ECEF positions at the later epoch (reception frame), m.
        r1: (G, 3) receiver ECEF position at the later epoch, m.
    Returns:
        (G, S) range, m; (G, S, 3) ∂range/∂d.
    """
    los = rs1 - r1[:, None, :]
    rng = np.linalg.norm(los, axis=2)
    return rng, -los / np.where(rng > 0, rng, 1.0)[..., None]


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
        config: :class:`VelocityConfig` (``doppler_sigma_*``, mask, residual test).
        t_pos_gps_s: (M,) times of ``r_rcv_e_m`` / ``rcv_clk_s``.
        rcv_clk_s: receiver clock offset, s, or None (estimated from pseudoranges).
    Returns:
        :class:`VelocityResult`, one row per epoch (``t0 = t1 = t``).
    Raises:
        DataError: no Doppler of the chosen signals, or no valid ephemeris.
    """
    cfg = config or VelocityConfig()
    sel, pos_in = _select(obs, cfg, "dop_hz", "Doppler velocity")
    if eph is None or len(eph) == 0:
        raise coverage_error(eph, sel["sat"].to_numpy(), sel["t_gps_s"].to_numpy())
    t = sel["t_gps_s"].to_numpy(dtype=np.float64)
    sat = sel["sat"].to_numpy().astype("U3")
    lam = C_MPS / sel["freq_hz"].to_numpy(dtype=np.float64)
    ep_row, t_ep = epoch_index(t)
    r_rcv = _interp_rows(t, r_rcv_e_m, t_pos_gps_s, "receiver position")
    clk = (np.zeros(t.size) if rcv_clk_s is None
           else _interp_rows(t, rcv_clk_s, t_pos_gps_s, "receiver clock").reshape(-1))
    rows = select_ephemeris(eph, sat, t, galileo=cfg.galileo)
    ok_row = (rows >= 0) & np.all(np.isfinite(r_rcv), axis=1)
    if not ok_row.any():
        raise coverage_error(eph, sat, t)
    r_safe = np.where(ok_row[:, None], r_rcv, 0.0)
    st = satellite_states(eph, sat, t, r_safe, clk, rows=rows)
    if rcv_clk_s is None:
        pr = sel["pr_m"].to_numpy(dtype=np.float64)
        rng = np.linalg.norm(st.r_e_m - r_safe, axis=1)
        clk = _rcv_clock(t, ep_row, np.where(ok_row, pr, np.nan), rng, st.clk_s)
        st = satellite_states(eph, sat, t, r_safe, clk, rows=rows)
    los = st.r_e_m - r_safe
    e = los / np.linalg.norm(los, axis=1)[:, None]
    el, _ = (np.atleast_1d(a) for a in elevation_azimuth(r_safe, st.r_e_m))
    y = (-lam * sel["dop_hz"].to_numpy(dtype=np.float64) - np.einsum("ij,ij->i", e, st.v_e_mps)
         + C_MPS * st.clk_drift_sps)
    vis = ok_row & (el >= np.deg2rad(cfg.elev_mask_deg)) & np.isfinite(y)
    sig = elevation_sigma_m(el, cfg.doppler_sigma_a_mps, cfg.doppler_sigma_b_mps)

    g, slot, n_g, n_s, gid, first = _pack(ep_row)
    H = np.zeros((n_g, n_s, 4))
    H[g, slot, :3] = -e
    H[g, slot, 3] = 1.0
    Y = np.zeros((n_g, n_s))
    SG = np.ones((n_g, n_s))
    V = np.zeros((n_g, n_s), dtype=bool)
    Y[g, slot], SG[g, slot], V[g, slot] = np.where(vis, y, 0.0), sig, vis
    excluded = np.zeros_like(V)
    sol = _wls(H, Y, SG, V, excluded, cfg.k_sigma, cfg.max_exclusions)
    good = np.all(np.isfinite(sol.x), axis=1) & (sol.used.sum(axis=1) >= 4) & ~sol.failed
    v_e = np.where(good[:, None], sol.x[:, :3], np.nan)
    drift = np.where(good, sol.x[:, 3], np.nan)
    cov = sol.ninv.copy()
    cov[~good] = np.nan
    v_n, cne = _ned(v_e, r_safe[first])
    dof = sol.dof
    sigma0 = np.where(dof > 0, np.sqrt(sol.omega / np.maximum(dof, 1)), np.nan)
    tg = t_ep[gid]
    resid = pd.DataFrame({
        "t0_gps_s": t, "t1_gps_s": t, "sat": sat, "signal": sel["signal"].to_numpy(),
        "row": pos_in, "resid_mps": np.where(V[g, slot], sol.v[g, slot], np.nan),
        "sigma": sig, "el_rad": el, "used": sol.used[g, slot], "excluded": excluded[g, slot],
    })
    return VelocityResult(
        method="doppler", t_gps_s=tg, t0_gps_s=tg, t1_gps_s=tg, v_e_mps=v_e, v_n_mps=v_n,
        clk_drift_mps=drift, cov_e=cov, n_used=sol.used.sum(axis=1).astype(np.int64),
        n_excluded=excluded.sum(axis=1).astype(np.int64), sigma0=sigma0, ok=good, dof=dof,
        clock_jump_ms=np.zeros(n_g, dtype=np.int64), residuals=resid, slips=None, C_ne=cne,
        config=cfg)
