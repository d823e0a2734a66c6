"""Per-epoch GNSS measurement models: predicted observation, Jacobian H and variance R.

One implementation serves SPP, TDCP/Doppler velocity, the error-state filter, the RTS
smoother and the factor graph.  The kernels (``*_kernel``) are numba-compiled functions
of plain float64/int64 arrays, one row per observation, with the receiver state given
per row: a compiled filter loop calls them directly, Python calls them through the
wrappers (``pseudorange_model`` …) that take one epoch's rows of the
:class:`~mavpost.gnss.corrected.CorrectedObs` table.  Batched estimators (SPP) call the
same kernels on all epochs' rows at once.

Frames and conventions
    Satellite positions ``r_s`` are ECEF **at transmission time** (as in the corrected
    table); the range is ρ = |r_s − r_a| + Ω_e (x_s y_a − y_s x_a) / c (first-order
    Sagnac, :func:`~mavpost.gnss.ephemeris.geometric_range`).  ``r_a`` is the antenna
    phase centre r_ea_e (ECEF, m) at the true reception time, ``v_a`` its velocity
    v_ea_e.  Clock terms are in metres (c·δt, c·δṫ).  ``z_hat`` is the predicted
    observation; the innovation is z − z_hat; ``H`` = ∂z_hat/∂x of the state named in
    each function.  R is diagonal (independent satellites) and comes from the table's σ.

Models (I ionosphere group delay and T troposphere at the row's frequency, from the
table; δt_s the satellite clock incl. the relativistic term; TGD the group delay):

* pseudorange  P = ρ(r_a) + c δt_r,k − c (δt_s − TGD) + I + T;
  x = (r_a [3], c δt_r of each system [K]).
* range rate   −λD = ρ̇(r_a, v_a) + c δṫ_r − c δṫ_s, with
  ρ̇ = u·(v_s − v_a) + Ω_e (ẋ_s y_a + x_s ẏ_a − ẏ_s x_a − y_s ẋ_a)/c;
  x = (r_a [3], v_a [3], c δṫ_r [1]).
* TDCP         λ(Φ₁ − Φ₀) = ρ₁(r_a1) − ρ₀(r_a0) + c(δt_r1 − δt_r0) − c(δt_s1 − δt_s0)
  + (T₁ − T₀) − (I₁ − I₀) + λ(w₁ − w₀); x = (r_a0 [3], r_a1 [3], c Δδt_r [1]) — the
  cloned-previous-state form; the ambiguity cancels; w is the phase wind-up
  (:mod:`~mavpost.gnss.windup`), given by the caller who knows the attitude.

Lever arm: r_a = r_b + C_eb l_ba_b.  With the attitude perturbed on the left,
C_eb = Exp(θ) Ĉ_eb (θ a small rotation vector in e), ∂r_a/∂r_b = I and
∂r_a/∂θ = −[(Ĉ_eb l_ba_b)×] (:func:`lever_arm_jacobian`); the ``*_body`` wrappers
return H with respect to body position and θ at each epoch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numba import njit

from mavpost.geo.rotations import skew
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.ephemeris import OMEGA_E_GPS_RPS

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

_OMC = OMEGA_E_GPS_RPS / C_MPS


# --- the rows of one epoch / one interval (slices of the corrected table) -------------


@dataclass(frozen=True)
class PseudorangeRows:
    """Pseudorange rows of one epoch (n satellites), contiguous float64/int64 arrays.

    Attributes:
        row: (n,) row numbers in the corrected table.
        sat: (n,) satellite codes; sys: (n,) index of the system in the config.
        pr_m: (n,) measured pseudorange z, m.
        r_s_e_m: (n, 3) satellite ECEF at transmission, m.
        dts_m: (n,) c (δt_s − TGD), m.
        delay_m: (n,) I + T at the table's receiver position, m.
        sigma_m: (n,) 1σ of the row, m (R = diag(σ²)).
    """

    row: IntArray
    sat: IntArray
    sys: IntArray
    pr_m: FloatArray
    r_s_e_m: FloatArray
    dts_m: FloatArray
    delay_m: FloatArray
    sigma_m: FloatArray


@dataclass(frozen=True)
class DopplerRows:
    """Range-rate rows of one epoch: z = −λD, m/s (see :class:`PseudorangeRows`).

    Attributes:
        row, sat, sys: as for pseudoranges.
        z_mps: (n,) −λD, m/s.
        r_s_e_m, v_s_e_mps: (n, 3) satellite position and velocity at transmission.
        dts_rate_mps: (n,) satellite clock drift c·δṫ_s, m/s.
        sigma_mps: (n,) 1σ, m/s.
    """

    row: IntArray
    sat: IntArray
    sys: IntArray
    z_mps: FloatArray
    r_s_e_m: FloatArray
    v_s_e_mps: FloatArray
    dts_rate_mps: FloatArray
    sigma_mps: FloatArray


@dataclass(frozen=True)
class TdcpRows:
    """TDCP rows of one interval (epoch e−1 → e; n satellites).

    Attributes:
        row0, row1: (n,) corrected-table rows of the earlier and later observation.
        sat, sys: (n,) satellite codes and system index.
        z_m: (n,) λ(Φ₁ − Φ₀), m.
        r_s0_e_m, r_s1_e_m: (n, 3) satellite ECEF at transmission of each epoch, with
            the later observation's ephemeris record for both, m.
        ddts_m: (n,) c(δt_s1 − δt_s0), m.
        ddelay_m: (n,) (T₁ − T₀) − (I₁ − I₀), m (wind-up not included).
        sigma_m: (n,) 1σ, m.
        lam_m: (n,) carrier wavelength, m.
        x_s0_e, y_s0_e, x_s1_e, y_s1_e: (n, 3) the satellites' nominal dipole axes at
            each epoch, ECEF (:func:`~mavpost.gnss.windup.satellite_axes`): with the
            antenna's attitude at both epochs they give the wind-up change
            (:func:`~mavpost.gnss.windup.windup_change_kernel`).  Empty when the rows
            were built without them.
    """

    row0: IntArray
    row1: IntArray
    sat: IntArray
    sys: IntArray
    z_m: FloatArray
    r_s0_e_m: FloatArray
    r_s1_e_m: FloatArray
    ddts_m: FloatArray
    ddelay_m: FloatArray
    sigma_m: FloatArray
    lam_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    x_s0_e: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    y_s0_e: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    x_s1_e: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    y_s1_e: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))


@njit(cache=True, error_model="numpy")
def range_kernel(r_s: FloatArray, r_a: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Range with the Sagnac term and its gradient w.r.t. the receiver position.

    Args:
        r_s: (n, 3) satellite ECEF at transmission, m.
        r_a: (n, 3) receiver ECEF, m (one row per observation).
    Returns:
        (n,) ρ, m; (n, 3) ∂ρ/∂r_a = −u + Ω_e/c (−y_s, x_s, 0).
    """
    n = r_s.shape[0]
    rho = np.empty(n)
    g = np.empty((n, 3))
    for i in range(n):
        dx = r_s[i, 0] - r_a[i, 0]
        dy = r_s[i, 1] - r_a[i, 1]
        dz = r_s[i, 2] - r_a[i, 2]
        d = np.sqrt(dx * dx + dy * dy + dz * dz)
        rho[i] = d + _OMC * (r_s[i, 0] * r_a[i, 1] - r_s[i, 1] * r_a[i, 0])
        g[i, 0] = -dx / d - _OMC * r_s[i, 1]
        g[i, 1] = -dy / d + _OMC * r_s[i, 0]
        g[i, 2] = -dz / d
    return rho, g


@njit(cache=True, error_model="numpy")
def pseudorange_kernel(r_a: FloatArray, clk_m: FloatArray, r_s: FloatArray,
                       dts_m: FloatArray, delay_m: FloatArray
                       ) -> tuple[FloatArray, FloatArray]:
    """Predicted pseudoranges and ∂/∂r_a (∂/∂(c δt_r) of the row's system is 1).

    Args:
        r_a: (n, 3) antenna ECEF per row, m.
        clk_m: (n,) receiver clock c·δt_r of each row's system, m.
        r_s: (n, 3) satellite ECEF at transmission, m.
        dts_m: (n,) c (δt_s − TGD), m.
        delay_m: (n,) I + T, m.
    Returns:
        (n,) z_hat, m; (n, 3) ∂z_hat/∂r_a.
    """
    rho, g = range_kernel(r_s, r_a)
    return rho + clk_m - dts_m + delay_m, g


@njit(cache=True, error_model="numpy")
def range_rate_kernel(r_s: FloatArray, v_s: FloatArray, r_a: FloatArray, v_a: FloatArray
                      ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Range rate with the Sagnac term and its gradients w.r.t. r_a and v_a.

    Args:
        r_s, v_s: (n, 3) satellite ECEF position and velocity at transmission.
        r_a, v_a: (n, 3) receiver ECEF position (m) and velocity (m/s) per row.
    Returns:
        (n,) ρ̇, m/s; (n, 3) ∂ρ̇/∂r_a, 1/s; (n, 3) ∂ρ̇/∂v_a.
    """
    n = r_s.shape[0]
    rr = np.empty(n)
    gr = np.empty((n, 3))
    gv = np.empty((n, 3))
    for i in range(n):
        dx = np.empty(3)
        dv = np.empty(3)
        for j in range(3):
            dx[j] = r_s[i, j] - r_a[i, j]
            dv[j] = v_s[i, j] - v_a[i, j]
        d = np.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2])
        ud = (dx[0] * dv[0] + dx[1] * dv[1] + dx[2] * dv[2]) / d
        rr[i] = ud + _OMC * (v_s[i, 0] * r_a[i, 1] + r_s[i, 0] * v_a[i, 1]
                             - v_s[i, 1] * r_a[i, 0] - r_s[i, 1] * v_a[i, 0])
        for j in range(3):
            u = dx[j] / d
            gr[i, j] = -(dv[j] - u * ud) / d
            gv[i, j] = -u
        gr[i, 0] -= _OMC * v_s[i, 1]
        gr[i, 1] += _OMC * v_s[i, 0]
        gv[i, 0] -= _OMC * r_s[i, 1]
        gv[i, 1] += _OMC * r_s[i, 0]
    return rr, gr, gv


@njit(cache=True, error_model="numpy")
def doppler_kernel(r_a: FloatArray, v_a: FloatArray, drift_m: FloatArray, r_s: FloatArray,
                   v_s: FloatArray, dts_rate_mps: FloatArray
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Predicted range rates −λD and their gradients (∂/∂(c δṫ_r) is 1).

    Args:
        r_a, v_a: (n, 3) antenna ECEF position and velocity per row.
        drift_m: (n,) receiver clock drift c·δṫ_r, m/s.
        r_s, v_s: (n, 3) satellite states at transmission.
        dts_rate_mps: (n,) c·δṫ_s, m/s.
    Returns:
        (n,) z_hat, m/s; (n, 3) ∂/∂r_a; (n, 3) ∂/∂v_a.
    """
    rr, gr, gv = range_rate_kernel(r_s, v_s, r_a, v_a)
    return rr + drift_m - dts_rate_mps, gr, gv


@njit(cache=True, error_model="numpy")
def tdcp_kernel(r_a0: FloatArray, r_a1: FloatArray, dclk_m: FloatArray, r_s0: FloatArray,
                r_s1: FloatArray, ddts_m: FloatArray, ddelay_m: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Predicted TDCP observations λ(Φ₁ − Φ₀) and their gradients (∂/∂(cΔδt_r) is 1).

    Args:
        r_a0, r_a1: (n, 3) antenna ECEF at the earlier / later epoch, per row, m.
        dclk_m: (n,) receiver clock change c(δt_r1 − δt_r0), m.
        r_s0, r_s1: (n, 3) satellite ECEF at transmission of the two epochs (same
            ephemeris record), m.
        ddts_m: (n,) satellite clock change c(δt_s1 − δt_s0), m.
        ddelay_m: (n,) (T₁ − T₀) − (I₁ − I₀) + λ(w₁ − w₀), m.
    Returns:
        (n,) z_hat, m; (n, 3) ∂/∂r_a0; (n, 3) ∂/∂r_a1.
    """
    rho0, g0 = range_kernel(r_s0, r_a0)
    rho1, g1 = range_kernel(r_s1, r_a1)
    return rho1 - rho0 + dclk_m - ddts_m + ddelay_m, -g0, g1


# --- lever arm ------------------------------------------------------------------------


def antenna_position(r_eb_e: npt.ArrayLike, C_eb: npt.ArrayLike, l_ba_b: npt.ArrayLike
                     ) -> FloatArray:
    """(3,) antenna position r_ea_e = r_eb_e + C_eb l_ba_b, m."""
    return np.asarray(r_eb_e, dtype=np.float64) + np.asarray(C_eb) @ np.asarray(l_ba_b)


def lever_arm_jacobian(C_eb: npt.ArrayLike, l_ba_b: npt.ArrayLike) -> FloatArray:
    """(3, 3) ∂r_ea_e/∂θ for C_eb = Exp(θ) Ĉ_eb: −[(Ĉ_eb l_ba_b)×]."""
    return -skew(np.asarray(C_eb) @ np.asarray(l_ba_b, dtype=np.float64))


# --- per-epoch wrappers -----------------------------------------------------------------


def _rows3(v: npt.ArrayLike, n: int) -> FloatArray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), (n, 3)))


def pseudorange_model(r_ea_e: npt.ArrayLike, clk_m: npt.ArrayLike, rows: PseudorangeRows
                      ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Pseudorange model of one epoch.

    Args:
        r_ea_e: (3,) antenna ECEF position, m.
        clk_m: (K,) receiver clock c·δt_r per system of the configuration, m.
        rows: the epoch's :class:`~mavpost.gnss.corrected.PseudorangeRows`.
    Returns:
        z_hat (n,) m; H (n, 3 + K) = ∂z_hat/∂(r_ea_e, c δt_r,1..K); R (n, n) m².
    """
    clk = np.asarray(clk_m, dtype=np.float64).reshape(-1)
    n = rows.pr_m.size
    z, g = pseudorange_kernel(_rows3(r_ea_e, n), clk[rows.sys], rows.r_s_e_m, rows.dts_m,
                              rows.delay_m)
    h = np.zeros((n, 3 + clk.size))
    h[:, :3] = g
    h[np.arange(n), 3 + rows.sys] = 1.0
    return z, h, _diag(rows.sigma_m)


def _diag(sigma: FloatArray) -> FloatArray:
    """(n, n) diag(σ²)."""
    n = sigma.size
    r = np.zeros((n, n))
    r.flat[:: n + 1] = sigma * sigma
    return r


def doppler_model(r_ea_e: npt.ArrayLike, v_ea_e: npt.ArrayLike, drift_mps: float,
                  rows: DopplerRows) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Range-rate (−λD) model of one epoch.

    Args:
        r_ea_e, v_ea_e: (3,) antenna ECEF position (m) and velocity (m/s).
        drift_mps: receiver clock drift c·δṫ_r, m/s.
        rows: the epoch's :class:`~mavpost.gnss.corrected.DopplerRows`.
    Returns:
        z_hat (n,) m/s; H (n, 7) = ∂z_hat/∂(r_ea_e, v_ea_e, c δṫ_r); R (n, n) (m/s)².
    """
    n = rows.z_mps.size
    z, gr, gv = doppler_kernel(_rows3(r_ea_e, n), _rows3(v_ea_e, n), np.full(n, drift_mps),
                               rows.r_s_e_m, rows.v_s_e_mps, rows.dts_rate_mps)
    return z, np.column_stack([gr, gv, np.ones(n)]), _diag(rows.sigma_mps)


def tdcp_model(r_ea0_e: npt.ArrayLike, r_ea1_e: npt.ArrayLike, dclk_m: float,
               rows: TdcpRows, windup_m: npt.ArrayLike | None = None
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """TDCP model of one interval (earlier epoch 0 → later epoch 1).

    Args:
        r_ea0_e, r_ea1_e: (3,) antenna ECEF at the two epochs, m.
        dclk_m: receiver clock change c(δt_r1 − δt_r0), m.
        rows: the interval's :class:`~mavpost.gnss.corrected.TdcpRows`.
        windup_m: (n,) optional λ(w₁ − w₀) of each row, m.
    Returns:
        z_hat (n,) m; H (n, 7) = ∂z_hat/∂(r_ea0_e, r_ea1_e, cΔδt_r); R (n, n) m².
    """
    n = rows.z_m.size
    dd = rows.ddelay_m if windup_m is None else rows.ddelay_m + np.asarray(windup_m)
    z, g0, g1 = tdcp_kernel(_rows3(r_ea0_e, n), _rows3(r_ea1_e, n), np.full(n, dclk_m),
                            rows.r_s0_e_m, rows.r_s1_e_m, rows.ddts_m, dd)
    return z, np.column_stack([g0, g1, np.ones(n)]), _diag(rows.sigma_m)


def pseudorange_model_body(r_eb_e: npt.ArrayLike, C_eb: npt.ArrayLike, l_ba_b: npt.ArrayLike,
                           clk_m: npt.ArrayLike, rows: PseudorangeRows
                           ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`pseudorange_model` of a body point with a lever arm.

    Returns z_hat (n,), H (n, 6 + K) = ∂/∂(r_eb_e, θ, c δt_r,1..K) (θ: see the module
    docstring), R (n, n)."""
    z, h, r = pseudorange_model(antenna_position(r_eb_e, C_eb, l_ba_b), clk_m, rows)
    ht = h[:, :3] @ lever_arm_jacobian(C_eb, l_ba_b)
    return z, np.column_stack([h[:, :3], ht, h[:, 3:]]), r


def tdcp_model_body(r_eb0_e: npt.ArrayLike, C_eb0: npt.ArrayLike, r_eb1_e: npt.ArrayLike,
                    C_eb1: npt.ArrayLike, l_ba_b: npt.ArrayLike, dclk_m: float,
                    rows: TdcpRows, windup_m: npt.ArrayLike | None = None
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`tdcp_model` with the lever arm at both epochs (cloned-state form).

    Returns z_hat (n,), H (n, 13) = ∂/∂(r_eb0_e, θ0, r_eb1_e, θ1, cΔδt_r), R (n, n)."""
    z, h, r = tdcp_model(antenna_position(r_eb0_e, C_eb0, l_ba_b),
                         antenna_position(r_eb1_e, C_eb1, l_ba_b), dclk_m, rows, windup_m)
    h0, h1 = h[:, :3], h[:, 3:6]
    return z, np.column_stack([h0, h0 @ lever_arm_jacobian(C_eb0, l_ba_b), h1,
                               h1 @ lever_arm_jacobian(C_eb1, l_ba_b), h[:, 6]]), r



def antenna_velocity(v_eb_e: npt.ArrayLike, C_eb: npt.ArrayLike, l_ba_b: npt.ArrayLike,
                     w_eb_b: npt.ArrayLike) -> FloatArray:
    """(3,) antenna velocity v_ea_e = v_eb_e + C_eb (ω_eb_b × l_ba_b), m/s.

    ``w_eb_b``: the body's turn rate relative to the Earth, body frame, rad/s
    (ω_ib_b − C_be ω_ie_e: the gyro's rate minus its bias and the Earth rate)."""
    return np.asarray(v_eb_e, dtype=np.float64) + np.asarray(C_eb) @ np.cross(
        np.asarray(w_eb_b, dtype=np.float64), np.asarray(l_ba_b, dtype=np.float64))


def doppler_model_body(r_eb_e: npt.ArrayLike, v_eb_e: npt.ArrayLike, C_eb: npt.ArrayLike,
                       l_ba_b: npt.ArrayLike, w_eb_b: npt.ArrayLike, drift_mps: float,
                       rows: DopplerRows) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`doppler_model` of a body point with a lever arm, turning at ``w_eb_b``.

    The antenna moves with r_ea_e = r_eb_e + C_eb l and v_ea_e = v_eb_e + C_eb (ω × l)
    (:func:`antenna_velocity`); with C_eb = Exp(θ) Ĉ_eb both move with θ:
    ∂r_ea/∂θ = −[(Ĉ l)×], ∂v_ea/∂θ = −[(Ĉ (ω × l))×].  ω is an input (the gyro's), not
    a state.

    Returns z_hat (n,) m/s, H (n, 10) = ∂/∂(r_eb_e, v_eb_e, θ, c δṫ_r), R (n, n)."""
    w_l = np.cross(np.asarray(w_eb_b, dtype=np.float64), np.asarray(l_ba_b, dtype=np.float64))
    z, h, r = doppler_model(antenna_position(r_eb_e, C_eb, l_ba_b),
                            antenna_velocity(v_eb_e, C_eb, l_ba_b, w_eb_b), drift_mps, rows)
    hr, hv = h[:, :3], h[:, 3:6]
    ht = hr @ lever_arm_jacobian(C_eb, l_ba_b) + hv @ (-skew(np.asarray(C_eb) @ w_l))
    return z, np.column_stack([hr, hv, ht, h[:, 6]]), r
