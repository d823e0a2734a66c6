"""Carrier-phase wind-up of a right-hand circularly polarised antenna (Wu et al. 1993).

The phase of an RHCP signal depends on the relative orientation of the transmitting and
receiving antennas: turning the receiving antenna once about its boresight adds one
cycle to every satellite's phase.  A fixed-wing UAV in a 60° turn turns its antenna a
full circle every ≈ 9 s, i.e. ≈ 0.11 cycle (2 cm at L1) per 1 s interval — a TDCP
velocity error of 2 cm/s if left out.

Model (Wu, Wu, Hajj, Bertiger & Lichten 1993, Manuscripta Geodaetica 18; as in Kouba's
PPP guide): with k̂ the unit vector satellite → receiver, (x̂_s, ŷ_s) the satellite's
dipole axes and (x̂_r, ŷ_r) the receiver's,

    D_s = x̂_s − k̂ (k̂·x̂_s) − k̂ × ŷ_s,     D_r = x̂_r − k̂ (k̂·x̂_r) + k̂ × ŷ_r,
    Δφ = sign(k̂ · (D_s × D_r)) arccos(D_s·D_r / |D_s||D_r|),

and the wind-up w = Δφ/2π + N cycles, N keeping w continuous along a track.  The
predicted phase *includes* +w (the measured phase grows by w): a model adds λ·w.

Receiver antenna frame a: boresight up along −z_b of the airframe (body x forward,
y right, z down), x_a = x_b, y_a = −y_b (so x_a, y_a, boresight are right-handed);
an antenna mounted otherwise passes its own ``C_ba``.  Satellite frame: nominal yaw
steering (z toward the Earth's centre, y = z × sun direction normalised, x = y × z),
with a low-precision Sun position (Montenbruck & Gill 2000, §3.3.2; ≈ 0.01°) — the
satellite part changes slowly and cancels almost completely in time differences over
seconds; eclipse-season yaw manoeuvres are not modelled.

Written here: no maintained Python package computes wind-up for a rotating receiver.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from mavpost.geo.time import utc_from_gps

FloatArray = npt.NDArray[np.float64]

C_BA_UP = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
"""C_ba of an antenna with boresight −z_b (up when level): x_a = x_b, y_a = −y_b."""

_J2000_GPS_S = 630763148.816  # 2000-01-01 12:00 TT in GPS seconds (TT − GPS = 51.184 s)
_AU_M = 149.597870e9
_JD_GPS_EPOCH = 2444244.5  # Julian date of 1980-01-06 00:00 UTC


def sun_position_e(t_gps_s: npt.ArrayLike) -> FloatArray:
    """(N, 3) low-precision Sun position, ECEF, m (Montenbruck & Gill §3.3.2 + GMST).

    The Sun's ecliptic coordinates take Terrestrial Time; the Earth's rotation angle
    (GMST) takes Universal Time (UT1 ≈ UTC, from the GPS time minus the leap seconds).
    Taking TT for both would turn the Earth 69 s too far (0.29°) in 2026; the
    longitude is referred to the equinox of date (precession added)."""
    t = np.atleast_1d(np.asarray(t_gps_s, dtype=np.float64))
    d = (t - _J2000_GPS_S) / 86400.0
    d_ut = _JD_GPS_EPOCH + np.asarray(utc_from_gps(t), dtype=np.float64) / 86400.0 - 2451545.0
    tc = d / 36525.0
    m = np.deg2rad(357.5256 + 35999.049 * tc)
    # ecliptic longitude, J2000 equinox, + 1.3972° per century of precession to the
    # equinox of date that GMST refers to (0.36° in 2026)
    lam = np.deg2rad(282.9400 + 1.3972 * tc) + m + np.deg2rad(
        (6892.0 * np.sin(m) + 72.0 * np.sin(2 * m)) / 3600.0)
    r = (149.619 - 2.499 * np.cos(m) - 0.021 * np.cos(2 * m)) * 1e9
    eps = np.deg2rad(23.43929111)
    x = r * np.cos(lam)
    y = r * np.sin(lam) * np.cos(eps)
    z = r * np.sin(lam) * np.sin(eps)
    gmst = np.deg2rad(np.mod(280.46061837 + 360.98564736629 * d_ut, 360.0))
    c, s = np.cos(gmst), np.sin(gmst)
    return np.stack([c * x + s * y, -s * x + c * y, z], axis=-1)


def satellite_axes(r_s_e_m: npt.ArrayLike, r_sun_e_m: npt.ArrayLike) -> tuple[FloatArray,
                                                                              FloatArray]:
    """(N, 3) x̂_s and ŷ_s of nominally yaw-steered satellites, ECEF."""
    rs = np.atleast_2d(np.asarray(r_s_e_m, dtype=np.float64))
    ez = -rs / np.linalg.norm(rs, axis=-1, keepdims=True)
    to_sun = np.atleast_2d(np.asarray(r_sun_e_m, dtype=np.float64)) - rs
    ey = np.cross(ez, to_sun)
    ey /= np.linalg.norm(ey, axis=-1, keepdims=True)
    return np.cross(ey, ez), ey


@njit(cache=True, error_model="numpy")
def _windup_one(r_a: FloatArray, C_ea: FloatArray, r_s: FloatArray, x_s: FloatArray,
                y_s: FloatArray) -> float:
    """Wind-up of one row in (−½, ½], cycles (Wu et al. 1993, the module docstring):
    antenna at ``r_a`` (3,) with axes ``C_ea`` (3, 3), satellite at ``r_s`` (3,) with
    dipole axes ``x_s, y_s`` (3,), ECEF.  The one implementation of the angle (no
    temporary arrays: a compiled filter calls it per satellite)."""
    k0, k1, k2 = r_a[0] - r_s[0], r_a[1] - r_s[1], r_a[2] - r_s[2]
    kn = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
    k0, k1, k2 = k0 / kn, k1 / kn, k2 / kn
    xr0, xr1, xr2 = C_ea[0, 0], C_ea[1, 0], C_ea[2, 0]
    yr0, yr1, yr2 = C_ea[0, 1], C_ea[1, 1], C_ea[2, 1]
    kx = k0 * x_s[0] + k1 * x_s[1] + k2 * x_s[2]
    krx = k0 * xr0 + k1 * xr1 + k2 * xr2
    # D_s = x_s − k (k·x_s) − k × y_s,  D_r = x_r − k (k·x_r) + k × y_r
    ds0 = x_s[0] - k0 * kx - (k1 * y_s[2] - k2 * y_s[1])
    ds1 = x_s[1] - k1 * kx - (k2 * y_s[0] - k0 * y_s[2])
    ds2 = x_s[2] - k2 * kx - (k0 * y_s[1] - k1 * y_s[0])
    dr0 = xr0 - k0 * krx + (k1 * yr2 - k2 * yr1)
    dr1 = xr1 - k1 * krx + (k2 * yr0 - k0 * yr2)
    dr2 = xr2 - k2 * krx + (k0 * yr1 - k1 * yr0)
    cosang = (ds0 * dr0 + ds1 * dr1 + ds2 * dr2) / (
        math.sqrt(ds0 * ds0 + ds1 * ds1 + ds2 * ds2)
        * math.sqrt(dr0 * dr0 + dr1 * dr1 + dr2 * dr2))
    zeta = (k0 * (ds1 * dr2 - ds2 * dr1) + k1 * (ds2 * dr0 - ds0 * dr2)
            + k2 * (ds0 * dr1 - ds1 * dr0))
    ang = math.acos(min(1.0, max(-1.0, cosang))) / (2.0 * math.pi)
    return ang if zeta > 0.0 else (-ang if zeta < 0.0 else 0.0)


@njit(cache=True, error_model="numpy")
def windup_rows_kernel(r_a_e_m: FloatArray, C_ea: FloatArray, r_s_e_m: FloatArray,
                       x_s_e: FloatArray, y_s_e: FloatArray) -> FloatArray:
    """(N,) wind-up of each row in (−½, ½], cycles: antenna at ``r_a_e_m`` (N, 3) with
    axes ``C_ea`` (N, 3, 3), satellite at ``r_s_e_m`` (N, 3) with axes ``x_s_e``,
    ``y_s_e`` (N, 3) (:func:`satellite_axes`); all ECEF, m."""
    n = r_s_e_m.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = _windup_one(r_a_e_m[i], C_ea[i], r_s_e_m[i], x_s_e[i], y_s_e[i])
    return out


@njit(cache=True, error_model="numpy")
def windup_change_kernel(r_a0_e_m: FloatArray, C_ea0: FloatArray, r_a1_e_m: FloatArray,
                         C_ea1: FloatArray, r_s0_e_m: FloatArray, x_s0_e: FloatArray,
                         y_s0_e: FloatArray, r_s1_e_m: FloatArray, x_s1_e: FloatArray,
                         y_s1_e: FloatArray) -> FloatArray:
    """(n,) wind-up change w₁ − w₀ of one interval's n satellites, cycles, in (−½, ½].

    For a compiled filter loop: one antenna position (3,) and attitude ``C_ea`` (3, 3)
    (antenna → ECEF, e.g. :func:`antenna_axes_e`) at each epoch; the satellites'
    positions at transmission (n, 3) and dipole axes (n, 3) at each epoch (the
    :class:`~mavpost.gnss.models.TdcpRows` fields ``r_s0_e_m``, ``x_s0_e`` …).
    A TDCP model adds λ (w₁ − w₀) to the predicted phase change.  Valid while the
    antenna turns less than half a turn about a line of sight within the interval.
    """
    n = r_s0_e_m.shape[0]
    out = np.empty(n)
    for i in range(n):
        d = (_windup_one(r_a1_e_m, C_ea1, r_s1_e_m[i], x_s1_e[i], y_s1_e[i])
             - _windup_one(r_a0_e_m, C_ea0, r_s0_e_m[i], x_s0_e[i], y_s0_e[i]))
        out[i] = d - math.ceil(d - 0.5)
    return out


@njit(cache=True, error_model="numpy")
def antenna_axes_e(C_ne: FloatArray, C_nb: FloatArray, C_ba: FloatArray) -> FloatArray:
    """(3, 3) C_ea = C_neᵀ C_nb C_ba: antenna axes in ECEF from the NED frame at the
    antenna (``C_ne``: ECEF → NED), the attitude ``C_nb`` (body → NED) and the
    antenna's mounting ``C_ba`` (antenna → body, e.g. :data:`C_BA_UP`)."""
    return C_ne.T @ (C_nb @ C_ba)


def windup_cycles(r_a_e_m: npt.ArrayLike, C_ea: npt.ArrayLike, r_s_e_m: npt.ArrayLike,
                  t_gps_s: npt.ArrayLike, previous_cyc: npt.ArrayLike | None = None
                  ) -> FloatArray:
    """Phase wind-up of each row, cycles, continuous with ``previous_cyc``.

    Args:
        r_a_e_m: (N, 3) or (3,) receiver antenna ECEF position, m.
        C_ea: (N, 3, 3) or (3, 3) antenna frame → ECEF (e.g. ``C_eb @ C_BA_UP``).
        r_s_e_m: (N, 3) satellite ECEF positions, m.
        t_gps_s: (N,) or scalar times (for the Sun), GPS s.
        previous_cyc: (N,) the wind-up of the same satellites at the previous epoch
            (NaN: a new track), or None: the result lies in (−½, ½].
    Returns:
        (N,) wind-up w, cycles (a phase model adds λ·w).
    """
    rs = np.ascontiguousarray(np.atleast_2d(np.asarray(r_s_e_m, dtype=np.float64)))
    n = rs.shape[0]
    ra = np.ascontiguousarray(np.broadcast_to(np.asarray(r_a_e_m, dtype=np.float64), (n, 3)))
    cea = np.ascontiguousarray(np.broadcast_to(np.asarray(C_ea, dtype=np.float64), (n, 3, 3)))
    t = np.broadcast_to(np.asarray(t_gps_s, dtype=np.float64), (n,))
    xs, ys = satellite_axes(rs, sun_position_e(t))
    frac = windup_rows_kernel(ra, cea, rs, np.ascontiguousarray(xs), np.ascontiguousarray(ys))
    if previous_cyc is None:
        return np.asarray(frac)
    prev = np.broadcast_to(np.asarray(previous_cyc, dtype=np.float64), (n,))
    whole = np.where(np.isfinite(prev), np.round(prev - frac), 0.0)
    return np.asarray(frac + whole)


def windup_track(r_a_e_m: npt.ArrayLike, C_ea: npt.ArrayLike, r_s_e_m: npt.ArrayLike,
                 t_gps_s: npt.ArrayLike) -> FloatArray:
    """(N,) continuous wind-up of one satellite along N consecutive epochs, cycles
    (starting in (−½, ½]); arguments as :func:`windup_cycles`, one row per epoch."""
    w = windup_cycles(r_a_e_m, C_ea, r_s_e_m, t_gps_s)
    return np.asarray(w + np.concatenate([[0.0], np.cumsum(np.round(-np.diff(w)))]))


def windup_change_cycles(r_a0_e_m: npt.ArrayLike, C_ea0: npt.ArrayLike,
                         r_s0_e_m: npt.ArrayLike, t0_gps_s: npt.ArrayLike,
                         r_a1_e_m: npt.ArrayLike, C_ea1: npt.ArrayLike,
                         r_s1_e_m: npt.ArrayLike, t1_gps_s: npt.ArrayLike) -> FloatArray:
    """(N,) wind-up change w₁ − w₀ over one interval of each row, cycles, in (−½, ½].

    What a TDCP model adds (× λ).  It needs no state: each interval is computed from its
    own two epochs, so a satellite that comes back after a tracking gap starts afresh
    (the whole turns made during the gap are unknown and, in the phase, part of the new
    ambiguity).  Valid while the antenna turns less than half a turn about the line of
    sight within the interval (a 60° turn: 0.11 turn/s, so intervals up to ≈ 4 s).
    Arguments as :func:`windup_cycles` at epochs 0 and 1.
    """
    w0 = windup_cycles(r_a0_e_m, C_ea0, r_s0_e_m, t0_gps_s)
    w1 = windup_cycles(r_a1_e_m, C_ea1, r_s1_e_m, t1_gps_s)
    d = w1 - w0
    return np.asarray(d - np.ceil(d - 0.5))
