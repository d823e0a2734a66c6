"""Klobuchar ionosphere, Saastamoinen troposphere with Niell mapping, and σ models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavpost.errors import ConfigError
from mavpost.geo.time import gps_seconds
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.atmosphere import (
    iono_scale,
    klobuchar_delay,
    niell_mapping,
    saastamoinen_delay,
    saastamoinen_zenith,
)
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import code_sigma_m
from mavpost.gnss.weights import (
    cn0_sigma_m,
    elevation_sigma_m,
    elevation_weight,
)

# GPSA / GPSB of the NYA1 2024-05-03 navigation file.
ALPHA = (1.9558e-08, 2.2352e-08, -1.1921e-07, -1.1921e-07)
BETA = (1.2083e05, 9.8304e04, -1.9661e05, -6.5536e04)
DAY = gps_seconds(2024, 5, 3)


def _klobuchar_scalar(lat_deg: float, lon_deg: float, el_deg: float, az_deg: float,
                      sod: float) -> float:
    """IS-GPS-200 Figure 20-4, step by step in scalar arithmetic (semicircles)."""
    phi_u, lam_u, e = lat_deg / 180, lon_deg / 180, el_deg / 180
    a = math.radians(az_deg)
    psi = 0.0137 / (e + 0.11) - 0.022
    phi_i = max(-0.416, min(0.416, phi_u + psi * math.cos(a)))
    lam_i = lam_u + psi * math.sin(a) / math.cos(phi_i * math.pi)
    phi_m = phi_i + 0.064 * math.cos((lam_i - 1.617) * math.pi)
    t = (4.32e4 * lam_i + sod) % 86400
    f = 1 + 16 * (0.53 - e) ** 3
    amp = max(0.0, sum(ALPHA[n] * phi_m**n for n in range(4)))
    per = max(72000.0, sum(BETA[n] * phi_m**n for n in range(4)))
    x = 2 * math.pi * (t - 50400) / per
    if abs(x) < 1.57:
        return C_MPS * f * (5e-9 + amp * (1 - x * x / 2 + x**4 / 24))
    return C_MPS * f * 5e-9


@pytest.mark.parametrize("case", [(78.93, 11.86, 90.0, 0.0, 13 * 3600.0),
                                  (78.93, 11.86, 12.0, 200.0, 11 * 3600.0),
                                  (35.7, 139.5, 30.0, 120.0, 4 * 3600.0),
                                  (-33.9, 18.4, 45.0, 300.0, 20 * 3600.0),
                                  (10.0, -75.0, 5.0, 90.0, 21 * 3600.0)])
def test_klobuchar_follows_the_icd(case: tuple[float, ...]) -> None:
    lat, lon, el, az, sod = case
    got = klobuchar_delay(ALPHA, BETA, np.radians(lat), np.radians(lon), np.radians(el),
                          np.radians(az), DAY + sod)
    assert got == pytest.approx(_klobuchar_scalar(lat, lon, el, az, sod), rel=1e-12)


def test_klobuchar_night_floor_and_daytime_peak() -> None:
    lat, lon = np.radians(45.0), 0.0
    # Night at the pierce point: 5 ns × obliquity factor.
    night = klobuchar_delay(ALPHA, BETA, lat, lon, np.pi / 2, 0.0, DAY + 2 * 3600.0)
    assert night == pytest.approx(C_MPS * 5e-9 * (1 + 16 * (0.53 - 0.5) ** 3), rel=1e-12)
    # Peak at 14:00 local time; larger than the floor; more at low elevation.
    hours = np.arange(0, 24, 0.25)
    d = klobuchar_delay(ALPHA, BETA, lat, lon, np.pi / 2, 0.0, DAY + hours * 3600.0)
    assert hours[np.argmax(d)] == pytest.approx(14.0, abs=0.25)
    assert d.max() > 2 * night
    # Obliquity factor F = 1 + 16 (0.53 − E)³: ×2.7 at 10° elevation (night floor).
    low = klobuchar_delay(ALPHA, BETA, lat, lon, np.radians(10.0), 0.0, DAY + 2 * 3600.0)
    assert low == pytest.approx(C_MPS * 5e-9 * (1 + 16 * (0.53 - 10 / 180) ** 3), rel=1e-12)


def test_klobuchar_broadcasts_over_epochs_and_satellites() -> None:
    lat = np.radians([10.0, 60.0])[:, None]
    el = np.radians([[20.0, 50.0, 80.0], [15.0, 30.0, 60.0]])
    out = klobuchar_delay(ALPHA, BETA, lat, 0.3, el, 1.0, DAY + 40000.0)
    assert out.shape == (2, 3)
    assert out[1, 2] == pytest.approx(float(klobuchar_delay(ALPHA, BETA, lat[1, 0], 0.3,
                                                            el[1, 2], 1.0, DAY + 40000.0)))


def test_iono_scale() -> None:
    assert iono_scale(1575.42e6) == pytest.approx(1.0)
    assert iono_scale(1227.60e6) == pytest.approx((77 / 60) ** 2)


def test_saastamoinen_zenith_standard_atmosphere() -> None:
    zhd, zwd = saastamoinen_zenith(np.radians(45.0), 0.0, humidity=0.7)
    assert zhd == pytest.approx(0.0022768 * 1013.25, rel=1e-9)  # 2.307 m at sea level
    assert 0.10 < zwd < 0.14  # 15 °C, 70 %: e ≈ 12 hPa → ≈ 0.12 m
    zhd1, _ = saastamoinen_zenith(np.radians(45.0), 1000.0)
    assert zhd1 / zhd == pytest.approx(np.exp(-1000.0 / 8430.0), rel=0.01)  # scale height
    _, dry = saastamoinen_zenith(0.0, 0.0, humidity=0.0)
    assert dry == 0.0


def test_niell_mapping_values() -> None:
    m_h, m_w = niell_mapping(np.radians([90.0, 30.0, 5.0]), np.radians(45.0), 0.0)
    np.testing.assert_allclose(m_h[0], 1.0, atol=1e-12)
    np.testing.assert_allclose(m_w[0], 1.0, atol=1e-12)
    assert m_h[1] == pytest.approx(2.0, abs=0.01)  # ≈ 1/sin(30°) at mid elevations
    assert 10.0 < m_h[2] < 10.3  # Niell (1996): ≈ 10.15 hydrostatic at 5°
    assert 10.5 < m_w[2] < 11.0  # ≈ 10.75 wet
    # Seasonal term: opposite in the two hemispheres on the same day.
    t = gps_seconds(2024, 1, 28)
    n, _ = niell_mapping(np.radians(5.0), np.radians(60.0), 0.0, t)
    s, _ = niell_mapping(np.radians(5.0), np.radians(-60.0), 0.0, t)
    avg, _ = niell_mapping(np.radians(5.0), np.radians(60.0), 0.0)
    assert n < avg < s or s < avg < n


def test_saastamoinen_delay_mappings() -> None:
    lat, h = np.radians(52.0), 100.0
    zhd, zwd = saastamoinen_zenith(lat, h)
    el = np.radians([90.0, 45.0, 10.0])
    np.testing.assert_allclose(saastamoinen_delay(lat, h, el, mapping="sin"),
                               (zhd + zwd) / np.sin(el), rtol=1e-12)
    nie = saastamoinen_delay(lat, h, el)
    assert nie[0] == pytest.approx(zhd + zwd, rel=1e-9)
    over = saastamoinen_delay(lat, h, el[2], mapping="sin") - nie[2]
    assert 0.2 < over < 0.8  # 1/sin over-maps the hydrostatic delay at 10° by ~4 %
    with pytest.raises(ValueError, match="mapping"):
        saastamoinen_delay(lat, h, el, mapping="gmf")


def test_weights() -> None:
    assert elevation_sigma_m(np.pi / 2, 0.3, 0.4) == pytest.approx(0.5)
    s = elevation_sigma_m(np.radians([90.0, 30.0, 10.0]))
    assert np.all(np.diff(s) > 0)
    assert elevation_weight(np.radians(30.0)) == pytest.approx(1 / s[1] ** 2)
    assert cn0_sigma_m(45.0) == pytest.approx(np.sqrt(1.61e4 * 10**-4.5))
    # The layer's one code σ model (mavpost.gnss.corrected.code_sigma_m).
    cfg = GnssModelConfig(iono_frac=0.5, tropo_frac=0.1)
    tot = code_sigma_m(cfg, np.pi / 2, orbit_m=2.0, iono_m=4.0, tropo_m=2.3)
    assert tot == pytest.approx(np.sqrt(0.18 + 4.0 + 4.0 + 0.23**2))
    c = code_sigma_m(GnssModelConfig(code_sigma="cn0", iono_frac=0.0, tropo_frac=0.0),
                     np.radians([30.0, 30.0]), cn0_dbhz=np.array([45.0, np.nan]))
    assert c[0] == pytest.approx(np.sqrt(0.09 + 1.61e4 * 10**-4.5))
    assert c[1] == pytest.approx(elevation_sigma_m(np.radians(30.0)))
    with pytest.raises(ConfigError):
        GnssModelConfig(code_sigma="magic")
