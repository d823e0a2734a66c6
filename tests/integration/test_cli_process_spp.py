"""``mavpost process log OBS NAV --filter spp`` end to end on real RINEX files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.solution_csv import read_solution_csv
from mavpost.geo.frames import ned_from_ecef
from tests.datapaths import shared_data

TRUTH_3040 = np.array([-3978241.958, 3382840.234, 3649900.853])


def run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(cli, ["process", "log", *args])
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def geonet() -> Path:
    return shared_data("rtklib_geonet_0759_3040")


def test_spp_solution_csv_of_a_static_station(geonet: Path, tmp_path: Path) -> None:
    out = tmp_path / "3040.csv"
    code, stdout, stderr = run(str(geonet / "30400920.05o"), str(geonet / "30400920.05n"),
                               "--filter", "spp", "-o", str(out))
    assert code == 0, stderr
    assert "120 epochs, 120 positions" in stdout
    sol = read_solution_csv(out)
    tab = sol.table
    assert len(tab) == 120
    assert sol.config["filter"] == "spp" and sol.config["model"]["elev_mask_deg"] == 10.0
    assert sol.config["model"]["iono"] == "klobuchar"  # auto: the file has the coefficients
    assert "satellites used G 10" in stdout and sol.config["satellites_used"] == {"G": 10}
    r = sol.r_eb_e()
    ned = ned_from_ecef(r, TRUTH_3040)
    rms = np.sqrt(np.mean(np.sum(ned**2, axis=1)))
    assert rms < 3.0  # measured 2.0 m (no-iono SPP: 7.7 m)
    assert np.all(tab["pn_sigma_m"] > 0) and np.all(tab["pd_sigma_m"] > tab["pn_sigma_m"])
    # static receiver: the carrier-phase velocity is ~0
    v = tab[["vn_mps", "ve_mps", "vd_mps"]].to_numpy()
    assert np.isfinite(v).all(axis=1).mean() > 0.95
    assert np.nanmedian(np.linalg.norm(v, axis=1)) < 0.02
    assert np.all(np.isnan(tab["roll_rad"]))  # no attitude from one antenna
    assert {"clk_m", "n_sat", "pdop", "spp_flags"} <= set(tab.columns)


def test_navigation_file_of_another_day(geonet: Path, tmp_path: Path) -> None:
    nya1 = shared_data("igs_nya1_2024124/NYA100NOR_S_20241240000_01D_GN.rnx.gz")
    out = tmp_path / "x.csv"
    code, _, stderr = run(str(geonet / "30400920.05o"), str(nya1), "--filter", "spp",
                          "-o", str(out))
    assert code == 3  # DataError
    line = stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith("mavpost: error: ")
    assert "2024-05-03" in line and "2005-04-02" in line and "navigation file of that day" in line
    assert not out.exists()


def test_observations_without_navigation(geonet: Path, tmp_path: Path) -> None:
    code, _, stderr = run(str(geonet / "30400920.05o"), "--filter", "spp",
                          "-o", str(tmp_path / "x.csv"))
    assert code == 3 and "no broadcast ephemeris" in stderr


def test_the_loose_filter_needs_an_imu(geonet: Path, tmp_path: Path) -> None:
    code, _, stderr = run(str(geonet / "30400920.05o"), "--filter", "loose",
                          "-o", str(tmp_path / "x.csv"))
    assert code != 0 and "no IMU samples" in stderr and not (tmp_path / "x.csv").exists()


def test_a_ubx_file_alone_is_processed(tmp_path: Path) -> None:
    """The walk's u-blox log carries its own ephemerides (SFRBX) but no GPS ionosphere
    page in its 134 s: --iono auto (the default) goes on without the ionosphere and says
    so; an explicit Klobuchar is refused in the user's words, before the work."""
    ubx = shared_data("gnss_imu_walk_0827/gnss_1730.ubx")
    out = tmp_path / "walk.csv"
    code, _, err = run(str(ubx), "--filter", "spp", "--systems", "GE", "--iono", "klobuchar",
                       "-o", str(out))
    assert code == 2 and "choose the ionosphere model auto or none" in err and not out.exists()
    assert "Config(" not in err and "=" not in err  # no Python code as advice
    code, _, err = run(str(ubx), "--filter", "spp", "--systems", "GE", "-o", str(out))
    assert code == 0, err
    assert "warning: no GPS broadcast ionosphere coefficients" in err
    sol = read_solution_csv(out)
    assert sol.config["model"]["iono"] == "none"
    assert any("ionosphere is not modelled" in w for w in sol.config["warnings"])
    assert len(sol.table) == 536  # RXM-RAWX epochs
    # the walk is in Colorado at h ≈ 1600 m (PROVENANCE); SPP lands within tens of metres
    lat = np.median(sol.table["lat_rad"].dropna())
    h = np.median(sol.table["h_m"].dropna())
    assert abs(np.degrees(lat) - 40.0967) < 1e-3 and abs(h - 1601) < 40


@pytest.mark.parametrize("args, words", [
    (("--elev-mask", "95"), "elevation mask 95"),
    (("--elev-mask", "-3"), "elevation mask -3"),
    (("--systems", "GX"), "not supported"),
])
def test_option_ranges_are_checked_before_the_work(geonet: Path, tmp_path: Path,
                                                   args: tuple[str, ...], words: str) -> None:
    out = tmp_path / "x.csv"
    code, _, err = run(str(geonet / "30400920.05o"), str(geonet / "30400920.05n"),
                       "--filter", "spp", *args, "-o", str(out))
    assert code == 2 and words in err and not out.exists()


def test_beidou_combined_signals_are_used_on_nya1(tmp_path: Path) -> None:
    """NYA1's BeiDou signals are C2X/C6X/C7X (combined I+Q tracking): --systems GEC must
    use them (band 2, attribute X), and the summary says how many satellites per system."""
    d = shared_data("igs_nya1_2024124")
    out = tmp_path / "gec.csv"
    code, stdout, err = run(str(d / "NYA100NOR_S_20241240000_01D_30S_MO.crx.gz"),
                            *(str(d / f"NYA100NOR_S_20241240000_01D_{s}N.rnx.gz")
                              for s in "GEC"),
                            "--filter", "spp", "--systems", "GEC", "--velocity", "none",
                            "-o", str(out))
    assert code == 0, err
    sol = read_solution_csv(out)
    used = sol.config["satellites_used"]
    assert used["C"] >= 10 and used["E"] >= 10 and used["G"] >= 25
    assert sol.config["bands"]["C"] == "2"
    assert f"C {used['C']}" in stdout
    ned = ned_from_ecef(sol.r_eb_e(), np.array([1202433.7713, 252632.3291, 6237772.6456]))
    assert np.sqrt(np.mean(np.sum(ned**2, axis=1))) < 1.6  # measured 1.11 m (GPS: 1.60 m)
