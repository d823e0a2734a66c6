"""``mavpost process log … --smoother gtsam`` on the first 130 s of the sample flight:
the solution file in the filter's table with 1σ, the measurement records beside it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.mcap import write_mcap
from mavpost.formats.solution_csv import read_solution_csv
from mavpost.geo.rotations import C_from_euler, C_from_quat, attitude_error
from mavpost.sample_data import sample_data_dir
from tests.flights import sample_flight_cut

pytestmark = pytest.mark.slow


def test_process_log_smoother_gtsam_writes_solution_and_records(tmp_path: Path) -> None:
    d = sample_data_dir()
    cut, _ = sample_flight_cut(130.0)
    t0 = float(cut.imu["t_gps_s"].iloc[0])
    src = write_mcap(tmp_path / "cut.mcap", cut)
    out = tmp_path / "sol.csv"
    res = CliRunner().invoke(cli, ["process", "log", str(src), "-o", str(out),
                                   "--smoother", "gtsam"])
    assert res.exit_code == 0, res.stderr
    assert "gtsam smoother" in res.stdout
    tab = read_solution_csv(out).table
    t = tab["t_gps_s"].to_numpy()
    assert np.allclose(np.diff(t), 0.25, atol=1e-3)  # one row per GNSS epoch
    for c in ("roll_sigma_rad", "pn_sigma_m", "vn_sigma_mps", "bg_x_rps", "clk_m"):
        assert np.all(np.isfinite(tab[c].to_numpy())), c
    meas = pd.read_csv(tmp_path / "sol.measurements.csv")
    assert {"t_gps_s", "sat", "kind", "used", "innovation", "sigma", "status"} <= set(meas)
    assert set(meas["kind"]) == {"pr", "tdcp"}
    with np.load(d / "truth.npz") as z:
        tt, q = z["traj_t_gps_s"], z["traj_q_nb"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, tt.size - 1)
    on = (np.abs(tt[k] - t) < 1e-3) & (t > t0 + 70.0)
    C = C_from_euler(tab.roll_rad.to_numpy(), tab.pitch_rad.to_numpy(), tab.yaw_rad.to_numpy())
    dpsi = np.degrees(attitude_error(C[on], C_from_quat(q[k[on]])))
    rms = np.sqrt((dpsi**2).mean(axis=0))
    assert rms[0] < 0.3 and rms[1] < 0.3 and rms[2] < 1.0, rms
