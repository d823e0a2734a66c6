"""RTKLIB solution files: both position layouts of the shared data, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavpost.errors import FormatError
from mavpost.formats.registry import open_file, sniff
from mavpost.formats.rtklib_pos import read_pos
from mavpost.geo.frames import ecef_from_lla
from mavpost.geo.time import gps_seconds
from tests.datapaths import shared_data

NYA1_POS = "igs_nya1_2024124/rtklib_reference/nya1_spp_gps_rtklib.pos"
WALK_POS = "gnss_imu_walk_0827/gnss_1730_sf.pos"


def test_ecef_layout_nya1() -> None:
    path = shared_data(NYA1_POS)
    sol = read_pos(path)
    tab = sol.table
    assert len(tab) == 2880 and sol.config["point"] == "antenna"
    assert tab["t_gps_s"].iloc[0] == gps_seconds(2024, 5, 3)
    assert np.allclose(np.diff(tab["t_gps_s"]), 30.0)
    # the first data line, as written: 1202433.9224 252631.9920 6237772.2949, Q 5, ns 11
    r = ecef_from_lla(tab["lat_rad"].iloc[0], tab["lon_rad"].iloc[0], tab["h_m"].iloc[0])
    np.testing.assert_allclose(r, [1202433.9224, 252631.9920, 6237772.2949], atol=1e-6)
    assert tab["rtklib_q"].iloc[0] == 5 and tab["n_sat"].iloc[0] == 11
    # σ rotated from ECEF (sdx 1.5813, sdy 1.6154, sdz 4.6045 with covariances) into NED:
    # the trace is invariant
    tr = tab[["pn_sigma_m", "pe_sigma_m", "pd_sigma_m"]].iloc[0].pow(2).sum()
    assert tr == pytest.approx(1.5813**2 + 1.6154**2 + 4.6045**2, rel=1e-9)
    assert tab["vn_mps"].isna().all()


def test_geodetic_layout_with_velocity_walk() -> None:
    path = shared_data(WALK_POS)
    assert sniff(path) == "rtklib_pos"
    tab = read_pos(path).table
    assert len(tab) == 536
    first = tab.iloc[0]
    # 2025/08/28 17:30:39.749 40.0966916 -105.1471665 1601.435 Q 1 ... vn .001 ve -.002 vu .027
    assert first["t_gps_s"] == pytest.approx(gps_seconds(2025, 8, 28, 17, 30, 39.749), abs=1e-6)
    assert np.degrees(first["lat_rad"]) == pytest.approx(40.0966916, abs=1e-12)
    assert np.degrees(first["lon_rad"]) == pytest.approx(-105.1471665, abs=1e-12)
    assert first["h_m"] == pytest.approx(1601.435)
    assert (first["vn_mps"], first["ve_mps"], first["vd_mps"]) == pytest.approx(
        (0.001, -0.002, -0.027))
    assert first["pn_sigma_m"] == pytest.approx(0.0098995)
    assert set(tab["rtklib_q"].unique()) == {1, 2}
    opened = open_file(path)
    assert list(opened.solutions) == ["gnss_1730_sf"]


def test_bad_input(tmp_path: Path) -> None:
    text = shared_data(WALK_POS).read_text().splitlines()
    cut = tmp_path / "cut.pos"
    cut.write_text("\n".join([*text[:10], text[10][:40]]) + "\n")
    sol = read_pos(cut)  # a cut last line is left out with a warning
    assert "solution line at line 11" in sol.config["warnings"][0]
    mid = tmp_path / "mid.pos"
    mid.write_text("\n".join([*text[:10], text[10][:40], *text[11:14]]) + "\n")
    with pytest.raises(FormatError, match=r"line 11.*truncated"):
        read_pos(mid)
    enu = tmp_path / "enu.pos"
    enu.write_text("% program   : RTKLIB ver.2.4.2\n"
                   "%  GPST                  e-baseline(m) n-baseline(m) u-baseline(m)   Q  ns"
                   "   sde(m)   sdn(m)   sdu(m)  sden(m)  sdnu(m)  sdue(m) age(s)  ratio\n"
                   "2024/05/03 00:00:00.000 1.0 2.0 3.0 5 11 1 1 1 0 0 0 0.0 0.0\n")
    with pytest.raises(FormatError, match="lat/lon/height"):
        read_pos(enu)
