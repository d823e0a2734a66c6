"""``mavpost process log --filter tdcp20|…`` on the first minutes of the sample flight,
checked against its truth file (truth is read by the test only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.mcap import write_mcap
from mavpost.formats.solution_csv import read_solution_csv
from mavpost.fusion.config import load_config
from mavpost.fusion.filter import run_filter
from mavpost.log import FlightLog
from mavpost.sample_data import sample_data_dir
from tests.flights import sample_flight_cut, truth_errors

T_END_S = 180.0


@pytest.fixture(scope="module")
def sample() -> tuple[FlightLog, dict[str, np.ndarray]]:
    return sample_flight_cut(T_END_S)


def test_tdcp20_from_the_command_line(sample: tuple[FlightLog, dict], tmp_path: Path) -> None:
    log, truth = sample
    src = write_mcap(tmp_path / "cut.mcap", log)
    out = tmp_path / "sol.csv"
    res = CliRunner().invoke(cli, ["process", "log", str(src), "-o", str(out), "--rate", "10"])
    assert res.exit_code == 0, res.stderr
    assert "tdcp20, 20 states, static alignment" in res.stdout
    sol = read_solution_csv(out)
    tab = sol.table
    assert sol.config["filter"] == "tdcp20" and sol.config["rate_hz"] == 10.0
    assert abs(np.median(np.diff(tab["t_gps_s"])) - 0.1) < 1e-6
    # heading unknown on the ground (no magnetometer), valid once rolling fast enough
    th = sol.config["t_heading_valid_gps_s"] - float(tab["t_gps_s"].iloc[0])
    assert 60.0 < th < 75.0
    assert tab["yaw_rad"].isna().sum() > 0 and (tab["heading_valid"] == 1).sum() > 1000
    e = truth_errors(tab, truth, th + 20.0)
    assert np.all(np.sqrt(np.mean(e["att_deg"] ** 2, axis=0)) < [0.6, 0.6, 1.0])
    assert np.all(np.abs(e["att_deg"]) < [1.5, 1.5, 2.5])
    assert np.sqrt(np.mean(e["vel"] ** 2)) < 0.1
    assert np.all(np.abs(e["pos"]) < 8.0)
    # the 1σ is honest: errors beyond 3σ are rare
    assert np.mean(np.abs(e["att_deg"]) > 3 * e["att_sigma_deg"]) < 0.05
    assert np.mean(np.abs(e["pos"]) > 3 * e["pos_sigma"]) < 0.05
    meas = pd.read_csv(tmp_path / "sol.measurements.csv")
    assert set(meas["kind"]) == {"pr", "tdcp"}
    assert meas["used"].mean() > 0.9
    assert {"t_gps_s", "sat", "used", "reason", "slip", "innovation",
            "innovation_var"} <= set(meas.columns)
    assert abs(meas["t_gps_s"].iloc[0] - tab["t_gps_s"].iloc[0]) < 120  # full precision


def test_outage_outliers_clock_jump_and_unflagged_slip(sample: tuple[FlightLog, dict]
                                                       ) -> None:
    """One 17-state run with a 30 s outage (aiding withheld, σ grows, recovery), 50 m
    pseudorange outliers, a 1 ms receiver clock jump (code and phase) and a 7-cycle slip
    with the loss-of-lock bit clear: each flagged or rejected, no divergence."""
    log, truth = sample
    obs = log.gnss_obs.copy()
    t0 = float(log.imu["t_gps_s"].iloc[0])
    t_rel = obs["t_gps_s"].to_numpy() - t0
    sat_a, sat_b = obs["sat"].value_counts().index[:2]
    bad = ((obs["sat"] == sat_a) & (t_rel >= 140) & (t_rel < 145)).to_numpy()
    obs.loc[bad, "pr_m"] += 50.0
    lam = 299792458.0 / obs["freq_hz"].to_numpy()
    jump = t_rel >= 150.0
    obs.loc[jump, "pr_m"] += 299792.458
    obs.loc[jump, "cp_cyc"] += 299792.458 / lam[jump]
    slip = ((obs["sat"] == sat_b) & (t_rel >= 165.0)).to_numpy()
    obs.loc[slip, "cp_cyc"] += 7.0
    res = run_filter(log.replace(gnss_obs=obs), load_config("tdcp17", log.meta.sensor_specs),
                     outages=[(100.0, 30.0)])
    tab = res.solution.table
    s_rel = tab["t_gps_s"].to_numpy() - t0
    m = res.measurements
    m_rel = m["t_gps_s"].to_numpy() - t0
    # outage: nothing used, every record says why, the solution marks it
    inside = (m_rel >= 100.0) & (m_rel < 130.0)
    assert inside.sum() > 100 and not m["used"][inside].any()
    assert set(m["reason"][inside]) == {"outage"}
    assert np.all(tab["aiding"].to_numpy()[(s_rel > 101) & (s_rel < 129)] == 0)
    s_end = tab["pn_sigma_m"].to_numpy()[(s_rel > 129.0) & (s_rel < 129.9)].max()
    s_before = tab["pn_sigma_m"].to_numpy()[(s_rel > 98.0) & (s_rel < 99.9)].max()
    assert s_end > 3 * s_before
    during = truth_errors(tab[(s_rel > 100.0) & (s_rel < 130.0)], truth, 0.0)
    assert np.mean(np.abs(during["pos"]) > 3 * during["pos_sigma"]) < 0.05
    # clock jump found and removed
    jumps = np.asarray(res.config["clock_jumps_gps_s"]) - t0
    assert jumps.size == 1 and abs(jumps[0] - 150.0) < 0.3
    # outliers rejected by the innovation test
    pr_bad = m[(m["kind"] == "pr") & (m["sat"] == sat_a) & (m_rel >= 140) & (m_rel < 145)]
    assert len(pr_bad) >= 15 and (pr_bad["reason"] == "gate").mean() > 0.9
    # the unflagged slip is found and no TDCP is formed across it
    first = float(m_rel[(m["sat"] == sat_b).to_numpy() & (m_rel >= 165.0)].min())
    at_slip = m[(m["sat"] == sat_b) & (np.abs(m_rel - first) < 0.01)]
    assert at_slip["slip"].any()
    tdcp_slip = at_slip[at_slip["kind"] == "tdcp"]
    assert len(tdcp_slip) and not tdcp_slip["used"].any()
    # recovered, no divergence
    e = truth_errors(tab, truth, 140.0)
    assert np.all(np.abs(e["pos"]) < 8.0)
    assert np.all(np.abs(e["att_deg"][:, :2]) < 1.5)
    assert np.sqrt(np.mean(e["vel"] ** 2)) < 0.1


def test_outage_over_the_start_of_motion() -> None:
    """Aiding withheld from before take-off into the first turns (40–240 s): the heading
    is found when the outage ends, in a 30° bank, after a 180 s coast whose velocity
    direction means nothing; the attitude starts anew from the GNSS velocity, and the
    filter converges (turning the coasted attitude instead left 25° tilt and 80° yaw
    errors and 120 m/s velocity errors)."""
    log, truth = sample_flight_cut(300.0)
    t0 = float(log.imu["t_gps_s"].iloc[0])
    res = run_filter(log, load_config("tdcp20", log.meta.sensor_specs),
                     outages=[(40.0, 200.0)])
    th = res.config["t_heading_valid_gps_s"] - t0
    assert 240.0 <= th < 241.0
    m = res.measurements
    m_rel = m["t_gps_s"].to_numpy() - t0
    assert m["used"][m_rel > 250.0].mean() > 0.9
    e = truth_errors(res.solution.table, truth, 260.0)
    assert np.all(np.abs(e["att_deg"][:, :2]) < 1.5)
    assert np.all(np.abs(e["att_deg"][:, 2]) < 3.0)
    assert np.sqrt(np.mean(e["vel"] ** 2)) < 0.1
    assert np.all(np.abs(e["pos"]) < 8.0)


def test_bad_options_give_one_line_and_no_file(sample: tuple[FlightLog, dict],
                                               tmp_path: Path) -> None:
    d = sample_data_dir()
    out = tmp_path / "x.csv"
    res = CliRunner().invoke(cli, ["process", "log", str(d / "flight.obs"), "-o", str(out),
                                   "--gnss-outage", "400-30"])
    assert res.exit_code != 0 and "START:DURATION" in res.stderr
    res = CliRunner().invoke(cli, ["process", "log", str(d / "flight.obs"), "-o",
                                   str(tmp_path / "x.txt")])
    assert res.exit_code != 0 and ".csv or .mcap" in res.stderr
    assert not list(tmp_path.iterdir())


def test_in_flight_start(sample: tuple[FlightLog, dict]) -> None:
    log, truth = sample
    t0 = float(log.imu["t_gps_s"].iloc[0])
    air = log.replace(imu=log.imu[log.imu["t_gps_s"] >= t0 + 110.0].reset_index(drop=True),
                      gnss_obs=log.gnss_obs[log.gnss_obs["t_gps_s"] >= t0 + 110.0]
                      .reset_index(drop=True))
    res = run_filter(air, load_config("tdcp20", log.meta.sensor_specs))
    assert res.config["alignment"] == "in-flight"
    assert res.config["t_heading_valid_gps_s"] - t0 < 111.0
    e = truth_errors(res.solution.table, truth, 140.0)
    assert np.all(np.abs(e["att_deg"]) < 2.0)
    assert np.sqrt(np.mean(e["vel"] ** 2)) < 0.15
