"""GNSS measurement rows on the filter's error state (the state-mapping layer).

A GNSS model gives, for the antenna position r_a (ECEF) and the receiver clock, the
gradient g_e = ∂z/∂r_a,e of a predicted measurement (for a range: −u + the Sagnac
gradient, :func:`mavpost.gnss.spp.design_matrix`).  The filter's states are the IMU
point's errors, so with the lever arm l_n = Ĉ_nb l_ba_b and
r_a = r_b + C_en l_n + C_en v Δt_x (Δt_x: from the IMU sample time to the epoch):

    δr_a,n = δr + δψ × l_n + δv Δt_x          (C_true l = exp([δψ×]) Ĉ l)
    ⇒  H[POS] = g_n,  H[ATT] = −(g_n × l_n) = l_n × g_n,  H[VEL] = g_n Δt_x,
    with g_n = C_ne g_e.

**TDCP (paper Eq. 8–10), by stochastic cloning.**  The time-differenced phase between
epochs k−1 and k,

    λ(φ_k − φ_{k−1}) = ρ_k − ρ_{k−1} + c δt_k − c δt_{k−1}
                        − c(δt^s_k − δt^s_{k−1}) − (I_k − I_{k−1}) + (T_k − T_{k−1}) + n′,

depends on the antenna position and the clock at *both* epochs.  The filter keeps a
copy (clone) of the errors (δr, δψ, c δt) of epoch k−1 right after its update, with
their cross-covariance to the filter states; the clone does not move during the
prediction (Φ = I on it) while the filter states do, so the cross-covariance carries
exactly how the errors at k relate to those at k−1, process noise included.  The
linearised measurement is then

    δz = H_k δx_k + H_{k−1} δx_clone,
    H_k:   POS g_n,k,  ATT l_n,k × g_n,k,  VEL g_n,k Δt_x,  CLK +1,
    H_{k−1}: CPOS −g_n,k−1,  CATT −(l_n,k−1 × g_n,k−1),  CCLK −1,

with g_n,k−1 the gradient at epoch k−1 (satellite and antenna of that epoch).  The
paper's form H = H†(∫Φ dt)Φ_{k−1,k} + H# is what this gives when δx_{k−1} is replaced
by Φ⁻¹ δx_k and the process noise over the interval is neglected: the lever-arm term
e_kᵀ Δl× of H# is the difference of the two attitude rows, and the clock-drift entry of
H† is the clock difference c δt_k − c δt_{k−1} expressed through the drift.  Cloning
keeps R diagonal (one TDCP per satellite, no shared epoch noise term is modelled), so
the scalar sequential update stays valid.

Tested against finite differences of the full nonlinear model (lever arm, attitude,
clock at both epochs): tests/unit/fusion/test_measurements.py.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from mavpost.fusion.states import ATT, CLK, DRIFT, POS, VEL, StateLayout

FloatArray = npt.NDArray[np.float64]

POS_0, VEL_0, ATT_0 = POS.start, VEL.start, ATT.start


def antenna_rows(g_e: FloatArray, C_ne: FloatArray, l_n: FloatArray, dt_x: float,
                 layout: StateLayout) -> FloatArray:
    """(S, m) error-state rows of measurements with antenna-position gradients g_e.

    Args:
        g_e: (S, 3) ∂z/∂r_a in ECEF; C_ne: (3, 3) ECEF → NED at the estimate;
        l_n: (3,) lever arm IMU → antenna in NED (Ĉ_nb l_ba_b), m;
        dt_x: time from the state's IMU sample to the measurement, s.
    Returns rows with POS, VEL, ATT and CLK (+1) set; m = layout.n_aug.
    """
    H = np.zeros((g_e.shape[0], layout.n_aug))
    antenna_rows_into(np.ascontiguousarray(g_e, dtype=np.float64), C_ne, l_n, dt_x, H)
    return H


def add_clone_rows(H: FloatArray, g_e_prev: FloatArray, C_ne_prev: FloatArray,
                   l_n_prev: FloatArray, layout: StateLayout) -> FloatArray:
    """Add the previous-epoch (clone) part of TDCP rows to ``H`` (in place; returned)."""
    clone_rows_into(np.ascontiguousarray(g_e_prev, dtype=np.float64), C_ne_prev, l_n_prev,
                    layout.n, H)
    return H


def velocity_rows(u_e: FloatArray, C_ne: FloatArray, v_lever_n: FloatArray,
                  layout: StateLayout, g_pos_e: FloatArray | None = None,
                  l_n: FloatArray | None = None) -> FloatArray:
    """(S, m) rows of range rates ρ̇ = u·(v_s − v_a) + c δḟ with the antenna velocity
    v_a = v + Ĉ(ω × l).

    ∂/∂δv = −u_n; ∂/∂δψ = v_lever_n × (−u_n) (since δ(Ĉ(ω×l)) = δψ × v_lever_n) plus,
    with ``g_pos_e`` = ∂ρ̇/∂r_a = −(I − u uᵀ)(v_s − v_a)/ρ (the line-of-sight rate),
    POS = g_pos_n and l_n × g_pos_n on ATT; clock drift +1.  The gyro-bias term of the
    lever-arm velocity (δb_g × l, below 1 mm/s) and the turn of v_n in ECEF with the
    NED frame (|v|/R ≈ 4e-6 m/s per metre of position error) are left out.
    """
    H = np.zeros((u_e.shape[0], layout.n_aug))
    gp = np.zeros_like(u_e) if g_pos_e is None else g_pos_e
    ln = np.zeros(3) if l_n is None else l_n
    velocity_rows_into(np.ascontiguousarray(-u_e, dtype=np.float64), C_ne, v_lever_n,
                       np.ascontiguousarray(gp, dtype=np.float64),
                       np.asarray(ln, dtype=np.float64), H)
    return H


# --- compiled forms (the filter's per-epoch kernel calls these) --------------------------


@njit(cache=True)
def _rot_cross(C: np.ndarray, g: np.ndarray, j: int, lv: np.ndarray, out: np.ndarray,
               ) -> None:
    """out[0:3] = C g[j] (NED gradient); out[3:6] = lv × out[0:3]."""
    for i in range(3):
        out[i] = C[i, 0] * g[j, 0] + C[i, 1] * g[j, 1] + C[i, 2] * g[j, 2]
    out[3] = lv[1] * out[2] - lv[2] * out[1]
    out[4] = lv[2] * out[0] - lv[0] * out[2]
    out[5] = lv[0] * out[1] - lv[1] * out[0]


@njit(cache=True)
def antenna_rows_into(g_e: np.ndarray, C_ne: np.ndarray, l_n: np.ndarray, dt_x: float,
                      H: np.ndarray) -> None:
    """Compiled :func:`antenna_rows`: sets POS, VEL, ATT and CLK of rows H (S, m)."""
    tmp = np.empty(6)
    for j in range(g_e.shape[0]):
        _rot_cross(C_ne, g_e, j, l_n, tmp)
        for i in range(3):
            H[j, POS_0 + i] = tmp[i]
            H[j, VEL_0 + i] = tmp[i] * dt_x
            H[j, ATT_0 + i] = tmp[3 + i]
        H[j, CLK] = 1.0


@njit(cache=True)
def clone_rows_into(g_e_prev: np.ndarray, C_ne_prev: np.ndarray, l_n_prev: np.ndarray,
                    n: int, H: np.ndarray) -> None:
    """Compiled :func:`add_clone_rows` (``n`` filter states before the clone)."""
    tmp = np.empty(6)
    for j in range(g_e_prev.shape[0]):
        _rot_cross(C_ne_prev, g_e_prev, j, l_n_prev, tmp)
        for i in range(3):
            H[j, n + i] = -tmp[i]
            H[j, n + 3 + i] = -tmp[3 + i]
        H[j, n + 6] = -1.0


@njit(cache=True)
def velocity_rows_into(g_v_e: np.ndarray, C_ne: np.ndarray, v_lever_n: np.ndarray,
                       g_pos_e: np.ndarray, l_n: np.ndarray, H: np.ndarray) -> None:
    """Compiled :func:`velocity_rows` with g_v_e = ∂ρ̇/∂v_a (= −u) and g_pos_e =
    ∂ρ̇/∂r_a (zeros to leave the position rows out)."""
    tmp = np.empty(6)
    for j in range(g_v_e.shape[0]):
        _rot_cross(C_ne, g_v_e, j, v_lever_n, tmp)
        for i in range(3):
            H[j, VEL_0 + i] = tmp[i]
            H[j, ATT_0 + i] = tmp[3 + i]
        _rot_cross(C_ne, g_pos_e, j, l_n, tmp)
        for i in range(3):
            H[j, POS_0 + i] = tmp[i]
            H[j, ATT_0 + i] += tmp[3 + i]
        H[j, DRIFT] = 1.0


__all__ = ["add_clone_rows", "antenna_rows", "antenna_rows_into", "clone_rows_into",
           "velocity_rows", "velocity_rows_into"]
