"""The layer's range model against independent formulations (house rule: one model,
checked; the per-epoch H against finite differences is in test_layer.py)."""

from __future__ import annotations

import numpy as np

from mavpost.gnss.ephemeris import geometric_range, satellite_states, transmit_states
from mavpost.gnss.models import range_kernel, range_rate_kernel
from tests.unit.gnss import synth

GPS = synth.constellation("G")
T0 = float(GPS["t_toe_s"].iloc[0])


def _states() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sats = GPS["sat"].to_numpy()
    rec = satellite_states(GPS, sats, T0, synth.R_TRUE)
    rho = np.linalg.norm(rec.r_e_m - synth.R_TRUE, axis=1)
    tx = transmit_states(GPS, sats, T0, rho + 299792458.0 * (0.0 - rec.clk_s))
    return tx.r_e_m, tx.v_e_mps, rho


def test_range_kernel_is_the_public_range_and_its_gradient() -> None:
    rs, _, _ = _states()
    rr = np.tile(np.asarray(synth.R_TRUE, dtype=np.float64).reshape(3), (len(rs), 1))
    rho, g = range_kernel(np.ascontiguousarray(rs), rr)
    np.testing.assert_allclose(rho, geometric_range(rs, rr), rtol=0, atol=1e-6)
    fd = np.column_stack([(geometric_range(rs, rr + e) - geometric_range(rs, rr - e)) / 2.0
                          for e in np.eye(3)])
    np.testing.assert_allclose(g, fd, atol=1e-8)


def test_transmission_frame_range_equals_the_reception_frame_range() -> None:
    """ρ with first-order Sagnac on states at transmission (from the pseudorange) equals
    the exact light-time solution in the reception frame to well below a millimetre."""
    rs, _, rho_rx = _states()
    rr = np.tile(np.asarray(synth.R_TRUE, dtype=np.float64).reshape(3), (len(rs), 1))
    rho, _ = range_kernel(np.ascontiguousarray(rs), rr)
    ok = np.isfinite(rho_rx)
    assert ok.sum() > 20
    np.testing.assert_allclose(rho[ok], rho_rx[ok], rtol=0, atol=5e-4)


def test_range_rate_is_the_time_derivative_of_the_range() -> None:
    """ρ̇ from the kernel against a central difference of ρ along the satellite's and a
    moving receiver's motion (1 s steps; satellite acceleration makes it ≈ 1e-4 m/s)."""
    rs, vs, _ = _states()
    n = len(rs)
    r0 = np.tile(np.asarray(synth.R_TRUE, dtype=np.float64).reshape(3), (n, 1))
    v_r = np.tile([25.0, -10.0, 3.0], (n, 1))
    rate, _, _ = range_rate_kernel(np.ascontiguousarray(rs), np.ascontiguousarray(vs), r0, v_r)
    h = 0.5
    rp, _ = range_kernel(np.ascontiguousarray(rs + h * vs), r0 + h * v_r)
    rm, _ = range_kernel(np.ascontiguousarray(rs - h * vs), r0 - h * v_r)
    np.testing.assert_allclose(rate, (rp - rm) / (2 * h), atol=1e-3)
