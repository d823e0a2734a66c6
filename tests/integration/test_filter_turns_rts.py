"""The sample flight's 60° turns with fewer than four satellites, and the RTS smoother,
checked against the truth file (read by the test only) on the first 400 s."""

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
from mavpost.fusion.filter import FilterResult, run_filter
from mavpost.fusion.rts import rts_smooth
from mavpost.log import FlightLog
from tests.flights import cut_log, sample_flight_cut, truth_errors

T_END_S = 400.0


@pytest.fixture(scope="module")
def run() -> tuple[FlightLog, FilterResult, FilterResult, dict[str, np.ndarray]]:
    log, truth = sample_flight_cut(T_END_S)
    fwd = run_filter(log, load_config("tdcp20", log.meta.sensor_specs), store_rts=True)
    return log, fwd, rts_smooth(fwd), truth


def test_aiding_goes_on_through_the_60_degree_turns_with_under_four_satellites(run: tuple
                                                                               ) -> None:
    _, fwd, _, truth = run
    m = fwd.measurements
    pr = m[m["kind"] == "pr"].groupby("t_gps_s")
    n_sat = pr["sat"].size()
    few = n_sat[(n_sat >= 1) & (n_sat <= 3)].index.to_numpy()
    t0 = float(fwd.solution.table["t_gps_s"].iloc[0])
    # the 60° turns start at 360 s: that is where the tracked satellites drop below four
    assert few.size >= 20 and np.all(few - t0 > 355.0)
    used_pr = pr["used"].sum().reindex(few)
    used_tdcp = m[(m["kind"] == "tdcp")].groupby("t_gps_s")["used"].sum().reindex(few)
    # tight coupling: every such epoch still updates, code and carrier
    assert np.all(used_pr >= 1) and np.all(used_tdcp.fillna(0) >= 1)
    tab = fwd.solution.table
    rows = tab[np.isin(tab["t_gps_s"].round(3), np.round(few, 3))
               | (np.abs(tab["t_gps_s"].to_numpy()[:, None] - few[None, :]).min(axis=1) < 5e-3)]
    e = truth_errors(rows, truth, 0.0)
    assert len(e["att_deg"]) >= few.size // 2
    # bounded: no excursion beyond 4σ of the filter's own uncertainty (attitude, position)
    # and the velocity at the carrier-phase level (TDCP: mm over 0.25 s → cm/s)
    assert np.all(np.abs(e["att_deg"]) < 4 * e["att_sigma_deg"])
    assert np.all(np.abs(e["pos"]) < 4 * e["pos_sigma"])
    assert np.sqrt(np.mean(e["vel"] ** 2)) < 0.1


def test_rts_beats_the_forward_filter_against_the_truth(run: tuple) -> None:
    _, fwd, sm, truth = run
    t_h = fwd.config["t_heading_valid_gps_s"] - float(fwd.solution.table["t_gps_s"].iloc[0])
    ef = truth_errors(fwd.solution.table, truth, t_h + 20.0)
    es = truth_errors(sm.solution.table, truth, t_h + 20.0)
    assert len(ef["att_deg"]) == len(es["att_deg"]) > 1000

    def rms(a: np.ndarray) -> np.ndarray:
        return np.sqrt(np.nanmean(a ** 2, axis=0))

    assert np.all(rms(es["att_deg"]) < rms(ef["att_deg"]))
    assert np.all(rms(es["vel"]) < rms(ef["vel"]))
    assert np.sqrt(np.mean(es["pos"] ** 2)) < np.sqrt(np.mean(ef["pos"] ** 2))
    # its 1σ is the smoothed one: smaller, and still honest
    assert np.nanmedian(sm.solution.table["roll_sigma_rad"]) < \
        np.nanmedian(fwd.solution.table["roll_sigma_rad"])
    assert np.mean(np.abs(es["att_deg"]) > 3 * es["att_sigma_deg"]) < 0.05
    assert sm.solution.config["smoother"] == "rts"


def test_smoother_rts_from_the_command_line(run: tuple, tmp_path: Path) -> None:
    log = cut_log(run[0], 150.0)
    src = write_mcap(tmp_path / "cut.mcap", log)
    out = tmp_path / "sol.csv"
    res = CliRunner().invoke(cli, ["process", "log", str(src), "-o", str(out), "--smoother",
                                   "rts", "--rate", "10"])
    assert res.exit_code == 0, res.stderr
    sol = read_solution_csv(out)
    assert sol.name.endswith("+rts") or sol.config["smoother"] == "rts"
    assert len(sol.table) > 1000
    assert len(pd.read_csv(tmp_path / "sol.measurements.csv")) > 100
