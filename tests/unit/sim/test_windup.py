"""Carrier-phase wind-up (Wu et al. 1993) against its closed forms, and the broadcast
orbit/clock error process against its statistics."""

from __future__ import annotations

import numpy as np
import pytest

from mavpost.geo.frames import C_en, ecef_from_lla
from mavpost.geo.rotations import C_from_euler
from mavpost.sim.gnss_model import GnssConfig, orbit_clock_errors
from mavpost.sim.streams import child_rng
from mavpost.sim.windup import (
    phase_windup_cyc,
    receiver_axes_e,
    satellite_axes_e,
    sun_direction_e,
    windup_angle_cyc,
)

T0 = 1398778440.0  # 2024-05-03 13:34 GPST
LAT, LON = np.deg2rad(52.319), np.deg2rad(10.556)
R_RCV = ecef_from_lla(LAT, LON, 90.0)


def _satellites(n: int = 12, seed: int = 4) -> np.ndarray:
    """(n, 3) GPS-like satellite positions above the receiver (elevations 5–88°)."""
    rng = np.random.default_rng(seed)
    el = np.deg2rad(rng.uniform(5.0, 88.0, n))
    az = rng.uniform(0.0, 2.0 * np.pi, n)
    u_n = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)], -1)
    u_e = u_n @ C_en(LAT, LON).T
    # range to a 26 560 km orbit along u
    b = u_e @ R_RCV
    rho = -b + np.sqrt(b**2 - R_RCV @ R_RCV + 26.56e6**2)
    return R_RCV + rho[:, None] * u_e


def _windup(r_s: np.ndarray, C_nb: np.ndarray) -> np.ndarray:
    """Wind-up (cycles, wrapped) of every satellite for each attitude C_nb (N, 3, 3)."""
    k = R_RCV - r_s
    k /= np.linalg.norm(k, axis=1)[:, None]
    x_s, y_s = satellite_axes_e(r_s, sun_direction_e(np.array([T0]))[0])
    x_r, y_r = receiver_axes_e(C_nb, np.full(len(C_nb), LAT), np.full(len(C_nb), LON))
    return windup_angle_cyc(k[None], x_s[None], y_s[None], x_r[:, None], y_r[:, None])


def test_a_level_antenna_turning_winds_up_by_its_heading_for_every_satellite():
    """Closed form for a level antenna: the receiver's effective dipole is
    (1 + sin el)(sin(ψ − α) a + cos(ψ − α) b) in the plane across the line of sight, so
    the wind-up grows by exactly Δψ / 2π whatever the satellite's elevation and azimuth;
    turning right (ψ increasing) winds it up positively."""
    r_s = _satellites()
    psi = np.deg2rad(np.arange(0.0, 720.0, 5.0))
    C = C_from_euler(np.zeros_like(psi), np.zeros_like(psi), psi)
    w = np.unwrap(_windup(r_s, C), period=1.0, axis=0)
    np.testing.assert_allclose(w - w[:1], np.broadcast_to(psi[:, None] / (2 * np.pi), w.shape),
                               rtol=0, atol=1e-12)


def test_a_tilted_antenna_spun_about_its_boresight_winds_up_by_the_angle():
    """Banked 60° and pitched, turning about its own boresight: in the antenna's own
    frame this is the level case, so every satellite's wind-up grows by exactly ψ / 2π
    (one cycle per turn)."""
    r_s = _satellites(20)
    C0 = C_from_euler(np.deg2rad(60.0), np.deg2rad(10.0), np.deg2rad(30.0))
    psi = np.deg2rad(np.arange(0.0, 361.0, 2.0))
    C = C0 @ C_from_euler(np.zeros_like(psi), np.zeros_like(psi), psi)   # about body z
    w = np.unwrap(_windup(r_s, C), period=1.0, axis=0)
    np.testing.assert_allclose(w - w[:1], np.broadcast_to(psi[:, None] / (2 * np.pi), w.shape),
                               rtol=0, atol=1e-9)


def test_a_banked_turn_winds_up_one_cycle_per_circle_but_not_uniformly():
    """A 60° banked turn rotates the tilted antenna about the local vertical: over a
    full circle every satellite that stays above the antenna's horizon gains exactly
    one cycle, but within the circle the wind-up departs from ψ / 2π (the differential
    part, which depends on each satellite's direction)."""
    r_s = _satellites(24, seed=9)
    psi = np.deg2rad(np.arange(0.0, 361.0, 1.0))
    C = C_from_euler(np.full_like(psi, np.deg2rad(60.0)), np.zeros_like(psi), psi)
    u = (r_s - R_RCV) / np.linalg.norm(r_s - R_RCV, axis=1)[:, None]
    boresight = np.einsum("ij,njk,k->ni", C_en(LAT, LON), C, np.array([0.0, 0.0, -1.0]))
    above = (boresight @ u.T > np.sin(np.deg2rad(10.0))).all(axis=0)
    assert above.sum() >= 3
    w = np.unwrap(_windup(r_s[above], C), period=1.0, axis=0)
    np.testing.assert_allclose(w[-1] - w[0], np.ones(above.sum()), rtol=0, atol=1e-9)
    dev = (w - w[:1]) - psi[:, None] / (2 * np.pi)
    assert np.abs(dev).max() > 0.01


def test_the_differential_term_matches_the_closed_form_for_a_level_antenna():
    """Between two satellites, a level antenna's wind-up differs by the difference of
    their azimuths / 2π plus that of their satellite-side terms (the antenna part is
    ψ − α): turning the antenna leaves it unchanged."""
    r_s = _satellites(8)
    psi = np.deg2rad(np.array([0.0, 37.0, 123.0, 250.0]))
    C = C_from_euler(np.zeros(4), np.zeros(4), psi)
    w = _windup(r_s, C)
    diff = w - w[:, :1]
    d = diff - diff[:1]
    np.testing.assert_allclose(d - np.round(d), 0.0, atol=1e-12)


def test_windup_on_a_grid_is_continuous_and_starts_within_half_a_cycle():
    r_s = _satellites(5)
    n = 200
    psi = np.deg2rad(np.linspace(0.0, 3 * 360.0, n))              # three right turns
    C = C_from_euler(np.zeros(n), np.zeros(n), psi)
    w = phase_windup_cyc(np.broadcast_to(r_s, (n, *r_s.shape)), np.tile(R_RCV, (n, 1)),
                         np.full(n, T0), C, np.full(n, LAT), np.full(n, LON))
    assert np.all(np.abs(w[0]) <= 0.5)
    np.testing.assert_allclose(w[-1] - w[0], 3.0, atol=1e-9)
    assert np.abs(np.diff(w, axis=0)).max() < 0.05


def test_sun_direction_is_the_almanacs():
    """2024-03-20 03:06 UTC is the March equinox: the Sun on the equator (declination
    0 within 0.05°); at 12:00 UTC on 2024-06-20 it is near 23.44° N and near the
    meridian of 1.8° E (the equation of time then is −1.7 min)."""
    from mavpost.geo.time import gps_seconds

    eq = sun_direction_e(np.array([gps_seconds(2024, 3, 20, 3, 6) + 18.0]))[0]
    assert np.rad2deg(np.arcsin(eq[2])) == pytest.approx(0.0, abs=0.05)
    s = sun_direction_e(np.array([gps_seconds(2024, 6, 20, 12, 0) + 18.0]))[0]
    assert np.rad2deg(np.arcsin(s[2])) == pytest.approx(23.44, abs=0.05)
    assert np.rad2deg(np.arctan2(s[1], s[0])) == pytest.approx(0.4, abs=0.3)


def test_orbit_and_clock_errors_have_the_spec_sisre_and_correlation_time():
    """Radial, along, cross and clock parts are first-order Gauss-Markov with τ = 1 h;
    together their SISRE has an rms of 0.6 m, and each part's autocorrelation at one τ
    is e⁻¹.  Estimated on 64 satellites over 6 days (independent of the simulator: numpy
    moments of the knot samples)."""
    cfg = GnssConfig()
    err = orbit_clock_errors(0.0, 6 * 86400.0, 64, cfg, child_rng(11, "gnss"))
    rms = np.sqrt(np.mean(err.sisre_m() ** 2))
    assert rms == pytest.approx(0.6, rel=0.05)
    lag = round(cfg.sisre_tau_s / (err.t_gps_s[1] - err.t_gps_s[0]))
    comps = [err.rac_m[..., 0], err.rac_m[..., 1], err.rac_m[..., 2], err.clk_m]
    for x in comps:
        rho = np.mean(x[lag:] * x[:-lag]) / np.mean(x * x)
        assert rho == pytest.approx(np.exp(-1.0), abs=0.06)
    # along/cross three times the radial, the clock as the radial
    sig = [np.sqrt(np.mean(x**2)) for x in comps]
    assert sig[1] / sig[0] == pytest.approx(3.0, rel=0.1)
    assert sig[3] / sig[0] == pytest.approx(1.0, rel=0.1)
    # the spline through the knots is smooth: the second difference of the error over
    # 0.25 s epochs stays < 0.3 mm (a first-order process there would step by ~7 mm)
    t = np.arange(1000.0, 1300.0, 0.25)
    rac, clk = err.at(t)
    for x in (rac[:, :, 0], rac[:, :, 1], clk):
        assert np.abs(np.diff(x, 2, axis=0)).max() < 3e-4
