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


def test_estimated_boresight_is_relative_to_the_gyros_sensing_axes(tmp_path: Path) -> None:
    """tdcp20 on the sample flight: the estimate is the simulated boresight seen from the
    MEMS gyro triad's sensing axes, C_sb C_br (C_sb from the truth's gyro sensitivity
    matrix, read here for checking only), not from the IMU case — in roll the two are
    0.1° apart on this IMU.  Pitch also takes in a share of the accelerometer x axis's
    lean towards z (not modelled by the filter, it looks like a pitch tilt plus an x bias
    while the vertical specific force stays near 1 g), give or take the filter's own
    constant error with an ideal IMU (0.012° in pitch, benchmarks/bench_boresight.py)."""
    from mavpost.evaluate.align import BORESIGHT_FRAME
    from mavpost.geo.rotations import C_from_euler, euler_from_C
    from mavpost.sim.imu_model import sensing_frame

    d = sample_data_dir()
    meta = json.loads((d / "truth.json").read_text())
    sol, js = tmp_path / "tdcp20.csv", tmp_path / "c.json"
    r = CliRunner()
    res = r.invoke(cli, ["process", "log", str(d / "flight.obs"), str(d / "flight.nav"),
                         str(d / "flight.mcap"), "--filter", "tdcp20", "--rate", "10",
                         "-o", str(sol)])
    assert res.exit_code == 0, res.output
    res = r.invoke(cli, ["compare", "reference", str(sol), "--reference",
                         str(d / "reference.csv"), "--boresight", "estimate", "--json", str(js)])
    assert res.exit_code == 0, res.output
    assert "gyros, not its case" in res.output
    b = json.loads(js.read_text())["solutions"][0]["boresight"]
    assert b["relative_to"] == BORESIGHT_FRAME
    got = np.asarray(b["roll_pitch_yaw_deg"])
    sim = np.asarray(meta["config"]["reference"]["boresight_deg"])
    ic = meta["imu_constants"]
    C_sb = sensing_frame(ic["gyro_M"])
    seen = np.degrees(euler_from_C(C_sb @ np.asarray(C_from_euler(*np.radians(sim)))))
    assert abs(got[0] - seen[0]) < 0.05 < abs(got[0] - sim[0])
    # yaw: the gyro frame is 0.04° from the case, the filter's own constant yaw error
    # with an ideal IMU as large (-0.035°): it tells the two frames apart in roll only
    assert abs(got[2] - seen[2]) < 0.1
    lean = float(np.degrees(np.asarray(ic["acc_M"])[0][2]))
    assert -0.03 < got[1] - seen[1] < lean + 0.03
