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

from mavpost.fusion.states import ATT, CLK, DRIFT, POS, VEL, StateLayout

FloatArray = npt.NDArray[np.float64]


def antenna_rows(g_e: FloatArray, C_ne: FloatArray, l_n: FloatArray, dt_x: float,
                 layout: StateLayout) -> FloatArray:
    """(S, m) error-state rows of measurements with antenna-position gradients g_e.

    Args:
        g_e: (S, 3) ∂z/∂r_a in ECEF; C_ne: (3, 3) ECEF → NED at the estimate;
        l_n: (3,) lever arm IMU → antenna in NED (Ĉ_nb l_ba_b), m;
        dt_x: time from the state's IMU sample to the measurement, s.
    Returns rows with POS, VEL, ATT and CLK (+1) set; m = layout.n_aug.
    """
    g_n = g_e @ C_ne.T
    H = np.zeros((g_e.shape[0], layout.n_aug))
    H[:, POS] = g_n
    H[:, VEL] = g_n * dt_x
    H[:, ATT] = np.cross(l_n, g_n)
    H[:, CLK] = 1.0
    return H


def add_clone_rows(H: FloatArray, g_e_prev: FloatArray, C_ne_prev: FloatArray,
                   l_n_prev: FloatArray, layout: StateLayout) -> FloatArray:
    """Add the previous-epoch (clone) part of TDCP rows to ``H`` (in place; returned)."""
    g_n = g_e_prev @ C_ne_prev.T
    H[:, layout.cpos] = -g_n
    H[:, layout.catt] = -np.cross(l_n_prev, g_n)
    H[:, layout.cclk] = -1.0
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
    g_n = -(u_e @ C_ne.T)
    H = np.zeros((u_e.shape[0], layout.n_aug))
    H[:, VEL] = g_n
    H[:, ATT] = np.cross(v_lever_n, g_n)
    if g_pos_e is not None and l_n is not None:
        gp = g_pos_e @ C_ne.T
        H[:, POS] = gp
        H[:, ATT] += np.cross(l_n, gp)
    H[:, DRIFT] = 1.0
    return H
