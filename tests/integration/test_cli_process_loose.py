"""``mavpost process log --filter loose``: the loosely-coupled filter on the sample flight
(against its truth) and on the real PX4, ArduPilot and ROS logs of the shared data
(against the onboard estimator's attitude, through ``mavpost compare reference``)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.errors import DataError
from mavpost.formats.registry import open_log
from mavpost.formats.solution_csv import read_solution_csv
from mavpost.fusion.config import load_config
from mavpost.fusion.loose import DEFAULT_POS_SIGMA_M, receiver_fixes, run_loose
from mavpost.geo.rotations import angle_wrap
from tests.datapaths import shared_data
from tests.flights import sample_flight_cut, truth_errors

ROOT = Path(__file__).resolve().parents[2]
PROFILE = str(ROOT / "examples" / "mems_icm20948.toml")
T_END_S = 180.0


def run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(cli, list(args))
    return res.exit_code, res.stdout, res.stderr


def attitude_vs_reference(sol: pd.DataFrame, ref: pd.DataFrame, axis: str) -> np.ndarray:
    """Solution minus reference angle, degrees, at the solution's times."""
    t = sol["t_gps_s"].to_numpy()
    r = np.interp(t, ref["t_gps_s"].to_numpy(), np.unwrap(ref[axis].to_numpy()))
    return np.degrees(angle_wrap(sol[axis].to_numpy() - r))


def test_loose_on_the_sample_flight_against_its_truth() -> None:
    """Aided by mavpost's own SPP + TDCP velocity (the flight has only raw GNSS): the
    heading is found by matching velocity changes on the take-off roll, and the
    attitude is then within the GNSS/INS bounds of the tightly-coupled filter's test
    (the loose filter sees the same flight through a noisier, correlated position)."""
    cut, truth = sample_flight_cut(T_END_S)
    t0 = float(cut.imu["t_gps_s"].iloc[0])
    res = run_loose(cut, load_config("loose", cut.meta.sensor_specs))
    cfg = res.config
    assert cfg["states"] == 18 and cfg["alignment"] == "static"
    assert cfg["aiding_source"].startswith("mavpost SPP")
    th = cfg["t_heading_valid_gps_s"] - t0
    assert 55.0 < th < 75.0  # the take-off roll begins at about 60 s
    tab = res.solution.table
    assert "clk_m" not in tab.columns and tab["yaw_rad"].isna().sum() > 0
    e = truth_errors(tab, truth, th + 20.0)
    assert np.all(np.sqrt(np.mean(e["att_deg"] ** 2, axis=0)) < [0.6, 0.6, 1.0])
    assert np.all(np.abs(e["att_deg"]) < [1.5, 1.5, 2.5])
    assert np.sqrt(np.mean(e["vel"] ** 2)) < 0.1
    assert np.mean(np.abs(e["att_deg"]) > 3 * e["att_sigma_deg"]) < 0.05
    assert np.mean(np.abs(e["pos"]) > 3 * e["pos_sigma"]) < 0.05
    m = res.measurements
    assert set(m["kind"]) == {"pos", "vel"} and set(m["sat"]) == {"n", "e", "d"}
    assert m["used"].mean() > 0.95


def test_px4_ulog_at_rest(tmp_path: Path) -> None:
    """sample_log_small.ulg: 6.5 s on the ground with 32 vehicle_gps_position fixes.
    Both estimators level on the same accelerometer, so roll and pitch agree up to what
    the onboard filter has learnt of the accelerometer bias (a calibrated sensor's
    residual bias, below 0.1 m/s², i.e. 0.6°) — 1° is the bound; without a manoeuvre
    no heading is found."""
    ulg = shared_data("px4_ulog_pyulog/sample_log_small.ulg")
    out = tmp_path / "px4.csv"
    code, stdout, stderr = run("process", "log", str(ulg), "--filter", "loose", "--config",
                               PROFILE, "-o", str(out), "--no-progress")
    assert code == 0, stderr
    assert "loose, 18 states, aided by the receiver's own solution" in stdout
    assert "no heading found" in stdout and "192 of 192 measurements used" in stdout
    sol = read_solution_csv(out).table
    ref = open_log([ulg]).reference
    assert ref is not None and len(sol) == 1298
    assert sol["yaw_rad"].isna().all()
    for axis in ("roll_rad", "pitch_rad"):
        d = attitude_vs_reference(sol, ref.table, axis)
        assert np.max(np.abs(d)) < 1.0, axis


def test_px4_accuracy_fields_become_the_sigma() -> None:
    """The tagged ULog logs eph/epv (1.7 m … 98 m while the fix is poor): they are the
    position σ; the ArduPilot log's receiver accuracies come from its UBX3 messages; a
    receiver solution without accuracy fields gets the documented defaults."""
    cfg = load_config("loose", None, PROFILE)
    px4 = open_log([shared_data("px4_ulog_pyulog/sample_logging_tagged_and_default_params.ulg")])
    fx = receiver_fixes(px4, cfg)
    assert px4.receiver_pvt is not None
    h_acc = px4.receiver_pvt["h_acc_m"].to_numpy()
    assert fx.t_gps_s.size == 190 and fx.sigma_from == "the receiver's accuracy fields"
    np.testing.assert_allclose(fx.pos_sigma_m[:, 0], h_acc, rtol=1e-12)
    ap = open_log([shared_data("ardupilot_erle_flights/arducopter_218.BIN")])
    fa = receiver_fixes(ap, cfg)
    assert ap.receiver_pvt is not None and fa.sigma_from == "the receiver's accuracy fields"
    np.testing.assert_allclose(fa.pos_sigma_m[:, 0], ap.receiver_pvt["h_acc_m"].to_numpy(),
                               rtol=1e-12)
    bare = ap.receiver_pvt.drop(columns=[c for c in ("h_acc_m", "v_acc_m", "vel_acc_mps")
                                         if c in ap.receiver_pvt.columns])
    fa = receiver_fixes(ap.replace(receiver_pvt=bare), cfg)
    assert fa.sigma_from.startswith("defaults")
    assert np.all(fa.pos_sigma_m == np.asarray(DEFAULT_POS_SIGMA_M))
    assert np.all(np.isfinite(fa.v_n_mps))


def test_ardupilot_copter_against_its_ekf(tmp_path: Path) -> None:
    """arducopter_218.BIN (6 min, hover and short hops to 6.4 m/s), then
    ``compare reference`` against the onboard EKF's attitude.  The log holds the IMU
    at about 46 Hz (decimated from the sensor's rate, so vibration and coning are
    aliased into the integration) and the EKF fuses a magnetometer: roll and pitch
    agree to a few degrees, not to the sample flight's tenths (bound 3° 1σ)."""
    binf = shared_data("ardupilot_erle_flights/arducopter_218.BIN")
    out = tmp_path / "copter.csv"
    code, stdout, stderr = run("process", "log", str(binf), "--filter", "loose", "--config",
                               PROFILE, "-o", str(out), "--rate", "10", "--no-progress")
    assert code == 0, stderr
    assert "static alignment, heading valid from" in stdout
    code, stdout, stderr = run("compare", "reference", str(out), "--reference", str(binf))
    assert code == 0, stderr
    sig = {k: float(re.search(rf"{k} angle 1σ \[°\]\s+([0-9.]+)", stdout).group(1))
           for k in ("Roll", "Pitch")}
    assert sig["Roll"] < 3.0 and sig["Pitch"] < 3.0
    assert float(re.search(r"Velocity north RMS \[m/s\]\s+([0-9.]+)", stdout).group(1)) < 0.5


def test_ros_bag_against_the_imu_orientation(tmp_path: Path) -> None:
    """test1.bag: a Husky driving at about 1 m/s from the first fix (NavSatFix without
    velocity, 0.8 m σ), its IMU mounted with y down.  The in-motion start matches the
    specific force, so the mounting comes out of it; roll and pitch agree with the
    IMU's own orientation output within 0.6° 1σ on this nearly flat drive (bound 1.5°
    1σ, 3° at the 95th percentile)."""
    bag = shared_data("ros1_husky_robot_localization/test1.bag")
    out = tmp_path / "husky.csv"
    code, stdout, stderr = run("process", "log", str(bag), "--filter", "loose", "--config",
                               PROFILE, "-o", str(out), "--rate", "10", "--no-progress")
    assert code == 0, stderr
    assert "in-motion alignment" in stdout
    sol = read_solution_csv(out).table
    ref = open_log([bag]).reference
    assert ref is not None
    for axis in ("roll_rad", "pitch_rad"):
        d = attitude_vs_reference(sol, ref.table, axis)
        d = d - np.median(d)
        assert np.std(d) < 1.5 and np.percentile(np.abs(d), 95) < 3.0, axis
    m = pd.read_csv(tmp_path / "husky.measurements.csv")
    assert set(m["kind"]) == {"pos"}  # NavSatFix carries no velocity


def test_loose_refuses_what_it_cannot_do(tmp_path: Path) -> None:
    ulg = shared_data("px4_ulog_pyulog/sample.ulg")  # no GPS message at all
    code, _, stderr = run("process", "log", str(ulg), "--filter", "loose", "--config",
                          PROFILE, "-o", str(tmp_path / "x.csv"), "--no-progress")
    assert code != 0 and "nothing to be aided with" in stderr
    assert len(stderr.strip().splitlines()) <= 2 and "Traceback" not in stderr
    assert not (tmp_path / "x.csv").exists()
    code, _, stderr = run("process", "log", str(ulg), "--filter", "loose", "--smoother",
                          "gtsam", "-o", str(tmp_path / "x.csv"), "--no-progress")
    assert code != 0 and "use --smoother none with --filter loose" in stderr


@pytest.mark.parametrize("source", ["pos", "spp"])
def test_missing_aiding_source_is_named(source: str) -> None:
    log = open_log([shared_data("px4_ulog_pyulog/sample_log_small.ulg")])
    with pytest.raises(DataError, match=r"RTKLIB \.pos|raw GNSS observations"):
        receiver_fixes(log, load_config("loose", None, PROFILE), source)
