"""The factor graph (gtsam) and its Levenberg-Marquardt solver driven from Python.

Variables per GNSS epoch k: pose X_k (C_wb, p_wb_w: gtsam Pose3), velocity V_k (v_eb_w),
IMU bias B_k (gtsam ConstantBias: accelerometer, gyro), receiver clock K_k (bias m, drift
m/s); per satellite and block j a range bias S_j (m); for the flight the IMU's scale
factors and misalignments m (:data:`M_KEY`).

Factors:

* ``ImuFactor`` between consecutive epochs from the IMU samples preintegrated over the
  interval (gtsam NED parameters, Earth rate in w as Coriolis — exact in an Earth-fixed
  frame; gravity per interval from the WGS84 field at the seed position, rotated into
  w, so the direction change of gravity away from the origin is modelled; the specific
  force compensated for the rotation within each sample, :func:`rotation_compensated_force`);
* the bias process between consecutive epochs (:class:`BiasWalk`: random walk of the
  datasheet's in-run instability and temperature drift, plus the change of the scale
  factor and misalignment error with the rates; linear, whitened here);
* priors: pose, velocity and bias at the first epoch from the initial alignment, clock
  at the first epoch, range biases, scale factors and misalignments (datasheet);
* the two-state clock process between consecutive epochs (linear, whitened here);
* pseudorange and TDCP factors (:mod:`.measurements`), vectorised per epoch, each
  measurement with its own robust weight (iteratively reweighted: Huber or Cauchy on
  the residual in σ, rejected beyond ``reject_k``).

Why the solver loop is in Python: gtsam's optimisers calling Python ``CustomFactor``
callbacks copy the whole ``Values`` per call (quadratic in the flight length).  Here
every GNSS factor is linearised in one numpy pass over all measurements, the gtsam
factors (IMU, priors) by gtsam itself, and the damped linear system is solved by gtsam's
sparse multifrontal elimination in the graph's epoch order (Cholesky, and QR where
Cholesky finds the system indeterminate).  Factors with more than three keys are handed
to gtsam through a ``CustomFactor`` whose callback returns the precomputed rows (one
call per factor).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, cast

import gtsam
import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import DataError
from mavpost.fusion.smoother.config import NoiseFigures, SmootherConfig, clock_process
from mavpost.fusion.smoother.measurements import (
    GnssRows,
    LocalFrame,
    pseudorange_model,
    tdcp_model,
)
from mavpost.fusion.smoother.seed import Seed, seed_biases
from mavpost.geo.wgs84 import gravity_e, omega_ie_e
from mavpost.log import IMU_ACC, IMU_GYRO

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def X(k: int) -> int:
    """Key of the pose at epoch k."""
    return int(gtsam.symbol("x", k))


def V(k: int) -> int:
    """Key of the velocity at epoch k."""
    return int(gtsam.symbol("v", k))


def B(k: int) -> int:
    """Key of the IMU bias at epoch k."""
    return int(gtsam.symbol("b", k))


def K(k: int) -> int:
    """Key of the receiver clock (bias, drift) at epoch k."""
    return int(gtsam.symbol("k", k))


def S(j: int) -> int:
    """Key of range bias j."""
    return int(gtsam.symbol("s", j))


M_KEY = int(gtsam.symbol("m", 0))
"""Key of the IMU scale-factor and misalignment errors: (18,) the rows of E_a then E_g
(3 × 3 each, δf = E_a f, δω = E_g ω; diagonal: scale factor, off-diagonal:
misalignment)."""
M_DIM = 18

A_KEY = int(gtsam.symbol("a", 0))
"""Key of the residual-ionosphere scale α common to all satellites (1,): the error of
the broadcast model as a fraction of its slant delay (with range biases only)."""


# --- IMU preintegration ---------------------------------------------------------------


def imu_params(noise: NoiseFigures, gravity_w: FloatArray, omega_ie_w: FloatArray,
               integration_sigma_m: float = 1e-6) -> gtsam.PreintegrationParams:
    """Preintegration parameters: gravity vector and Earth rate in w, datasheet noise.

    ``integration_sigma_m`` stands for the discretisation error of the preintegration
    (m/√s), which ideal data show to be far below every sensor error (see the tests).
    The bias random walk is a separate factor (:meth:`Problem.bias_residual`).
    """
    p = gtsam.PreintegrationParams(np.asarray(gravity_w, dtype=np.float64))
    eye = np.eye(3)
    p.setGyroscopeCovariance(noise.gyro_psd * eye)
    p.setAccelerometerCovariance(noise.acc_psd * eye)
    p.setIntegrationCovariance(integration_sigma_m**2 * eye)
    p.setOmegaCoriolis(np.asarray(omega_ie_w, dtype=np.float64))
    return p


@dataclass(frozen=True, eq=False)
class ImuSegments:
    """IMU samples cut at the epochs: sub-interval rates and lengths per epoch interval.

    Attributes:
        interval: (M,) index k of the epoch interval (k−1, k] of each piece (k ≥ 1).
        omega_ib_b, f_ib_b: (M, 3) mean rates; dt_s: (M,) lengths.
    """

    interval: IntArray
    omega_ib_b: FloatArray
    f_ib_b: FloatArray
    dt_s: FloatArray


def imu_segments(imu: pd.DataFrame, t_epoch: FloatArray, tol_s: float = 1e-6) -> ImuSegments:
    """Cut the IMU samples (mean rates over intervals ending at t) at the epoch times."""
    t = imu["t_gps_s"].to_numpy(dtype=np.float64)
    w = imu[IMU_GYRO].to_numpy(dtype=np.float64)
    f = imu[IMU_ACC].to_numpy(dtype=np.float64)
    grid = np.union1d(t[(t > t_epoch[0] + tol_s) & (t < t_epoch[-1] - tol_s)], t_epoch)
    # merge boundaries closer than tol
    grid = grid[np.concatenate([[True], np.diff(grid) > tol_s])]
    a, b = grid[:-1], grid[1:]
    j = np.searchsorted(t, b - tol_s)
    if np.any(j >= t.size) or np.any((j == 0) & (a < t[0] - tol_s)):
        raise DataError("the IMU log does not cover the GNSS epochs to be smoothed")
    j = np.minimum(j, t.size - 1)
    k = np.searchsorted(t_epoch, b - tol_s)
    return ImuSegments(k.astype(np.int64), w[j], f[j], b - a)


def rotation_compensated_force(seg: ImuSegments, bias: FloatArray) -> FloatArray:
    """(M, 3) specific force of each piece with the rotation of the body during the piece.

    gtsam's preintegration steps the velocity with the attitude at the start of each
    piece (ΔV += ΔR_k f Δt), while a sample is the mean of a specific force turning with
    the body at the (bias-corrected) rate ω over Δt: ∫ Exp(ωτ) f dτ = (f + ½ Δt ω×f) Δt
    to first order.  Left out, the difference is a velocity drift of ½ Δt ω×f — in a 60°
    turn (ψ̇ = 0.5 rad/s, 2 g) 0.04 m/s² along the body x axis at 100 Hz, an along-track
    accelerometer bias of 4 mg.  Returned: f + ½ Δt (ω − b_g)×(f − b_a), with the biases
    ``bias`` ((E−1, 6) accelerometer, gyro, per epoch interval) at which the
    preintegration is linearised (gtsam subtracts b_a again).
    """
    b = bias[seg.interval - 1]
    w = seg.omega_ib_b - b[:, 3:]
    f = seg.f_ib_b - b[:, :3]
    return np.asarray(seg.f_ib_b + 0.5 * seg.dt_s[:, None] * np.cross(w, f))


def preintegrate(seg: ImuSegments, n_epoch: int,
                 params: Sequence[gtsam.PreintegrationParams],
                 biases: Sequence[gtsam.imuBias.ConstantBias]
                 ) -> list[gtsam.PreintegratedImuMeasurements]:
    """One preintegration per epoch interval k = 1..E−1 (index k−1 in the list), the
    specific force compensated for the rotation within each piece
    (:func:`rotation_compensated_force`)."""
    out = []
    starts = np.searchsorted(seg.interval, np.arange(1, n_epoch + 1))
    b = (np.stack([bb.vector() for bb in biases[:n_epoch - 1]]) if n_epoch > 1
         else np.zeros((0, 6)))
    f_c = rotation_compensated_force(seg, b) if len(seg.dt_s) else seg.f_ib_b
    for k in range(1, n_epoch):
        pim = gtsam.PreintegratedImuMeasurements(params[k - 1], biases[k - 1])
        for i in range(starts[k - 1], starts[k]):
            pim.integrateMeasurement(f_c[i], seg.omega_ib_b[i], float(seg.dt_s[i]))
        out.append(pim)
    return out


# --- robust weights -------------------------------------------------------------------


def robust_weights(r_sigma: FloatArray, kernel: str, k: float, reject_k: float
                   ) -> tuple[FloatArray, FloatArray]:
    """IRLS weights and robust cost of residuals in σ units.

    Huber: ρ = r²/2 (|r| ≤ k), k|r| − k²/2 beyond; Cauchy: ρ = k²/2 ln(1 + r²/k²);
    ``"none"``: r²/2.  Residuals beyond ``reject_k`` get weight 0 and the constant
    cost of ``reject_k``.  Returns (weights, cost per residual).
    """
    a = np.abs(r_sigma)
    if kernel == "huber":
        w = np.where(a <= k, 1.0, k / np.maximum(a, 1e-300))
        rho = np.where(a <= k, 0.5 * a * a, k * a - 0.5 * k * k)
        rho_rej = k * reject_k - 0.5 * k * k
    elif kernel == "cauchy":
        w = 1.0 / (1.0 + (a / k) ** 2)
        rho = 0.5 * k * k * np.log1p((a / k) ** 2)
        rho_rej = 0.5 * k * k * math.log1p((reject_k / k) ** 2)
    else:
        w = np.ones_like(a)
        rho = 0.5 * a * a
        rho_rej = 0.5 * reject_k * reject_k
    rej = a > reject_k
    return np.where(rej, 0.0, w), np.where(rej, rho_rej, rho)


# --- Python-driven Levenberg-Marquardt -------------------------------------------------


_UNIT: dict[int, gtsam.noiseModel.Unit] = {}


def _unit(m: int) -> gtsam.noiseModel.Unit:
    if m not in _UNIT:
        _UNIT[m] = gtsam.noiseModel.Unit.Create(m)
    return _UNIT[m]


def jacobian_factor(keys: Sequence[int], blocks: Sequence[FloatArray], b: FloatArray
                    ) -> gtsam.JacobianFactor:
    """A whitened linear factor Σ A_i δ_i − b (unit noise) over any number of keys."""
    m = len(b)
    if len(keys) == 1:
        return gtsam.JacobianFactor(keys[0], blocks[0], b, _unit(m))
    if len(keys) == 2:
        return gtsam.JacobianFactor(keys[0], blocks[0], keys[1], blocks[1], b, _unit(m))
    if len(keys) == 3:
        return gtsam.JacobianFactor(keys[0], blocks[0], keys[1], blocks[1], keys[2],
                                    blocks[2], b, _unit(m))
    err = -np.asarray(b, dtype=np.float64)

    def rows(_f: gtsam.CustomFactor, _v: gtsam.Values, H: list[FloatArray] | None
             ) -> FloatArray:
        if H is not None:
            for i, blk in enumerate(blocks):
                H[i] = blk
        return err

    return cast(gtsam.JacobianFactor,
                gtsam.CustomFactor(_unit(m), list(keys), rows).linearize(gtsam.Values()))


@dataclass
class GraphState:
    """States of all epochs as arrays (extracted from a gtsam Values)."""

    C_wb: FloatArray      # (E, 3, 3)
    p_w: FloatArray       # (E, 3)
    v_w: FloatArray       # (E, 3)
    bias: FloatArray      # (E, 6) accelerometer, gyro
    clk: FloatArray       # (E, 2)
    rbias: FloatArray     # (n_bias,)
    scale: FloatArray     # (18,) scale factor and misalignment (zeros: not estimated)
    iono_scale: float = 0.0  # α (0: not estimated)


def extract(values: gtsam.Values, n_epoch: int, n_bias: int) -> GraphState:
    """Arrays of every epoch's states."""
    C = np.empty((n_epoch, 3, 3))
    p = np.empty((n_epoch, 3))
    v = np.empty((n_epoch, 3))
    b = np.empty((n_epoch, 6))
    c = np.empty((n_epoch, 2))
    for k in range(n_epoch):
        pose = values.atPose3(X(k))
        C[k] = pose.rotation().matrix()
        p[k] = pose.translation()
        v[k] = values.atVector(V(k))
        b[k] = values.atConstantBias(B(k)).vector()
        c[k] = values.atVector(K(k))
    rb = np.array([values.atVector(S(j))[0] for j in range(n_bias)])
    m = values.atVector(M_KEY) if values.exists(M_KEY) else np.zeros(M_DIM)
    a = float(values.atVector(A_KEY)[0]) if values.exists(A_KEY) else 0.0
    return GraphState(C, p, v, b, c, rb, np.asarray(m, dtype=np.float64), a)


@dataclass(frozen=True, eq=False)
class BiasWalk:
    """The IMU bias process between consecutive epochs.

    The bias B_{k−1} of epoch k−1 is the one the IMU factor of the interval (k−1, k]
    uses; from one interval to the next it changes by a random walk (in-run instability
    and temperature drift, datasheet densities) plus the change of the scale-factor and
    misalignment error E x (x the specific force or rate, E constant for the flight)
    with the interval mean of x:

        B_k − B_{k−1} − A_k m = w_k,   w_k ~ N(0, diag(sigma_k²)),

    with m the (18,) elements of E_a and E_g (:data:`M_KEY`) and A_k = blockdiag(
    I₃ ⊗ Δf̄ᵀ, I₃ ⊗ Δω̄ᵀ), Δx̄ the change of the interval means.  A scale-factor error
    is then the same error at every return of the same rate — a random walk of its
    changes would let the bias of the static phase drift away from the flight's by far
    less than the datasheet allows when the specific force changes over many epochs.

    Attributes:
        sigma: (E−1, 6) 1σ of w_k (accelerometer then gyro).
        regressor: (E−1, 6, 18) A_k; None: no scale-factor state (figures all 0).
        prior_sigma: (18,) datasheet 1σ of m (scale factor on the diagonals,
            misalignment off them).
    """

    sigma: FloatArray
    regressor: FloatArray | None
    prior_sigma: FloatArray


def interval_means(seg: ImuSegments, n_epoch: int) -> tuple[FloatArray, FloatArray]:
    """(E−1, 3) time-weighted means of the rate and the specific force per interval."""
    n = max(n_epoch - 1, 0)
    k = seg.interval - 1
    w = seg.dt_s
    tot = np.maximum(np.bincount(k, weights=w, minlength=n)[:n], 1e-12)[:, None]

    def mean(x: FloatArray) -> FloatArray:
        return np.stack([np.bincount(k, weights=w * x[:, i], minlength=n)[:n]
                         for i in range(3)], axis=1) / tot

    return mean(seg.omega_ib_b), mean(seg.f_ib_b)


def bias_walk(seg: ImuSegments, t_epoch: FloatArray, noise: NoiseFigures) -> BiasWalk:
    """The bias process of the graph (:class:`BiasWalk`) from the datasheet figures."""
    n = len(t_epoch) - 1
    dt = np.diff(t_epoch)
    # B_{k−1} holds over interval k, B_k over k + 1: their centres are this far apart
    dt_next = np.r_[dt[1:], dt[-1:]] if n else dt
    gap = 0.5 * (dt + dt_next)
    sig = np.sqrt(np.concatenate([np.outer(gap, np.full(3, noise.acc_bias_rw_psd)),
                                  np.outer(gap, np.full(3, noise.gyro_bias_rw_psd))], axis=1))
    sa, ma = noise.acc_scale_factor, noise.acc_misalignment_rad
    sg, mg = noise.gyro_scale_factor, noise.gyro_misalignment_rad
    eye = np.eye(3, dtype=bool).ravel()
    prior = np.r_[np.where(eye, sa, ma), np.where(eye, sg, mg)]
    if not np.any(prior > 0.0):
        return BiasWalk(np.maximum(sig, 1e-12), None, prior)
    w_mean, f_mean = interval_means(seg, n + 1)
    dw = np.zeros((n, 3))
    df = np.zeros((n, 3))
    dw[:-1], df[:-1] = np.diff(w_mean, axis=0), np.diff(f_mean, axis=0)
    A = np.zeros((n, 6, M_DIM))
    for i in range(3):
        A[:, i, 3 * i:3 * i + 3] = df
        A[:, 3 + i, 9 + 3 * i:9 + 3 * i + 3] = dw
    # an element without a datasheet figure stays at 0 (a tiny prior keeps it solvable)
    return BiasWalk(np.maximum(sig, 1e-12), A, np.maximum(prior, 1e-9))



@dataclass
class GnssLinear:
    """GNSS residuals at a state: raw (model − measurement), in σ, weights, costs."""

    pr_r: FloatArray
    pr_h: FloatArray
    td_r: FloatArray
    td_h0: FloatArray
    td_h1: FloatArray


class Problem:
    """The graph of one flight: gtsam factors, GNSS rows and the clock process."""

    def __init__(self, rows: GnssRows, frame: LocalFrame, noise: NoiseFigures,
                 cfg: SmootherConfig, l_ba_b: FloatArray,
                 pims: list[gtsam.PreintegratedImuMeasurements],
                 priors: gtsam.NonlinearFactorGraph, walk: BiasWalk) -> None:
        self.rows = rows
        self.frame = frame
        self.noise = noise
        self.cfg = cfg
        self.l_ba_b = l_ba_b
        self.n_epoch = len(rows.t_epoch_gps_s)
        self.graph = gtsam.NonlinearFactorGraph(priors)
        for k, pim in enumerate(pims, start=1):
            self.graph.add(gtsam.ImuFactor(X(k - 1), V(k - 1), X(k), V(k), B(k - 1), pim))
        self.walk = walk
        self.has_scale = walk.regressor is not None
        self.has_iono = rows.pr.iono_m is not None and rows.iono_scale_sigma > 0.0
        dt = np.diff(rows.t_epoch_gps_s)
        phi, q = clock_process(dt, noise.clock_sf, noise.clock_sg)
        linv = np.linalg.inv(np.linalg.cholesky(q))
        self._clk_a0 = -linv @ phi            # (E−1, 2, 2) whitened −L⁻¹Φ
        self._clk_a1 = linv                   # whitened L⁻¹
        self.pr_w = np.ones(len(rows.pr))
        self.td_w = np.ones(len(rows.tdcp))
        pr_ep = rows.pr.ep
        self._pr_start = np.searchsorted(pr_ep, np.arange(self.n_epoch + 1))
        self._td_order = np.argsort(rows.tdcp.ep1, kind="stable")
        self._td_start = np.searchsorted(rows.tdcp.ep1[self._td_order],
                                         np.arange(self.n_epoch + 1))

    # -- residuals and costs
    def gnss(self, st: GraphState) -> GnssLinear:
        r = self.rows
        pr_r, pr_h = pseudorange_model(r.pr, self.frame, st.C_wb, st.p_w, st.clk[:, 0],
                                       st.rbias, self.l_ba_b, st.iono_scale)
        if len(r.tdcp):
            td_r, td_h0, td_h1 = tdcp_model(r.tdcp, self.frame, st.C_wb, st.p_w, st.clk[:, 0],
                                            self.l_ba_b, windup=self.cfg.phase_windup)
        else:
            td_r, td_h0, td_h1 = np.zeros(0), np.zeros((0, 6)), np.zeros((0, 6))
        if not self.cfg.use_pseudorange:
            pr_r = np.full_like(pr_r, np.nan)
        if not self.cfg.use_tdcp:
            td_r = np.full_like(td_r, np.nan)
        return GnssLinear(pr_r, pr_h, td_r, td_h0, td_h1)

    def clock_residual(self, st: GraphState) -> FloatArray:
        """(E−1, 2) whitened clock-process residuals."""
        c = st.clk
        return (np.einsum("kij,kj->ki", self._clk_a1, c[1:])
                + np.einsum("kij,kj->ki", self._clk_a0, c[:-1]))

    def bias_residual(self, st: GraphState) -> FloatArray:
        """(E−1, 6) whitened residuals of the bias process (:class:`BiasWalk`)."""
        d = st.bias[1:] - st.bias[:-1]
        if self.walk.regressor is not None:
            d = d - self.walk.regressor @ st.scale
        return np.asarray(d / self.walk.sigma)

    def weights(self, lin: GnssLinear) -> None:
        """Update the robust weights from the residuals."""
        cfg = self.cfg
        self.pr_w, _ = robust_weights(np.nan_to_num(lin.pr_r / self.rows.pr.robust_sigma_m,
                                                    nan=1e9),
                                      cfg.kernel, cfg.kernel_k, cfg.reject_k)
        self.td_w, _ = robust_weights(np.nan_to_num(lin.td_r / self.rows.tdcp.sigma_m, nan=1e9),
                                      cfg.kernel, cfg.kernel_k, cfg.reject_k)
        if not cfg.use_pseudorange:
            self.pr_w[:] = 0.0
        if not cfg.use_tdcp:
            self.td_w[:] = 0.0

    def cost(self, values: gtsam.Values) -> float:
        """Total cost: gtsam factors + robust GNSS + clock process (½ Σ r²)."""
        st = extract(values, self.n_epoch, self.rows.n_bias)
        lin = self.gnss(st)
        cfg = self.cfg
        c = float(self.graph.error(values))
        c += 0.5 * float(np.sum(self.clock_residual(st) ** 2))
        c += 0.5 * float(np.sum(self.bias_residual(st) ** 2))
        pr = self.rows.pr
        for r, sk, s, use in ((lin.pr_r, pr.robust_sigma_m, pr.sigma_m, cfg.use_pseudorange),
                              (lin.td_r, self.rows.tdcp.sigma_m, self.rows.tdcp.sigma_m,
                               cfg.use_tdcp)):
            if use and r.size:
                # kernel in the residual's σ, weight in the row's: ρ(r/σ_k) σ_k²/σ²
                _, rho = robust_weights(r / sk, cfg.kernel, cfg.kernel_k, cfg.reject_k)
                c += float(np.sum(rho * (sk / s) ** 2))
        return c

    # -- linearisation
    def _structure(self) -> None:
        """Per-epoch row slices and key lists of the GNSS factors (fixed for the graph)."""
        pr = self.rows.pr
        self._pr_groups: list[tuple[int, int, list[int], IntArray, IntArray]] = []
        for k in range(self.n_epoch):
            i0, i1 = int(self._pr_start[k]), int(self._pr_start[k + 1])
            if i1 <= i0:
                continue
            ids = pr.bias_id[i0:i1]
            has = ids >= 0
            uniq, inv = np.unique(ids[has], return_inverse=True)
            keys = [X(k), K(k)] + [S(int(j)) for j in uniq] + ([A_KEY] if self.has_iono
                                                                 else [])
            self._pr_groups.append((i0, i1, keys, np.flatnonzero(has), inv.astype(np.int64)))
        td = self.rows.tdcp
        self._td_groups: list[tuple[IntArray, list[int]]] = []
        o = self._td_order
        for k in range(1, self.n_epoch):
            i0, i1 = int(self._td_start[k]), int(self._td_start[k + 1])
            if i1 > i0:
                idx = o[i0:i1]
                k0 = int(td.ep0[idx[0]])
                self._td_groups.append((idx, [X(k0), X(k), K(k0), K(k)]))

    def linearize(self, values: gtsam.Values) -> gtsam.GaussianFactorGraph:
        """The whitened linear system at ``values`` (robust weights held)."""
        if not hasattr(self, "_pr_groups"):
            self._structure()
        st = extract(values, self.n_epoch, self.rows.n_bias)
        lin = self.gnss(st)
        gfg = self.graph.linearize(values)
        cr = self.clock_residual(st)
        u2 = _unit(2)
        for k in range(1, self.n_epoch):
            gfg.add(K(k - 1), self._clk_a0[k - 1], K(k), self._clk_a1[k - 1], -cr[k - 1], u2)
        br = self.bias_residual(st)
        winv = 1.0 / self.walk.sigma
        for k in range(1, self.n_epoch):
            d = np.diag(winv[k - 1])
            if self.walk.regressor is None:
                gfg.push_back(jacobian_factor([B(k - 1), B(k)], [-d, d], -br[k - 1]))
            else:
                gfg.push_back(jacobian_factor(
                    [B(k - 1), B(k), M_KEY],
                    [-d, d, -self.walk.regressor[k - 1] * winv[k - 1][:, None]], -br[k - 1]))
        pr = self.rows.pr
        sw = np.sqrt(self.pr_w) / pr.sigma_m
        a_pose = lin.pr_h * sw[:, None]
        b_pr = -np.nan_to_num(lin.pr_r) * sw
        one = np.zeros((len(pr), 2))
        one[:, 0] = sw
        a_iono = (np.asarray(pr.iono_m * sw)[:, None] if self.has_iono and pr.iono_m is not None
                  else np.zeros((len(pr), 1)))
        for i0, i1, keys, has, inv in self._pr_groups:
            if not np.any(sw[i0:i1] > 0):
                continue
            blocks = [a_pose[i0:i1], one[i0:i1]]
            n_s = len(keys) - 2 - int(self.has_iono)
            if n_s:
                a_s = np.zeros((i1 - i0, n_s))
                a_s[has, inv] = sw[i0:i1][has]
                blocks += [a_s[:, [c]] for c in range(n_s)]
            if self.has_iono:
                blocks.append(a_iono[i0:i1])
            gfg.push_back(jacobian_factor(keys, blocks, b_pr[i0:i1]))
        td = self.rows.tdcp
        if len(td):
            tw = np.sqrt(self.td_w) / td.sigma_m
            a0 = lin.td_h0 * tw[:, None]
            a1 = lin.td_h1 * tw[:, None]
            bt = -np.nan_to_num(lin.td_r) * tw
            c0 = np.zeros((len(td), 2))
            c0[:, 0] = -tw
            c1 = -c0
            for idx, keys in self._td_groups:
                if not np.any(tw[idx] > 0):
                    continue
                gfg.push_back(jacobian_factor(keys, [a0[idx], a1[idx], c0[idx], c1[idx]],
                                              bt[idx]))
        return gfg


def _dims(n_epoch: int, n_bias: int, scale: bool = False, iono: bool = False
          ) -> list[tuple[int, int]]:
    out = []
    for k in range(n_epoch):
        out += [(X(k), 6), (V(k), 3), (B(k), 6), (K(k), 2)]
    out += [(S(j), 1) for j in range(n_bias)]
    if scale:
        out.append((M_KEY, M_DIM))
    if iono:
        out.append((A_KEY, 1))
    return out


def solve_linear(gfg: gtsam.GaussianFactorGraph, ordering: gtsam.Ordering | None = None
                 ) -> tuple[gtsam.VectorValues, str]:
    """Solve a linear system: Cholesky, else QR (gtsam multifrontal, in ``ordering``,
    else COLAMD's).

    The graph's own epoch order (:func:`time_ordering`: each epoch's variables, every
    range bias after its last epoch) keeps the fronts small and lets Cholesky through
    where COLAMD's order made it fail and fall back on the slower QR: on the sample
    flight the same solution in 0.7 times the CPU (benchmarks/RESULTS.md).
    """
    try:
        return (gfg.optimize() if ordering is None else gfg.optimize(ordering)), "cholesky"
    except RuntimeError:
        bt = gfg.eliminateMultifrontal(
            gtsam.Ordering.OrderingType.COLAMD if ordering is None else ordering,
            gtsam.EliminateQR)
        return bt.optimize(), "qr"


@dataclass
class SolveStats:
    """What the solver did: iterations, costs, factorisation, time."""

    iterations: int
    cost_start: float
    cost_end: float
    factorisation: str
    time_s: float
    lambdas: list[float]


def levenberg_marquardt(problem: Problem, values: gtsam.Values, cfg: SmootherConfig,
                        progress: Callable[[int, float], None] | None = None
                        ) -> tuple[gtsam.Values, SolveStats]:
    """Minimise the problem's cost from ``values`` (damping λ·I on every variable).

    Rejection follows the problem's configuration: run it first with rejection off
    (``reject_k`` = ∞, the convex Huber problem, which IRLS solves from any seed), then
    with it on, from that solution — a seed's residuals would otherwise reject good
    measurements for good.
    """
    t0 = time.perf_counter()
    st = extract(values, problem.n_epoch, problem.rows.n_bias)
    problem.weights(problem.gnss(st))
    cost = problem.cost(values)
    cost0 = cost
    lam = 1e-4
    dims = _dims(problem.n_epoch, problem.rows.n_bias, problem.has_scale, problem.has_iono)
    fact = "cholesky"
    order = time_ordering(problem)
    lams = []
    it = 0
    for it in range(1, cfg.max_iter + 1):
        gfg = problem.linearize(values)
        accepted = False
        for _ in range(8):
            damped = gfg.clone()
            sl = math.sqrt(lam)
            for key, d in dims:
                damped.add(key, sl * np.eye(d), np.zeros(d), _unit(d))
            delta, fact = solve_linear(damped, order)
            cand = values.retract(delta)
            c_new = problem.cost(cand)
            if c_new < cost:
                accepted = True
                break
            lam *= 10.0
        lams.append(lam)
        if not accepted:
            break
        rel = (cost - c_new) / max(cost, 1e-300)
        values, cost = cand, c_new
        lam = max(lam / 10.0, 1e-9)
        # re-weight at the new state; the cost changes with the weights' kernel only
        problem.weights(problem.gnss(extract(values, problem.n_epoch, problem.rows.n_bias)))
        cost = problem.cost(values)
        if progress is not None:
            progress(it, cost)
        if rel < cfg.rel_tol:
            break
    return values, SolveStats(it, cost0, cost, fact, time.perf_counter() - t0, lams)


# --- building ----------------------------------------------------------------------------


def initial_values(seed: Seed, frame: LocalFrame, n_bias: int, scale: bool = False,
                   iono: bool = False) -> gtsam.Values:
    """gtsam Values of the seed (w frame); ``scale``: with the scale-factor and
    misalignment variable (:data:`M_KEY`) at 0; ``iono``: with the residual-ionosphere
    scale (:data:`A_KEY`) at 0."""
    vals = gtsam.Values()
    C_wn = np.swapaxes(frame.C_nw(seed.r_eb_e), -1, -2)
    C_wb = C_wn @ seed.C_nb
    p_w = frame.to_w(seed.r_eb_e)
    v_w = np.einsum("eij,ej->ei", C_wn, seed.v_eb_n)
    b = seed_biases(seed)
    for k in range(len(seed.t_gps_s)):
        bias = gtsam.imuBias.ConstantBias(b[k, :3], b[k, 3:])
        vals.insert(X(k), gtsam.Pose3(gtsam.Rot3(C_wb[k]), p_w[k]))
        vals.insert(V(k), v_w[k])
        vals.insert(B(k), bias)
        vals.insert(K(k), np.array([seed.clk_m[k], seed.clk_drift_mps[k]]))
    for j in range(n_bias):
        vals.insert(S(j), np.zeros(1))
    if scale:
        vals.insert(M_KEY, np.zeros(M_DIM))
    if iono:
        vals.insert(A_KEY, np.zeros(1))
    return vals


def priors(seed: Seed, frame: LocalFrame, noise: NoiseFigures, rows: GnssRows,
           walk: BiasWalk | None = None) -> gtsam.NonlinearFactorGraph:
    """Priors from the initial alignment (first epoch), the clock, the range biases and
    (``walk`` with a regressor) the datasheet's scale factors and misalignments."""
    g = gtsam.NonlinearFactorGraph()
    if walk is not None and walk.regressor is not None:
        g.add(gtsam.PriorFactorVector(M_KEY, np.zeros(M_DIM),
                                      gtsam.noiseModel.Diagonal.Sigmas(walk.prior_sigma)))
    vals = initial_values(seed, frame, 0)
    pose0 = vals.atPose3(X(0))
    C_wb = pose0.rotation().matrix()
    C_nw0 = frame.C_nw(seed.r_eb_e[0])
    # attitude 1σ: roll/pitch and yaw about the local axes, as a body-tangent covariance
    pc = seed.prior_cov
    if pc is not None:  # a previous window's marginals at this epoch
        C_wn = C_nw0.T
        g.add(gtsam.PriorFactorPose3(X(0), pose0, gtsam.noiseModel.Gaussian.Covariance(
            np.asarray(pc["pose"]))))
        g.add(gtsam.PriorFactorVector(V(0), vals.atVector(V(0)),
                                      gtsam.noiseModel.Gaussian.Covariance(
                                          C_wn @ np.asarray(pc["vel_n"]) @ C_wn.T)))
        g.add(gtsam.PriorFactorConstantBias(B(0), vals.atConstantBias(B(0)),
                                            gtsam.noiseModel.Gaussian.Covariance(
                                                np.asarray(pc["bias"]))))
        g.add(gtsam.PriorFactorVector(K(0), vals.atVector(K(0)),
                                      gtsam.noiseModel.Gaussian.Covariance(
                                          np.asarray(pc["clk"]))))
    else:
        # attitude 1σ: roll/pitch and yaw about the local axes, as a body-tangent covariance
        sd = np.array([seed.roll_pitch_sigma_rad, seed.roll_pitch_sigma_rad,
                       seed.yaw_sigma_rad])
        C_bn = (C_nw0 @ C_wb).T
        cov = np.zeros((6, 6))
        cov[:3, :3] = C_bn @ np.diag(sd**2) @ C_bn.T
        cov[3:, 3:] = np.eye(3) * 30.0**2
        g.add(gtsam.PriorFactorPose3(X(0), pose0, gtsam.noiseModel.Gaussian.Covariance(cov)))
        g.add(gtsam.PriorFactorVector(V(0), vals.atVector(V(0)),
                                      gtsam.noiseModel.Isotropic.Sigma(3, 5.0)))
        bsd = np.r_[np.full(3, noise.acc_bias_sigma_mps2), np.full(3, noise.gyro_bias_sigma_rps)]
        g.add(gtsam.PriorFactorConstantBias(B(0), vals.atConstantBias(B(0)),
                                            gtsam.noiseModel.Diagonal.Sigmas(bsd)))
        g.add(gtsam.PriorFactorVector(K(0), vals.atVector(K(0)),
                                      gtsam.noiseModel.Diagonal.Sigmas(np.array(
                                          [1.0e4, max(noise.clock_drift_sigma_mps, 1.0)]))))
    for j in range(rows.n_bias):
        g.add(gtsam.PriorFactorVector(S(j), np.zeros(1), gtsam.noiseModel.Isotropic.Sigma(
            1, float(rows.bias_sigma_m[j]))))
    if rows.pr.iono_m is not None and rows.iono_scale_sigma > 0.0:
        g.add(gtsam.PriorFactorVector(A_KEY, np.zeros(1), gtsam.noiseModel.Isotropic.Sigma(
            1, float(rows.iono_scale_sigma))))
    return g


def gravity_params(seed: Seed, frame: LocalFrame, noise: NoiseFigures
                   ) -> list[gtsam.PreintegrationParams]:
    """One parameter set per interval: gravity at the interval's mid seed position."""
    r_mid = 0.5 * (seed.r_eb_e[1:] + seed.r_eb_e[:-1])
    g_w = np.asarray(gravity_e(r_mid)).reshape(-1, 3) @ frame.C_we.T
    w_w = frame.C_we @ omega_ie_e()
    return [imu_params(noise, g, w_w) for g in g_w]


@dataclass(frozen=True, eq=False)
class Marginal:
    """Marginal covariances per epoch (body tangent of the pose, w velocity, bias, clock).

    In a smoother's result the translation block of ``pose`` also holds the consider
    covariance of the slowly varying range errors
    (:func:`~mavpost.fusion.smoother.measurements.slow_error_covariance`)."""

    pose: FloatArray   # (E, 6, 6)
    vel: FloatArray    # (E, 3, 3)
    bias: FloatArray   # (E, 6, 6)
    clk: FloatArray    # (E, 2, 2)


def time_ordering(problem: Problem) -> gtsam.Ordering:
    """Elimination order by epoch (X, V, B, K), each range bias after its last epoch."""
    last = np.zeros(problem.rows.n_bias, dtype=np.int64)
    has = problem.rows.pr.bias_id >= 0
    np.maximum.at(last, problem.rows.pr.bias_id[has], problem.rows.pr.ep[has])
    by_epoch: dict[int, list[int]] = {}
    for j, kl in enumerate(last.tolist()):
        by_epoch.setdefault(int(kl), []).append(j)
    order = gtsam.Ordering()
    for k in range(problem.n_epoch):
        for key in (X(k), V(k), B(k), K(k)):
            order.push_back(key)
        for j in by_epoch.get(k, []):
            order.push_back(S(j))
    if problem.has_scale:
        order.push_back(M_KEY)
    if problem.has_iono:
        order.push_back(A_KEY)
    return order


def qr_covariances(gfg: gtsam.GaussianFactorGraph, ordering: gtsam.Ordering,
                   wanted: set[int]) -> dict[int, FloatArray]:
    """Marginal covariances of the ``wanted`` keys by QR elimination and the Bayes-net
    covariance recursion (no normal equations, so no squared condition number).

    For the conditional R x_j + S x_P = d of each variable j (parents P, eliminated
    later), from the last to the first: Σ_jP = −R⁻¹ S Σ_PP and
    Σ_jj = R⁻¹ R⁻ᵀ − R⁻¹ S Σ_Pj.  The joint covariance of P is a sub-block of the
    stored joint of j's first parent p (P ⊆ {p} ∪ P_p: the Bayes net is chordal);
    joints are dropped once no later-processed variable needs them.
    """
    bn = gfg.eliminateSequential(ordering, gtsam.EliminateQR)
    n = bn.size()
    conds = [bn.at(i) for i in range(n)]
    keys = [list(c.keys()) for c in conds]
    front = [ks[0] for ks in keys]
    pos = {k: i for i, k in enumerate(front)}
    first_parent = [min((pos[q] for q in ks[1:]), default=-1) for ks in keys]
    needed = np.zeros(n, dtype=np.int64)
    for fp in first_parent:
        if fp >= 0:
            needed[fp] += 1
    joint: dict[int, tuple[list[int], dict[int, slice], FloatArray]] = {}
    out: dict[int, FloatArray] = {}
    for i in range(n - 1, -1, -1):
        c = conds[i]
        R = np.asarray(c.R())
        Rinv = np.linalg.inv(R)  # small upper-triangular block
        d_j = R.shape[0]
        par = keys[i][1:]
        if par:
            fp = first_parent[i]
            _, jsl, jcov = joint[fp]
            idx = np.concatenate([np.arange(jsl[q].start, jsl[q].stop) for q in par])
            s_pp = jcov[np.ix_(idx, idx)]
            Smat = np.asarray(c.S())
            s_jp = -Rinv @ Smat @ s_pp
            s_jj = Rinv @ Rinv.T - Rinv @ Smat @ s_jp.T
            cov = np.block([[s_jj, s_jp], [s_jp.T, s_pp]])
            needed[fp] -= 1
            if needed[fp] == 0:
                del joint[fp]
        else:
            cov = Rinv @ Rinv.T
        if needed[i] > 0:
            sl: dict[int, slice] = {}
            o = 0
            dims = [d_j] + [int(jsl_d) for jsl_d in _parent_dims(par, joint, keys, i, d_j, cov)]
            for q, d in zip(keys[i], dims, strict=True):
                sl[q] = slice(o, o + d)
                o += d
            joint[i] = (keys[i], sl, cov)
        if front[i] in wanted:
            out[front[i]] = cov[:d_j, :d_j]
    return out


def _parent_dims(par: list[int], joint: dict[int, tuple[list[int], dict[int, slice], FloatArray]],
                 keys: list[list[int]], i: int, d_j: int, cov: FloatArray) -> list[int]:
    """Dimensions of the parents of conditional i (from the size of its joint)."""
    del joint, keys, i
    return _DIMS_CACHE.parents(par, cov.shape[0] - d_j)


class _DimCache:
    """Variable dimensions by key symbol (x 6, v 3, b 6, k 2, s 1)."""

    SIZE: ClassVar[dict[int, int]] = {ord("x"): 6, ord("v"): 3, ord("b"): 6, ord("k"): 2,
                                      ord("s"): 1, ord("m"): M_DIM, ord("a"): 1}

    def parents(self, par: list[int], total: int) -> list[int]:
        dims = [self.SIZE[gtsam.Symbol(q).chr()] for q in par]
        if sum(dims) != total:
            raise RuntimeError("unexpected variable dimensions in the Bayes net")
        return dims


_DIMS_CACHE = _DimCache()


def marginals(problem: Problem, values: gtsam.Values) -> Marginal:
    """Marginal covariances at the solution (the undamped linear system).

    gtsam's ``Marginals`` works on the normal equations (Cholesky), which the bias
    random walk between epochs (10⁴–10⁶ times tighter than the data on a bias) makes
    indeterminate; the covariances are recovered from the QR factor instead
    (:func:`qr_covariances`).
    """
    gfg = problem.linearize(values)
    n = problem.n_epoch
    wanted = {f(k) for k in range(n) for f in (X, V, B, K)}
    cov = qr_covariances(gfg, time_ordering(problem), wanted)
    pose = np.stack([cov[X(k)] for k in range(n)])
    vel = np.stack([cov[V(k)] for k in range(n)])
    bias = np.stack([cov[B(k)] for k in range(n)])
    clk = np.stack([cov[K(k)] for k in range(n)])
    return Marginal(pose, vel, bias, clk)
