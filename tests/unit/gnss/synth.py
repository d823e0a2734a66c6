"""A synthetic constellation and pseudoranges simulated with the forward model.

The orbits are real broadcast records (G27, E02 from :mod:`navrecords`) copied into
evenly spaced planes and slots; pseudoranges come from
:func:`~mavpost.gnss.ephemeris.satellite_states` (geometric light time, Earth rotation
at reception), broadcast clock − TGD, Klobuchar and Saastamoinen/Niell delays — an
independent path from SPP's pseudorange-based transmission time and Sagnac term.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mavpost.geo.frames import ecef_from_lla, elevation_azimuth
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.atmosphere import klobuchar_delay, saastamoinen_delay
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.ephemeris import satellite_states
from mavpost.log import EPHEMERIS, GNSS_OBS
from tests.unit.gnss import navrecords as nr

ALPHA = (1.9558e-08, 2.2352e-08, -1.1921e-07, -1.1921e-07)
BETA = (1.2083e05, 9.8304e04, -1.9661e05, -6.5536e04)
IONO = {"gps_alpha": ALPHA, "gps_beta": BETA}
LAT, LON, H = np.radians(47.4), np.radians(8.5), 500.0
R_TRUE = ecef_from_lla(LAT, LON, H)
TGD_S = 5e-9
"""Typical group delay; the satellites get 0 … 2 TGD_S."""


def constellation(system: str = "G", planes: int = 6, per_plane: int = 4) -> pd.DataFrame:
    """EPHEMERIS table of ``planes × per_plane`` satellites of one system."""
    base = nr.row(nr.G27 if system == "G" else nr.E02_INAV)
    if system != "G":  # synthetic: put the Galileo orbits on the GPS record's epoch
        g = nr.row(nr.G27)
        base.update({k: g[k] for k in ("t_toc_s", "t_toe_s", "toe_sow", "week")})
    rows = []
    for k in range(planes):
        for j in range(per_plane):
            r = dict(base)
            r["sat"] = f"{system}{k * per_plane + j + 1:02d}"
            r["omega0_rad"] = float(base["omega0_rad"]) + 2 * np.pi * k / planes  # type: ignore[arg-type]
            r["m0_rad"] = (float(base["m0_rad"]) + 2 * np.pi * j / per_plane  # type: ignore[arg-type]
                           + np.pi * k / (planes * per_plane))
            tgd = TGD_S * (1.0 + 0.5 * ((k * per_plane + j) % 5 - 2))  # 0 … 2 TGD_S
            r["tgd_s"] = tgd
            r["tgd2_s"] = tgd if system == "E" else np.nan
            rows.append(r)
    cols = {c: np.asarray([r[c] for r in rows]) for c in rows[0]}
    return EPHEMERIS.make(cols)


def pseudoranges(
    eph: pd.DataFrame,
    t: np.ndarray,
    *,
    rcv_clk_s: float | np.ndarray = 1.0e-4,
    isb_s: dict[str, float] | None = None,
    sigma_m: float = 0.0,
    rng: np.random.Generator | None = None,
    min_el_deg: float = 0.0,
) -> pd.DataFrame:
    """GNSS_OBS rows (signal 1C) of every satellite above ``min_el_deg`` at times ``t``."""
    sats = eph["sat"].to_numpy().astype("U3")
    tt, ss = np.meshgrid(t, sats, indexing="ij")
    tt, ss = tt.ravel(), ss.ravel()
    clk = np.broadcast_to(np.asarray(rcv_clk_s, dtype=float), t.shape)
    clk_rows = np.repeat(clk, sats.size)
    sysc = np.asarray(ss).astype("U1")
    isb = np.zeros(tt.size)
    for s, v in (isb_s or {}).items():
        isb[sysc == s] = v
    st = satellite_states(eph, ss, tt, R_TRUE, clk_rows + isb)
    el, az = elevation_azimuth(R_TRUE, st.r_e_m)
    up = st.valid & (el > np.radians(min_el_deg))
    rho = np.linalg.norm(st.r_e_m - R_TRUE, axis=1)
    # GPS L1: TGD; Galileo E1 with I/NAV records: BGD(E1,E5b) (both columns equal here)
    tgd = eph["tgd_s"].to_numpy()[np.where(st.valid, st.row, 0)]
    iono = klobuchar_delay(ALPHA, BETA, LAT, LON, el, az, tt)
    tropo = saastamoinen_delay(LAT, H, el, mapping=GnssModelConfig().tropo_mapping, t_gps_s=tt)
    pr = rho + C_MPS * (clk_rows + isb - (st.clk_s - tgd)) + iono + tropo
    if sigma_m > 0:
        assert rng is not None
        pr = pr + sigma_m * rng.standard_normal(pr.size)
    return GNSS_OBS.make({
        "t_gps_s": tt[up], "sat": ss[up], "signal": np.full(up.sum(), "1C"), "pr_m": pr[up],
        "cp_cyc": np.full(up.sum(), np.nan), "dop_hz": np.full(up.sum(), np.nan),
        "cn0_dbhz": np.full(up.sum(), 45.0), "lli": np.zeros(up.sum(), dtype=np.uint8),
        "freq_hz": np.full(up.sum(), 1575.42e6),
    })
