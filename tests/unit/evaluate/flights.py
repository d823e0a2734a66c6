"""Constructed flights with known answers for the evaluation and report tests."""

from __future__ import annotations

import numpy as np

from mavpost.geo.rotations import C_from_euler, euler_from_C
from mavpost.geo.wgs84 import meridian_radius, transverse_radius
from mavpost.log import NAV_SOLUTION, NavSolution

LAT0, LON0, H0 = np.radians(52.3), np.radians(10.5), 100.0
T0 = 1.4e9


def circle(t: np.ndarray, *, radius: float = 200.0, omega: float = 0.1, bank: float = 0.4,
           name: str = "sol", point: str = "body", dt: float = 0.0,
           C_br: np.ndarray | None = None) -> NavSolution:
    """A level circle flown at rate ω (positions, velocities and attitude consistent),
    sampled at t − dt (so the stamps are late by dt); attitude is C_nb C_br."""
    tt = t - dt - T0
    psi = omega * tt
    n, e = radius * np.sin(psi), radius * (1 - np.cos(psi))
    vn, ve = radius * omega * np.cos(psi), radius * omega * np.sin(psi)
    C = C_from_euler(np.full_like(tt, bank), np.full_like(tt, 0.05), psi)
    if C_br is not None:
        C = C @ C_br
    r, p, y = euler_from_C(C)
    tab = NAV_SOLUTION.make({
        "t_gps_s": t, "lat_rad": LAT0 + n / (meridian_radius(LAT0) + H0),
        "lon_rad": LON0 + e / ((transverse_radius(LAT0) + H0) * np.cos(LAT0)),
        "h_m": np.full_like(tt, H0), "vn_mps": vn, "ve_mps": ve, "vd_mps": np.zeros_like(tt),
        "roll_rad": r, "pitch_rad": p, "yaw_rad": y})
    return NavSolution(tab, name=name, config={"point": point})
