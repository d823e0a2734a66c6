"""Single-point positioning (SPP) from code pseudoranges and broadcast ephemerides.

Model of a pseudorange P of satellite s (system k) at receiver time tag t:

    P = ρ(r_s(t_tx), r) + c δt_k − c (δt_s − TGD_s) + I + T + ε

with ρ the geometric range with the Sagnac term (:func:`~mavpost.gnss.ephemeris.geometric_range`),
δt_k one receiver clock per constellation (they absorb the inter-system biases),
δt_s the broadcast satellite clock (relativistic term included), TGD the broadcast
group delay of the signal, I the Klobuchar ionosphere (GPS coefficients, scaled by
(f_L1/f)² for other frequencies and used for every system), T the Saastamoinen
troposphere.  The unknowns (r, c δt_1..K) are found by iterated weighted least
squares with weights 1/σ² from :func:`~mavpost.gnss.corrected.code_sigma_m`.

All epochs are solved together: the observations are packed into (E, S) arrays
(epochs × satellites) and every step (satellite states, atmosphere, normal equations,
solves) is one vectorised numpy operation over all epochs — no per-epoch Python loop.

Integrity (RAIM-style fault detection and exclusion): after convergence the weighted
sum of squared residuals Ω = vᵀ W v is tested against χ²(1 − α, n − 3 − K).  If the
test fails and the epoch has at least two redundant observations, the observation
with the largest normalised residual |v_i| / σ_{v_i} (Baarda's w-test, σ_{v_i}² the
diagonal of R − H N⁻¹ Hᵀ) is excluded and the epoch solved again, while redundancy
lasts.  An epoch whose test still fails is flagged ``CHI2_FAILED`` and, by default,
gets no solution (``reject_failed``): a detected but unidentified fault.

Protection level: the largest 3-D error a single fault could cause without failing
the test (Brown's slope method, missed detection p_md).  With one redundant
observation a fault on a badly observable satellite can move the solution by tens
of metres unseen; with a finite ``max_pl_m`` (an alert limit) such epochs are rejected.

No wild solutions: epochs with fewer than 3 + K observations (K = constellations
seen in that epoch), without convergence, with GDOP (or protection level, when
limited) above the limits, or failing the residual test get a NaN row and a flag.
Epochs with no redundancy at all (n = 3 + K) keep their solution, flagged
``UNCHECKED``.  Epochs with observations but no valid ephemeris are NaN rows too.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy.special import chdtri, chndtrinc

from mavpost.errors import ConfigError, DataError
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import (
    CorrectedObs,
    code_sigma_m,
    corrected_observations,
    slant_delays,
)
from mavpost.gnss.models import pseudorange_kernel
from mavpost.log import FlightLog

FloatArray = npt.NDArray[np.float64]

class SppFlag(enum.IntFlag):
    """Per-epoch quality bits of an SPP solution (0: good, checked solution)."""

    NO_SOLUTION = 1
    """No position (NaN row): see the other bits for why."""
    TOO_FEW_SATS = 2
    """Fewer than 3 + K usable observations."""
    NOT_CONVERGED = 4
    """The iterations did not converge."""
    HIGH_DOP = 8
    """GDOP above the configured limit."""
    UNCHECKED = 16
    """No redundancy left: the solution could not be tested."""
    EXCLUDED = 32
    """RAIM excluded at least one observation."""
    CHI2_FAILED = 64
    """The χ² residual test failed (after RAIM exclusions, if any, ran out)."""
    PL_HIGH = 128
    """The protection level exceeds ``max_pl_m``: a fault the test cannot see could
    move the solution further than that (typically one redundant satellite)."""


@dataclass(frozen=True)
class SppConfig:
    """Options of :func:`spp`: the measurement model and the solver's integrity options.

    Attributes:
        model: :class:`~mavpost.gnss.config.GnssModelConfig` (systems, signals, masks,
            atmosphere, σ model) — the same object the velocity and the filters use.
        raim: run fault detection and exclusion.
        raim_alpha: false-alarm probability of the χ² test (the test also sets
            ``CHI2_FAILED`` when ``raim`` is off).
        max_exclusions: most observations RAIM may exclude per epoch.
        reject_failed: epochs whose χ² test still fails get no solution (else they
            keep it, flagged ``CHI2_FAILED``).
        raim_p_md: missed-detection probability of the protection level.
        max_pl_m: epochs whose protection level exceeds this get no solution (an
            alert limit; default ∞: flag only).
        max_gdop: epochs with a larger GDOP get no solution.
        max_iter: Gauss-Newton iterations.
    """

    model: GnssModelConfig = field(default_factory=GnssModelConfig)
    raim: bool = True
    raim_alpha: float = 1e-3
    max_exclusions: int = 4
    reject_failed: bool = True
    raim_p_md: float = 1e-3
    max_pl_m: float = float("inf")
    max_gdop: float = 30.0
    max_iter: int = 15

    def __post_init__(self) -> None:
        if not 0.0 < self.raim_alpha < 0.5:
            raise ConfigError(f"RAIM false-alarm probability {self.raim_alpha}: give a value "
                              "between 0 and 0.5 (e.g. 0.001)")
        if not 0.0 < self.raim_p_md < 0.5:
            raise ConfigError(f"RAIM missed-detection probability {self.raim_p_md}: give a "
                              "value between 0 and 0.5 (e.g. 0.001)")
        if self.max_exclusions < 0 or self.max_iter < 1 or not self.max_gdop > 0:
            raise ConfigError("SPP: the number of exclusions must be ≥ 0, of iterations ≥ 1 "
                              "and the GDOP limit positive")

    @property
    def systems(self) -> tuple[str, ...]:
        """The constellations of the model."""
        return self.model.systems


@dataclass(frozen=True)
class SppResult:
    """SPP solutions, one row per epoch (E epochs, K = len(systems)).

    Attributes:
        t_gps_s: (E,) epoch time tags, GPS s.
        r_e_m: (E, 3) antenna position, ECEF, m (NaN: no solution).
        clk_s: (E, K) receiver clock offset per system (receiver − GPS time), s;
            NaN where the system had no observation in the epoch.
        systems: the K system letters of ``clk_s``.
        cov_e_m2: (E, 3, 3) position covariance, ECEF, m² (from the a-priori σ's).
        n_sat: (E,) observations used.
        gdop, pdop, hdop, vdop: (E,) dilutions of precision (unweighted geometry;
            GDOP includes every estimated clock).
        chi2: (E,) weighted sum of squared residuals Ω of the final solution.
        pl_m: (E,) 3-D protection level: the largest position error one fault could
            cause without failing the χ² test (α, p_md of the config); NaN for dof 0.
        dof: (E,) its degrees of freedom n − 3 − K.
        flags: (E,) :class:`SppFlag` bits.
        residuals: long table, one row per (epoch, satellite) with a valid ephemeris:
            ``t_gps_s, sat, signal, resid_m`` (post-fit, P − model), ``sigma_m``,
            ``el_rad, az_rad, iono_m, tropo_m``, ``used`` and ``excluded`` (by RAIM).
        n_no_ephemeris: observations dropped for want of a valid ephemeris.
        config: the configuration used (ionosphere resolved).
        sats_per_system: distinct satellites used per system over the whole log.
        table: the corrected-observation table SPP ran on (without receiver columns).
    """

    t_gps_s: FloatArray
    r_e_m: FloatArray
    clk_s: FloatArray
    systems: tuple[str, ...]
    cov_e_m2: FloatArray
    n_sat: npt.NDArray[np.int64]
    gdop: FloatArray
    pdop: FloatArray
    hdop: FloatArray
    vdop: FloatArray
    chi2: FloatArray
    pl_m: FloatArray
    dof: npt.NDArray[np.int64]
    flags: npt.NDArray[np.int64]
    residuals: pd.DataFrame
    n_no_ephemeris: int = 0
    config: SppConfig = field(default_factory=SppConfig)
    sats_per_system: Mapping[str, int] = field(default_factory=dict)
    table: CorrectedObs | None = None

    def __len__(self) -> int:
        return len(self.t_gps_s)

    @property
    def ok(self) -> npt.NDArray[np.bool_]:
        """(E,) True where a solution exists."""
        return (self.flags & SppFlag.NO_SOLUTION) == 0


# --- packing the corrected observations into (E, S) arrays -----------------------------


@dataclass
class _Batch:
    """Pseudoranges of E epochs padded to S slots (NaN / False where empty)."""

    t: FloatArray            # (E,)
    pr: FloatArray           # (E, S)
    rs: FloatArray           # (E, S, 3) satellite position at tx, ECEF at tx
    dts_m: FloatArray        # (E, S) c (δt_s − TGD)
    orbit: FloatArray        # (E, S) the σ model's orbit + clock term
    freq: FloatArray         # (E, S) carrier, Hz
    cn0: FloatArray          # (E, S)
    sysi: npt.NDArray[np.int64]  # (E, S) system index, −1 pad
    valid: npt.NDArray[np.bool_]  # (E, S)

    def take(self, idx: npt.NDArray[np.int64]) -> _Batch:
        return _Batch(self.t[idx], self.pr[idx], self.rs[idx], self.dts_m[idx], self.orbit[idx],
                      self.freq[idx], self.cn0[idx], self.sysi[idx], self.valid[idx])


def system_letters(obs: pd.DataFrame) -> npt.NDArray[np.str_]:
    """(N,) system letter of each row's satellite (vectorised, no per-row Python)."""
    return np.asarray(obs["sat"].to_numpy().astype("U1"))


def _pack(tab: CorrectedObs) -> tuple[_Batch, npt.NDArray[np.int64], npt.NDArray[np.int64],
                                      npt.NDArray[np.int64]]:
    """The (E, S) batch of the table's usable pseudoranges (every epoch gets a row).

    Returns the batch and, per packed row, its epoch, slot and table row."""
    use = np.flatnonzero(tab.usable_pr())
    ep = tab.epoch[use]
    n_ep = tab.n_epochs
    start = np.searchsorted(ep, np.arange(n_ep))
    slot = np.arange(use.size) - start[ep]
    n_slot = int(slot.max()) + 1 if slot.size else 1

    def grid(v: FloatArray, fill: float = np.nan) -> FloatArray:
        g = np.full((n_ep, n_slot), fill)
        g[ep, slot] = v[use]
        return g

    rs = np.full((n_ep, n_slot, 3), np.nan)
    rs[ep, slot] = tab.r_s_e_m[use]
    sysg = np.full((n_ep, n_slot), -1, dtype=np.int64)
    sysg[ep, slot] = tab.sys[use]
    valid = np.zeros((n_ep, n_slot), dtype=bool)
    valid[ep, slot] = True
    batch = _Batch(t=tab.t_epoch_s.copy(), pr=grid(tab.pr_m), rs=rs, dts_m=grid(tab.dts_code_m),
                   orbit=grid(tab.orbit_sigma_m, 0.0), freq=grid(tab.freq_hz),
                   cn0=grid(tab.cn0_dbhz), sysi=sysg, valid=valid)
    return batch, ep.astype(np.int64), slot.astype(np.int64), use.astype(np.int64)


# --- the batched least-squares solver ----------------------------------------------------


@dataclass
class _Sol:
    x: FloatArray        # (E, 3)
    clk_m: FloatArray    # (E, K)
    used: npt.NDArray[np.bool_]   # (E, S)
    v: FloatArray        # (E, S) residuals P − model
    sigma: FloatArray    # (E, S)
    el: FloatArray
    az: FloatArray
    iono: FloatArray
    tropo: FloatArray
    ninv: FloatArray     # (E, 3+K, 3+K) inverse normal matrix
    hmat: FloatArray     # (E, S, 3+K)
    converged: npt.NDArray[np.bool_]
    n_clk: npt.NDArray[np.int64]  # (E,) active clocks


@dataclass
class _Geom:
    el: FloatArray       # (E, S)
    az: FloatArray       # (E, S)
    iono: FloatArray     # (E, S)
    tropo: FloatArray    # (E, S)
    near: npt.NDArray[np.bool_]  # (E,) the estimate is near the Earth's surface


def _geometry(b: _Batch, x: FloatArray, model: GnssModelConfig,
              coeffs: Mapping[str, Sequence[float]], every_epoch: bool = True) -> _Geom:
    """Elevation, azimuth and atmospheric delays (the layer's) at positions x.

    ``every_epoch`` False: the delays are evaluated only at the estimates near the
    Earth's surface (the others' elevation is 90°, their delays and azimuth unused)."""
    n_s = b.pr.shape[1]
    _, _, h = (np.atleast_1d(a) for a in lla_from_ecef(x))
    near = (h > -5000.0) & (h < 1.0e5)
    if every_epoch or near.all():
        el, az, iono, tropo = slant_delays(model, coeffs, x[:, None, :],
                                           b.rs - x[:, None, :],
                                           np.repeat(b.t[:, None], n_s, 1), b.freq)
    else:
        el, az = np.full(b.pr.shape, np.pi / 2), np.full(b.pr.shape, np.nan)
        iono, tropo = np.zeros(b.pr.shape), np.zeros(b.pr.shape)
        i = np.flatnonzero(near)
        if i.size:
            el[i], az[i], iono[i], tropo[i] = slant_delays(
                model, coeffs, x[i, None, :], b.rs[i] - x[i, None, :],
                np.repeat(b.t[i, None], n_s, 1), b.freq[i])
    el = np.where(near[:, None], el, np.pi / 2)
    iono = np.where(near[:, None], iono, 0.0)
    tropo = np.where(near[:, None], tropo, 0.0)
    return _Geom(el, az, iono, tropo, np.asarray(near, dtype=bool))


@dataclass
class _Lin:
    """The linearised weighted problem at one estimate (E epochs, S slots)."""

    geo: _Geom
    used: npt.NDArray[np.bool_]  # (E, S)
    v: FloatArray                # (E, S) P − model (all slots)
    sigma: FloatArray            # (E, S)
    hmat: FloatArray             # (E, S, 3+K), zero rows where not used
    nmat: FloatArray             # (E, 3+K, 3+K), unit clock block where inactive
    rhs: FloatArray              # (E, 3+K)
    inactive: npt.NDArray[np.bool_]  # (E, K) clocks without an observation


def _linearise(b: _Batch, x: FloatArray, clk: FloatArray, onehot: FloatArray,
               excluded: npt.NDArray[np.bool_], cfg: SppConfig,
               coeffs: Mapping[str, Sequence[float]], every_epoch: bool = True) -> _Lin:
    """Residuals, σ, design matrix and normal equations at (x, clk).

    The prediction and its gradient are the layer's
    :func:`~mavpost.gnss.models.pseudorange_kernel` (one model for every estimator);
    the atmospheric delays are evaluated at the current estimate and held fixed within
    an iteration (their gradient, < 2e-3 m/m at 10°, is left out, as in RTKLIB)."""
    k = onehot.shape[-1]
    n_ep, n_s = b.pr.shape
    geo = _geometry(b, x, cfg.model, coeffs, every_epoch)
    mask_rad = np.deg2rad(cfg.model.elev_mask_deg)
    used = b.valid & ~excluded & ((geo.el >= mask_rad) | ~geo.near[:, None])
    clk_row = np.einsum("esk,ek->es", onehot, clk)
    z_hat, grad = pseudorange_kernel(
        np.ascontiguousarray(np.repeat(x, n_s, axis=0)), clk_row.reshape(-1),
        np.ascontiguousarray(np.nan_to_num(b.rs).reshape(-1, 3)),
        np.nan_to_num(b.dts_m).reshape(-1), (geo.iono + geo.tropo).reshape(-1))
    v = np.where(b.valid, b.pr - z_hat.reshape(n_ep, n_s), np.nan)
    sigma = code_sigma_m(cfg.model, geo.el, orbit_m=b.orbit, cn0_dbhz=b.cn0, iono_m=geo.iono,
                         tropo_m=geo.tropo)
    w = np.where(used, 1.0 / sigma**2, 0.0)
    hmat = np.where(used[..., None], np.concatenate([grad.reshape(n_ep, n_s, 3), onehot],
                                                    axis=-1), 0.0)
    nmat = np.einsum("esi,es,esj->eij", hmat, w, hmat)
    rhs = np.einsum("esi,es,es->ei", hmat, w, np.where(used, v, 0.0))
    inactive = np.einsum("esk,es->ek", onehot, used.astype(np.float64)) == 0
    nmat[:, 3:, 3:] += np.einsum("ek,kl->ekl", inactive.astype(np.float64), np.eye(k))
    return _Lin(geo, used, v, sigma, hmat, nmat, rhs, inactive)


def _solve(b: _Batch, x0: FloatArray, clk0: FloatArray, excluded: npt.NDArray[np.bool_],
           cfg: SppConfig, coeffs: Mapping[str, Sequence[float]], max_iter: int) -> _Sol:
    """Iterated weighted least squares for all epochs of ``b`` at once."""
    n_ep = b.pr.shape[0]
    k = len(cfg.systems)
    x = x0.copy()
    clk = clk0.copy()
    onehot = (b.sysi[..., None] == np.arange(k)).astype(np.float64)  # (E, S, K)
    converged = np.zeros(n_ep, dtype=bool)
    eye = np.eye(3 + k)
    for _ in range(max_iter):
        # only the epochs still iterating are linearised (a converged epoch's estimate
        # no longer moves; each epoch's problem is its own)
        act = np.flatnonzero(~converged)
        whole = act.size == n_ep
        lin = _linearise(b if whole else b.take(act), x[act], clk[act], onehot[act],
                         excluded[act], cfg, coeffs, every_epoch=False)
        dx = np.linalg.solve(lin.nmat + 1e-9 * eye, lin.rhs[..., None])[..., 0]
        bad = ~np.all(np.isfinite(dx), axis=1)
        dx = np.where(bad[:, None], 0.0, dx)
        step = np.where(bad, np.inf, np.linalg.norm(dx[:, :3], axis=-1))
        x[act] += dx[:, :3]
        clk[act] += dx[:, 3:]
        converged[act] = (step < 1e-4) & lin.geo.near
        if converged.all():
            break
    # Residuals, weights and geometry at the final estimate.
    lin = _linearise(b, x, clk, onehot, excluded, cfg, coeffs)
    g = lin.geo
    ninv = np.asarray(np.linalg.inv(lin.nmat + 1e-9 * eye), dtype=np.float64)
    clk = np.where(lin.inactive, np.nan, clk)
    ok = converged & g.near & np.all(np.isfinite(x), axis=1)
    return _Sol(x, clk, lin.used, lin.v, lin.sigma, g.el, g.az, g.iono, g.tropo, ninv,
                lin.hmat, ok, (~lin.inactive).sum(axis=1).astype(np.int64))


def solution_cov_m2(sol: _Sol, model: GnssModelConfig) -> FloatArray:
    """(E, 3+K, 3+K) covariance of the weighted least-squares estimate when the residual
    atmosphere is one error of each epoch's model, common to its satellites.

    The weights stay 1/σ² (σ the row's code σ, whose square is the diagonal of R), but
    R = diag(σ² − a² − b²) + a aᵀ + b bᵀ with a = √s · ``iono_frac`` · I
    (s = ``iono_common_share``) and b = ``tropo_frac`` · T of each used row: the
    common part of the broadcast ionosphere model's error is its vertical-TEC error, a
    scale error of the whole model over the few-hundred-kilometre patch the pierce
    points of one epoch span (the rest, (1 − s) of the variance, stays each row's own),
    and the standard atmosphere's error is its zenith delay error mapped to each
    elevation.  The
    estimate's covariance is then the sandwich N⁻¹ Hᵀ W R W H N⁻¹: the common part that
    the receiver clock absorbs drops out, the part that maps into the height stays.
    """
    w = np.where(sol.used, 1.0 / sol.sigma ** 2, 0.0)
    a = np.where(sol.used, np.sqrt(model.iono_common_share) * model.iono_frac
                 * np.nan_to_num(sol.iono), 0.0)
    b = np.where(sol.used, model.tropo_frac * np.nan_to_num(sol.tropo), 0.0)
    return wls_covariance(sol.ninv, sol.hmat, w, (a, b))


def wls_covariance(ninv: FloatArray, h: FloatArray, w: FloatArray,
                   common: Sequence[FloatArray]) -> FloatArray:
    """(E, P, P) covariance of weighted least squares x̂ = N⁻¹ Hᵀ W z whose weights
    W = diag(w) = diag(1/σ²) ignore errors common to the rows of an epoch.

    The true R = diag(σ² − Σ_c c²) + Σ_c c cᵀ for the common error vectors ``common``
    (each (E, S), m; the rows' σ² hold them in full), so
    cov = N⁻¹ Hᵀ W R W H N⁻¹ = N⁻¹ (N − Hᵀ W diag(Σ c²) W H) N⁻¹ + Σ_c g_c g_cᵀ with
    g_c = N⁻¹ Hᵀ W c.  ``ninv`` (E, P, P) = N⁻¹, ``h`` (E, S, P), ``w`` (E, S)."""
    c2 = sum((c * c for c in common), np.zeros_like(w))
    nmat = np.einsum("esi,es,esj->eij", h, w, h)
    own = np.einsum("esi,es,esj->eij", h, w * w * c2, h)
    cov = np.einsum("eij,ejk,ekl->eil", ninv, nmat - own, ninv)
    for c in common:
        g = np.einsum("eij,esj,es->ei", ninv, h, w * c)
        cov = cov + g[:, :, None] * g[:, None, :]
    return np.asarray(cov)


def chi2_threshold(dof: npt.ArrayLike, alpha: float) -> FloatArray:
    """χ²(1 − α, dof): the value a χ² variable with ``dof`` degrees exceeds with prob. α."""
    return np.asarray(chdtri(np.asarray(dof, dtype=np.float64), alpha))


def _chi2_stats(s: _Sol) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    w = np.where(s.used, 1.0 / s.sigma**2, 0.0)
    omega = np.sum(w * np.where(s.used, s.v, 0.0) ** 2, axis=1)
    dof = s.used.sum(axis=1) - 3 - s.n_clk
    return omega, dof.astype(np.int64)


def _worst(s: _Sol) -> npt.NDArray[np.int64]:
    """Slot of the largest normalised residual |v_i| / σ_vi in each epoch."""
    hq = np.einsum("esi,eij,esj->es", s.hmat, s.ninv, s.hmat)
    qv = s.sigma**2 - hq
    with np.errstate(invalid="ignore", divide="ignore"):
        wt = np.abs(s.v) / np.sqrt(np.where(qv > 1e-6 * s.sigma**2, qv, np.nan))
    wt = np.where(s.used & np.isfinite(wt), wt, -np.inf)
    return np.argmax(wt, axis=1).astype(np.int64)


def _protection_level(s: _Sol, dof: npt.NDArray[np.int64], alpha: float,
                      p_md: float) -> FloatArray:
    """Largest 3-D position error a single undetected fault can cause, m (NaN: dof 0).

    A bias b on observation i moves the position by |K_pos e_i| b and raises the test
    statistic by b² q_vi / σ_i⁴, so its slope is |N⁻¹_pos h_i| / √q_vi (q_vi the
    residual variance).  PL = max_i slope_i · √λ, with λ the non-centrality at which the
    χ² test (false alarm α) misses the fault with probability p_md.
    """
    hq = np.einsum("esi,eij,esj->es", s.hmat, s.ninv, s.hmat)
    qv = s.sigma**2 - hq
    k = np.linalg.norm(np.einsum("eij,esj->esi", s.ninv[:, :3, :], s.hmat), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = k / np.sqrt(np.where(qv > 1e-9 * s.sigma**2, qv, 0.0))
    slope = np.where(s.used, slope, 0.0)
    lam = _noncentrality(int(max(dof.max(initial=1), 1)), alpha, p_md)
    pl = slope.max(axis=1) * np.sqrt(lam[np.clip(dof, 1, None) - 1])
    return np.where(dof >= 1, pl, np.nan)


_LAMBDA_CACHE: dict[tuple[int, float, float], FloatArray] = {}


def _noncentrality(max_dof: int, alpha: float, p_md: float) -> FloatArray:
    """(max_dof,) λ with P(χ'²(dof, λ) < χ²_{1−α}(dof)) = p_md, for dof = 1..max_dof."""
    key = (max_dof, alpha, p_md)
    if key not in _LAMBDA_CACHE:
        dof = np.arange(1, max_dof + 1, dtype=np.float64)
        _LAMBDA_CACHE[key] = np.asarray(chndtrinc(chi2_threshold(dof, alpha), dof, p_md))
    return _LAMBDA_CACHE[key]


def _merge(dst: _Sol, src: _Sol, idx: npt.NDArray[np.int64]) -> None:
    for name in ("x", "clk_m", "used", "v", "sigma", "el", "az", "iono", "tropo", "ninv",
                 "hmat", "converged", "n_clk"):
        getattr(dst, name)[idx] = getattr(src, name)


# --- public entry points -----------------------------------------------------------------


def spp(
    obs: pd.DataFrame,
    eph: pd.DataFrame | None,
    iono: Mapping[str, Sequence[float]] | None = None,
    config: SppConfig | None = None,
    *,
    r0_e_m: npt.ArrayLike | None = None,
    source: str = "",
    table: CorrectedObs | None = None,
) -> SppResult:
    """Single-point positions of every epoch of ``obs``.

    Args:
        obs: :data:`~mavpost.log.GNSS_OBS` observations (long form).
        eph: :data:`~mavpost.log.EPHEMERIS` broadcast ephemerides.
        iono: broadcast ionosphere coefficients (``gps_alpha``, ``gps_beta``).
        config: :class:`SppConfig` (defaults: GPS L1 C/A, mask 10°).
        r0_e_m: (3,) optional a-priori ECEF position (e.g. the RINEX header); the
            iterations start from the Earth's centre otherwise, then once more from
            the median of the epochs that converged.
        source: file name(s) for error messages.
        table: the :class:`~mavpost.gnss.corrected.CorrectedObs` of ``obs`` when
            already built (with the same model configuration).
    Returns:
        :class:`SppResult`; epochs are those of the observation index.
    Raises:
        DataError: no observation of the chosen systems/signals, no ephemeris valid
            for any observation (e.g. a navigation file of another day).
        ConfigError: ``iono="klobuchar"`` without the broadcast coefficients.
    """
    cfg = config or SppConfig()
    model, _ = cfg.model.resolve_iono(iono)
    cfg = replace(cfg, model=model)
    tab = table if table is not None else corrected_observations(obs, eph, iono, model,
                                                                 source=source)
    coeffs = tab.coeffs
    batch, ep, slot, kept = _pack(tab)
    if kept.size == 0:
        raise DataError(f"SPP: no pseudorange of the chosen signals with a valid ephemeris in "
                        f"{source or 'the observations'}")
    n_ep = len(batch.t)
    k = len(cfg.systems)
    x0 = np.zeros((n_ep, 3))
    if r0_e_m is not None:
        x0[:] = np.asarray(r0_e_m, dtype=np.float64).reshape(3)
    excluded = np.zeros_like(batch.valid)
    sol = _solve(batch, x0, np.zeros((n_ep, k)), excluded, cfg, coeffs, cfg.max_iter)
    if r0_e_m is None:
        # From the Earth's centre, an epoch with few satellites in weak geometry can
        # converge to a wrong root; start again from where the converged epochs agree.
        good = sol.converged & np.all(np.isfinite(sol.x), axis=1)
        if good.any():
            x0[:] = np.median(sol.x[good], axis=0)
            sol = _solve(batch, x0, np.zeros((n_ep, k)), excluded, cfg, coeffs, cfg.max_iter)

    flags = np.zeros(n_ep, dtype=np.int64)
    if cfg.raim:
        for _ in range(cfg.max_exclusions):
            omega, dof = _chi2_stats(sol)
            fail = (dof >= 1) & (omega > chi2_threshold(np.maximum(dof, 1), cfg.raim_alpha))
            can = fail & (dof >= 2) & sol.converged
            if not can.any():
                break
            idx = np.flatnonzero(can)
            worst = _worst(sol)[idx]
            excluded[idx, worst] = True
            flags[idx] |= SppFlag.EXCLUDED
            sub = _solve(batch.take(idx), sol.x[idx], np.nan_to_num(sol.clk_m[idx]),
                         excluded[idx], cfg, coeffs, 6)
            _merge(sol, sub, idx)

    omega, dof = _chi2_stats(sol)
    n_used = sol.used.sum(axis=1).astype(np.int64)
    fail = (dof >= 1) & ~(omega <= chi2_threshold(np.maximum(dof, 1), cfg.raim_alpha))
    flags[fail] |= SppFlag.CHI2_FAILED
    flags[dof == 0] |= SppFlag.UNCHECKED
    pl = _protection_level(sol, dof, cfg.raim_alpha, cfg.raim_p_md)
    pl_high = pl > cfg.max_pl_m
    flags[pl_high] |= SppFlag.PL_HIGH

    # DOPs from the unweighted line-of-sight geometry (without the Sagnac part of the
    # design matrix), position block rotated into NED.
    g = sol.hmat.copy()
    los = np.nan_to_num(batch.rs) - np.nan_to_num(sol.x)[:, None, :]
    g[..., :3] = -los / np.maximum(np.linalg.norm(los, axis=-1), 1.0)[..., None]
    g = np.where(sol.used[..., None], g, 0.0)
    gtg = np.einsum("esi,esj->eij", g, g)
    inactive = np.isnan(sol.clk_m)
    gtg[:, 3:, 3:] += np.einsum("ek,kl->ekl", inactive.astype(np.float64), np.eye(k))
    few = n_used < 3 + sol.n_clk
    gtg[few] = np.eye(3 + k)
    q = np.linalg.inv(gtg + 1e-12 * np.eye(3 + k))
    lat, lon, _ = (np.atleast_1d(a) for a in lla_from_ecef(np.where(
        np.isfinite(sol.x), sol.x, 0.0)))
    cne = C_ne(lat, lon)
    q_n = np.einsum("eij,ejk,elk->eil", cne, q[:, :3, :3], cne)
    clk_var = np.where(inactive, 0.0, np.diagonal(q[:, 3:, 3:], axis1=1, axis2=2))
    pdop = np.sqrt(np.trace(q[:, :3, :3], axis1=1, axis2=2))
    gdop = np.sqrt(pdop**2 + clk_var.sum(axis=1))
    hdop = np.sqrt(q_n[:, 0, 0] + q_n[:, 1, 1])
    vdop = np.sqrt(np.abs(q_n[:, 2, 2]))

    flags[few] |= SppFlag.TOO_FEW_SATS | SppFlag.NO_SOLUTION
    flags[~sol.converged & ~few] |= SppFlag.NOT_CONVERGED | SppFlag.NO_SOLUTION
    high = (gdop > cfg.max_gdop) & ~few
    flags[high] |= SppFlag.HIGH_DOP | SppFlag.NO_SOLUTION
    if cfg.reject_failed:
        flags[fail] |= SppFlag.NO_SOLUTION
    flags[pl_high] |= SppFlag.NO_SOLUTION
    none = (flags & SppFlag.NO_SOLUTION) != 0

    r = np.where(none[:, None], np.nan, sol.x)
    clk_s = np.where(none[:, None], np.nan, sol.clk_m / C_MPS)
    cov = np.where(none[:, None, None], np.nan, solution_cov_m2(sol, cfg.model)[:, :3, :3])
    for a in (gdop, pdop, hdop, vdop):
        a[few] = np.nan

    used_rows = np.zeros(len(tab), dtype=bool)
    used_rows[kept] = sol.used[ep, slot] & ~none[ep]
    resid = pd.DataFrame({
        "t_gps_s": tab.t_rx_s[kept],
        "sat": tab.sat_ids[kept],
        "signal": tab.signal[kept],
        "resid_m": np.where(none[ep], np.nan, sol.v[ep, slot]),
        "sigma_m": sol.sigma[ep, slot],
        "el_rad": sol.el[ep, slot],
        "az_rad": sol.az[ep, slot],
        "iono_m": sol.iono[ep, slot],
        "tropo_m": sol.tropo[ep, slot],
        "used": sol.used[ep, slot] & ~none[ep],
        "excluded": excluded[ep, slot],
    })
    return SppResult(
        t_gps_s=batch.t, r_e_m=r, clk_s=clk_s, systems=tuple(cfg.systems), cov_e_m2=cov,
        n_sat=np.where(none, 0, n_used), gdop=gdop, pdop=pdop, hdop=hdop, vdop=vdop,
        chi2=omega, pl_m=pl, dof=dof, flags=flags, residuals=resid,
        n_no_ephemeris=tab.n_no_ephemeris, config=cfg,
        sats_per_system=tab.satellites_per_system(used_rows), table=tab)


def spp_log(log: FlightLog, config: SppConfig | None = None,
            table: CorrectedObs | None = None) -> SppResult:
    """:func:`spp` on a :class:`~mavpost.log.FlightLog` (observations + ephemerides).

    Raises:
        DataError: the log has no GNSS observations or no ephemerides (what to give).
    """
    src = ", ".join(log.meta.sources)
    if log.gnss_obs is None or len(log.gnss_obs) == 0:
        raise DataError(f"SPP needs GNSS observations, but {src or 'the log'} holds none: "
                        "give a RINEX observation file (or a raw receiver log)")
    r0 = log.meta.approx_r_e_m
    if r0 is not None and not (6.0e6 < float(np.linalg.norm(r0)) < 6.5e6):
        r0 = None
    return spp(log.gnss_obs, log.ephemeris, log.iono, config, r0_e_m=r0, source=src, table=table)
