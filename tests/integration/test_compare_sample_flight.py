"""The sample flight's reference system against the simulation's truth: the comparison
recovers the simulated boresight, and the reference's own noise shows as its 1σ.

The truth is read here (a test), never by a processing step."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.solution_csv import write_solution_csv
from mavpost.geo.rotations import euler_from_quat
from mavpost.log import NAV_SOLUTION, NavSolution
from mavpost.sample_data import sample_data_dir


def _truth() -> tuple[NavSolution, dict]:
    d = sample_data_dir()
    npz = np.load(d / "truth.npz")
    r, p, y = euler_from_quat(npz["traj_q_nb"])
    v = npz["traj_v_eb_n"]
    tab = NAV_SOLUTION.make({
        "t_gps_s": npz["traj_t_gps_s"], "lat_rad": npz["traj_lat_rad"],
        "lon_rad": npz["traj_lon_rad"], "h_m": npz["traj_h_m"], "vn_mps": v[:, 0],
        "ve_mps": v[:, 1], "vd_mps": v[:, 2], "roll_rad": r, "pitch_rad": p, "yaw_rad": y})
    return NavSolution(tab, "truth", {"point": "body"}), json.loads(
        (d / "truth.json").read_text())


def test_boresight_of_the_sample_flight_is_recovered(tmp_path: Path) -> None:
    truth, meta = _truth()
    path = write_solution_csv(tmp_path / "truth.csv", truth)
    js = tmp_path / "c.json"
    res = CliRunner().invoke(cli, ["compare", "reference", str(path), "--reference",
                                   str(sample_data_dir() / "reference.csv"),
                                   "--boresight", "estimate", "--json", str(js)])
    assert res.exit_code == 0, res.output
    s = json.loads(js.read_text())["solutions"][0]
    want = meta["config"]["reference"]["boresight_deg"]
    got = s["boresight"]["roll_pitch_yaw_deg"]
    assert np.max(np.abs(np.subtract(got, want))) < 0.05
    # truth minus reference is the reference's own white noise (its datasheet 1σ)
    ref = meta["config"]["reference"]
    att = s["attitude_deg"]
    for axis, sd in (("roll", ref["roll_pitch_sigma_deg"]), ("pitch", ref["roll_pitch_sigma_deg"]),
                     ("yaw", ref["yaw_sigma_deg"])):
        assert abs(att[axis]["sigma"] - sd) < 0.2 * sd
    assert abs(s["position_m"]["north"]["sigma"] - ref["pos_sigma_m"]) < 0.2 * ref["pos_sigma_m"]
    assert set(s["phases"]) == {"static", "turns", "straight"}
