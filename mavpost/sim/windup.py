"""Carrier-phase wind-up of a right-hand circularly polarised (RHCP) signal (Wu et al. 1993).

The phase an RHCP antenna measures depends on the orientation of the transmitting and
the receiving antenna about the line of sight: turning the receiving antenna once about
its boresight adds one cycle to every satellite's phase.  With k the unit vector from the
satellite to the receiver, (x', y') the satellite antenna's axes and (x, y) the receiving
antenna's (both in one frame, here ECEF), the effective dipoles are

    D' = x' − k (k·x') − k × y'        (satellite)
    D  = x  − k (k·x)  + k × y         (receiver)

and the wind-up is ΔΦ = sign(k · (D' × D)) · arccos(D'·D / (|D'| |D|)) (computed as
atan2(k · (D' × D), D'·D), the same angle: both dipoles are perpendicular to k), made continuous
over time (:func:`phase_windup_cyc` unwraps it along each satellite's epochs).  It is
written here in cycles, w = ΔΦ / 2π, and the simulator adds it to the carrier phase:
Φ = (ρ + …) / λ + N + w (a processor subtracts w).  Convention check: a level antenna
turning right by ψ (heading increasing) under a satellite at its zenith sees w grow by
ψ / 2π; one full turn about the boresight adds exactly one cycle for any satellite in
view.

Antenna frames.
* Receiver (a): the patch on top of the fuselage, x_a = x_b (forward), y_a = −y_b
  (left), z_a = −z_b (boresight up): level and heading north this is Wu's (north, west,
  up) station antenna.
* Satellite: the nominal yaw-steering attitude of a GPS satellite, z_s towards the
  Earth's centre, y_s = (z_s × e_sun) / |z_s × e_sun| (the solar-panel axis), x_s =
  y_s × z_s.  Yaw manoeuvres near noon/midnight and in eclipse are not modelled.
  The Sun's direction comes from the low-precision solar coordinates of the
  Astronomical Almanac (about 0.01°; the wind-up needs only the yaw axis).

Written here because no maintained Python library computes it for a moving receiver
(RTKLIB's is C, for static or yaw-only receivers).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from mavpost.geo.frames import C_en
from mavpost.geo.time import utc_from_gps

FloatArray = npt.NDArray[np.float64]

_JD_GPS_EPOCH = 2444244.5
"""Julian date of the GPS time origin, 1980-01-06 00:00 UTC."""
_DEG = np.pi / 180.0


def sun_direction_e(t_gps_s: npt.ArrayLike) -> FloatArray:
    """(N, 3) unit vector from the Earth's centre to the Sun, ECEF (about 0.01°).

    Low-precision formula of the Astronomical Almanac (ecliptic longitude from the mean
    longitude and anomaly), rotated to ECEF by the Greenwich mean sidereal angle (UT1
    taken as UTC; polar motion and nutation neglected).
    """
    t = np.atleast_1d(np.asarray(t_gps_s, dtype=np.float64))
    n = _JD_GPS_EPOCH + np.asarray(utc_from_gps(t), dtype=np.float64) / 86400.0 - 2451545.0
    mean_lon = (280.460 + 0.9856474 * n) * _DEG
    anomaly = (357.528 + 0.9856003 * n) * _DEG
    lam = mean_lon + (1.915 * np.sin(anomaly) + 0.020 * np.sin(2.0 * anomaly)) * _DEG
    eps = (23.439 - 4e-7 * n) * _DEG
    u_i = np.stack([np.cos(lam), np.cos(eps) * np.sin(lam), np.sin(eps) * np.sin(lam)], -1)
    gmst = np.mod(280.46061837 + 360.98564736629 * n, 360.0) * _DEG
    c, s = np.cos(gmst), np.sin(gmst)
    return np.stack([c * u_i[:, 0] + s * u_i[:, 1], -s * u_i[:, 0] + c * u_i[:, 1],
                     u_i[:, 2]], -1)


def satellite_axes_e(r_s_e_m: npt.ArrayLike, sun_e: npt.ArrayLike
                     ) -> tuple[FloatArray, FloatArray]:
    """Nominal yaw-steering antenna axes (x_s, y_s) of satellites, ECEF unit vectors.

    Args:
        r_s_e_m: (..., 3) satellite positions, ECEF, m.
        sun_e: (..., 3) unit Sun direction, ECEF (broadcastable to ``r_s_e_m``).
    """
    r = np.asarray(r_s_e_m, dtype=np.float64)
    z = -r / np.linalg.norm(r, axis=-1, keepdims=True)
    y = np.cross(z, np.broadcast_to(sun_e, r.shape))
    y = y / np.linalg.norm(y, axis=-1, keepdims=True)
    return np.cross(y, z), y


def receiver_axes_e(C_nb: npt.ArrayLike, lat_rad: npt.ArrayLike,
                    lon_rad: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(E, 3) receiving antenna axes x_a = x_b, y_a = −y_b in ECEF for attitudes C_nb."""
    C_eb = np.einsum("eij,ejk->eik", C_en(lat_rad, lon_rad), np.asarray(C_nb, np.float64))
    return C_eb[:, :, 0].copy(), -C_eb[:, :, 1]


def windup_angle_cyc(k: npt.ArrayLike, x_s: npt.ArrayLike, y_s: npt.ArrayLike,
                     x_r: npt.ArrayLike, y_r: npt.ArrayLike) -> FloatArray:
    """Wu's wind-up angle in cycles, within (−0.5, 0.5], for unit vectors (..., 3).

    Args:
        k: unit line of sight from the satellite to the receiver.
        x_s, y_s: satellite antenna axes.  x_r, y_r: receiving antenna axes.
    """
    k = np.asarray(k, dtype=np.float64)
    x_s, y_s = np.asarray(x_s, dtype=np.float64), np.asarray(y_s, dtype=np.float64)
    x_r, y_r = np.asarray(x_r, dtype=np.float64), np.asarray(y_r, dtype=np.float64)
    d_s = x_s - k * np.sum(k * x_s, axis=-1, keepdims=True) - np.cross(k, y_s)
    d_r = x_r - k * np.sum(k * x_r, axis=-1, keepdims=True) + np.cross(k, y_r)
    # Both dipoles are perpendicular to k, so D' × D is along k and Wu's signed arccos
    # is atan2(k·(D' × D), D'·D), which is well conditioned at every angle.
    sin_p = np.sum(k * np.cross(d_s, d_r), axis=-1)
    cos_p = np.sum(d_s * d_r, axis=-1)
    return np.arctan2(sin_p, cos_p) / (2.0 * np.pi)


def phase_windup_cyc(r_s_e_m: npt.ArrayLike, r_a_e_m: npt.ArrayLike, t_gps_s: npt.ArrayLike,
                     C_nb: npt.ArrayLike, lat_rad: npt.ArrayLike,
                     lon_rad: npt.ArrayLike) -> FloatArray:
    """Continuous wind-up, cycles, on an (E, S) epoch × satellite grid.

    Args:
        r_s_e_m: (E, S, 3) satellite positions at transmission, ECEF, m (NaN: none).
        r_a_e_m: (E, 3) antenna positions at reception, ECEF, m.
        t_gps_s: (E,) reception times (for the Sun's direction).
        C_nb: (E, 3, 3) body (antenna) attitude; lat_rad, lon_rad: (E,) position.
    Returns:
        (E, S) wind-up, unwrapped along the epochs of each satellite (the epochs must be
        close enough that it changes by < 0.5 cycle between them); its first finite
        value per satellite lies in (−0.5, 0.5].  NaN where there is no satellite.
    """
    r_s = np.asarray(r_s_e_m, dtype=np.float64)
    d = np.asarray(r_a_e_m, dtype=np.float64)[:, None, :] - r_s
    k = d / np.linalg.norm(d, axis=-1, keepdims=True)
    x_s, y_s = satellite_axes_e(r_s, sun_direction_e(t_gps_s)[:, None, :])
    x_r, y_r = receiver_axes_e(C_nb, lat_rad, lon_rad)
    w = windup_angle_cyc(k, x_s, y_s, x_r[:, None, :], y_r[:, None, :])
    out = np.full(w.shape, np.nan)
    for j in range(w.shape[1]):
        ok = np.isfinite(w[:, j])
        if ok.any():
            out[ok, j] = np.unwrap(w[ok, j], period=1.0)
    return out
