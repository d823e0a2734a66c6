"""summarise / format_summary: counts, rates, gaps, GNSS facts, JSON-ability."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mavpost.log import EPHEMERIS, GNSS_OBS, FlightLog, NavSolution
from mavpost.summary import format_summary, summarise, time_stats
from tests.unit.formats.sample_logs import T0, full_log, solution


def test_time_stats_rate_and_gaps() -> None:
    t = T0 + np.arange(1000) * 0.01
    t = np.delete(t, np.s_[100:150])  # 0.51 s gap after t[99]
    t = np.delete(t, np.s_[700:703])  # 0.04 s gap
    st = time_stats(t[::-1])  # order does not matter
    assert st["rows"] == 947
    assert st["interval_s"] == pytest.approx(0.01)
    assert st["rate_hz"] == pytest.approx(100.0)
    assert st["gaps"]["count"] == 2
    assert st["gaps"]["longest_s"] == pytest.approx(0.51)
    assert st["gaps"]["missing_s"] == pytest.approx(0.50 + 0.03)
    first = st["gaps"]["first"][0]
    assert first["after_gps_s"] == pytest.approx(T0 + 0.99)
    assert first["after_utc"] == "2024-05-02T23:59:42.990Z"  # GPS − UTC = 18 s
    assert st["start_gpst"] == "2024-05-03T00:00:00.000"
    assert st["duration_s"] == pytest.approx(9.99)


def test_time_stats_degenerate() -> None:
    assert time_stats([]) == {"rows": 0}
    one = time_stats([T0, T0, np.nan])
    assert one["rows"] == 2 and one["duration_s"] == 0.0 and "interval_s" not in one
    assert "gaps" in time_stats([T0, T0 + 1.0]) and time_stats([T0, T0 + 1])["gaps"] == {
        "count": 0}


def test_gnss_obs_facts() -> None:
    rows = [  # t, sat, signal, pr, cp, dop, cn0
        (0, "G05", "1C", 2e7, 1e8, 10.0, 45.0), (0, "G05", "2W", 2e7, 1e8, np.nan, 40.0),
        (0, "E11", "1C", 2e7, np.nan, np.nan, 41.0), (0, "R07", "1C", 2e7, 1e8, 5.0, 39.0),
        (30, "G05", "1C", 2e7, 1e8, 10.0, 45.0), (30, "G13", "1C", 2e7, 1e8, 10.0, 44.0),
        (60, "G13", "1C", 2e7, 1e8, 10.0, 44.0),
        (120, "G13", "1C", 2e7, 1e8, 10.0, 44.0),  # a 60 s gap
    ]
    cols = list(zip(*rows, strict=True))
    obs = GNSS_OBS.make({"t_gps_s": T0 + np.array(cols[0], float), "sat": cols[1],
                         "signal": cols[2], "pr_m": cols[3], "cp_cyc": cols[4],
                         "dop_hz": cols[5], "cn0_dbhz": cols[6], "lli": [0, 1, 0, 0, 0, 1, 0, 0],
                         "freq_hz": np.full(8, 1.5e9)})
    s = summarise(FlightLog(gnss_obs=obs))["channels"]["gnss_obs"]
    assert s["epochs"] == 4 and s["rows"] == 8
    assert s["interval_s"] == 30.0 and s["gaps"]["count"] == 1
    assert s["systems"] == ["G", "R", "E"]
    assert s["satellites"]["G"] == {"count": 2, "ids": ["G05", "G13"]}
    assert s["signals"]["G"] == ["1C", "2W"]
    assert s["obs_types"] == {"G": ["C1C", "L1C", "D1C", "S1C", "C2W", "L2W", "S2W"],
                              "R": ["C1C", "L1C", "D1C", "S1C"], "E": ["C1C", "S1C"]}
    assert s["mean_satellites_per_epoch"] == pytest.approx((3 + 2 + 1 + 1) / 4)
    assert s["max_satellites_per_epoch"] == 3
    assert s["loss_of_lock_flags"] == 2


def test_ephemeris_per_system() -> None:
    eph = EPHEMERIS.make({c: np.zeros(4) for c in EPHEMERIS.required if c != "sat"}
                         | {"sat": ["G01", "G01", "E12", "C30"],
                            "t_toc_s": T0 + np.array([0, 7200, 0, 3600.0])})
    s = summarise(FlightLog(ephemeris=eph))["channels"]["ephemeris"]
    assert s["records"] == 4
    assert s["per_system"] == {"G": {"records": 2, "satellites": 1},
                               "E": {"records": 1, "satellites": 1},
                               "C": {"records": 1, "satellites": 1}}
    assert s["first_toc_gpst"] == "2024-05-03T00:00:00.000"
    assert s["last_toc_gpst"] == "2024-05-03T02:00:00.000"


def test_full_log_summary_is_json_and_complete() -> None:
    log, sols = full_log(np.random.default_rng(2))
    header = {"version": 3.05, "obs_types": {"G": ("C1C", "L1C")}, "interval_s": float("nan"),
              "approx_r_e_m": (1.0, 2.0, 3.0)}
    s = summarise(log, sols, header)
    text = json.dumps(s, allow_nan=False)  # strict JSON
    assert json.loads(text) == s
    ch = s["channels"]
    assert set(ch) == {"imu", "gnss_obs", "gnss_epochs", "ephemeris", "glonass_ephemeris",
                       "receiver_pvt", "baro", "airspeed", "laser", "reference"}
    assert ch["imu"]["rows"] == 1940 and ch["imu"]["gaps"]["count"] == 1
    assert ch["imu"]["gaps"]["longest_s"] == pytest.approx(0.61)
    assert ch["imu"]["saturated_samples"] == int((log.imu["sat_flags"] != 0).sum())
    assert ch["laser"]["beams"] == 91 and ch["laser"]["angles_deg"] == [-90.0, 90.0]
    assert ch["laser"]["no_return_fraction"] == pytest.approx(np.isnan(log.laser.ranges_m).mean())
    assert ch["reference"]["name"] == "truth"
    assert ch["reference"]["extra_columns"] == ["bg_x_rps", "clk_m"]
    assert set(s["solutions"]) == {"eskf20", "spp"} and s["solutions"]["spp"]["rows"] == 20
    assert s["iono"] == ["gps_alpha"]
    assert s["meta"]["marker"] == "NYA1"
    lat, lon, _ = s["meta"]["approx_lat_lon_h"]
    assert (lat, lon) == (pytest.approx(78.93, abs=0.01), pytest.approx(11.865, abs=0.01))
    assert s["header"] == {"version": 3.05, "obs_types": {"G": ["C1C", "L1C"]},
                           "interval_s": None, "approx_r_e_m": [1.0, 2.0, 3.0]}
    out = format_summary(s)
    for needle in ("imu: 1940 samples", "gnss_obs: 20 epochs",
                   "interval 10 ms (100 Hz), 1 gap (> 1.5× interval), longest 0.61 s",
                   "systems G R E", "obs types (counted) G: C1C L1C D1C S1C C2W L2W D2W S2W",
                   "laser: 200 scans of 91 beams", "reference 'truth'", "solution spp ('spp')",
                   "obs types (header) G: C1C L1C", "marker NYA1", "ephemeris: 6 records"):
        assert needle in out, needle


def test_empty_log() -> None:
    s = summarise(FlightLog())
    assert s["channels"] == {} and s["solutions"] == {}
    assert format_summary(s).startswith("no data channels")
    s = summarise(FlightLog(gnss_obs=GNSS_OBS.empty()))
    assert s["channels"]["gnss_obs"]["epochs"] == 0
    assert "no data" in format_summary(s)


def _with_outages(n: int = 400, dt: float = 0.25) -> NavSolution:
    sol = solution(T0 + np.arange(n) * dt, np.random.default_rng(5), "spp")
    tab = sol.table.copy()
    empty = np.zeros(n, dtype=bool)
    empty[[0, 1]] = True            # no position before the first fix (2 rows)
    empty[50:86] = True             # 36 rows: 9 s
    empty[200] = True               # one row: 0.25 s
    empty[300:312] = True           # 12 rows: 3 s
    tab.loc[empty, ["lat_rad", "lon_rad", "h_m"]] = np.nan
    return NavSolution(tab, name="spp")


def test_solution_position_outages_are_reported() -> None:
    s = summarise(FlightLog(), {"spp": _with_outages()})
    st = s["solutions"]["spp"]
    assert st["rows"] == 400 and st["gaps"]["count"] == 0  # every row is there ...
    out = st["position_outages"]                           # ... but not every position
    assert st["positions"] == 400 - 51
    assert out["count"] == 4 and out["rows"] == 51
    assert out["longest_s"] == pytest.approx(9.0)
    assert out["longest_start_gps_s"] == pytest.approx(T0 + 50 * 0.25)
    assert [g["rows"] for g in out["first"]] == [2, 36, 1, 12]
    assert [g["length_s"] for g in out["first"]] == pytest.approx([0.5, 9.0, 0.25, 3.0])
    assert out["first"][1]["start_utc"] == "2024-05-02T23:59:54.500Z"
    json.dumps(s, allow_nan=False)
    text = format_summary(s)
    assert "no gaps" not in text.split("solution spp")[1].split("positions")[1]
    assert ("positions: 349 of 400 rows; 4 outages (51 rows without a position), longest "
            "9 s from 2024-05-02T23:59:54.500Z") in text


def test_solution_without_outages_and_reference_outages() -> None:
    sol = solution(T0 + np.arange(10.0), np.random.default_rng(5), "eskf20")
    st = summarise(FlightLog(), {"a": sol})["solutions"]["a"]
    assert st["positions"] == 10 and st["position_outages"]["count"] == 0
    assert "positions: every row" in format_summary(summarise(FlightLog(), {"a": sol}))
    s = summarise(FlightLog(reference=_with_outages()))
    assert s["channels"]["reference"]["position_outages"]["count"] == 4
    assert "4 outages" in format_summary(s)
