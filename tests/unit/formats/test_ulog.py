"""PX4 ULog: every ULog file of the shared data, facts checked against the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mavpost.formats.registry import open_file, sniff
from mavpost.formats.ulog import imu_from_vehicle_imu, read, read_all, ubx_from_gps_dump
from mavpost.geo.rotations import euler_from_quat
from mavpost.geo.time import gps_from_unix
from tests.datapaths import shared_data

D = "px4_ulog_pyulog/"


def _pyulog(name: str, topic: str) -> dict[str, np.ndarray]:
    from pyulog import ULog

    return ULog(str(shared_data(D + name)), [topic]).get_dataset(topic).data


def test_sample_bench_log_without_gps() -> None:
    log = read(shared_data(D + "sample.ulg"))
    imu = log.imu
    assert len(imu) == 17070
    t = imu["t_gps_s"].to_numpy()
    assert 1 / np.median(np.diff(t)) == pytest.approx(248, rel=0.02)
    # no GPS topic: boot seconds, said in a warning
    assert log.meta.extra["time_base"] == "boot"
    assert "no GPS time in the log" in log.meta.extra["warnings"][0]
    sc = _pyulog("sample.ulg", "sensor_combined")
    assert t[0] == sc["timestamp"][0] * 1e-6
    np.testing.assert_array_equal(imu["gyro_y_rps"], sc["gyro_rad[1]"].astype(float))
    np.testing.assert_array_equal(imu["acc_z_mps2"], sc["accelerometer_m_s2[2]"].astype(float))
    assert np.median(imu["acc_z_mps2"]) == pytest.approx(-9.81, abs=0.3)  # on the bench, FRD
    assert log.receiver_pvt is None
    ref = log.reference
    assert ref is not None and len(ref) == 6461
    va = _pyulog("sample.ulg", "vehicle_attitude")
    q = np.column_stack([va[f"q[{i}]"] for i in range(4)]).astype(float)
    np.testing.assert_allclose(ref.table["yaw_rad"], euler_from_quat(q)[2], atol=1e-12)
    used = log.meta.extra["contents"]["used"]
    assert used["imu"] == "sensor_combined"
    assert "ekf2_innovations" in log.meta.extra["contents"]["not_used"]


def test_small_log_gps_time_and_solution() -> None:
    log = read(shared_data(D + "sample_log_small.ulg"))
    pvt = log.receiver_pvt
    assert len(pvt) == 32 and set(pvt["fix"]) == {3} and set(pvt["n_sat"]) <= {14, 15}
    assert 1 / np.median(np.diff(pvt["t_gps_s"])) == pytest.approx(5.0, rel=0.01)
    # first message: time_utc_usec 1618986658600345, lat 634170622e-7, alt_ellipsoid 106766 mm
    assert pvt["t_gps_s"].iloc[0] == pytest.approx(gps_from_unix(1618986658.600345), abs=1e-6)
    assert np.degrees(pvt["lat_rad"].iloc[0]) == pytest.approx(63.4170622, abs=1e-9)
    assert pvt["h_m"].iloc[0] == pytest.approx(106.766, abs=1e-9)
    assert pvt["vel_acc_mps"].iloc[0] == pytest.approx(0.651, abs=1e-6)  # s_variance_m_s
    assert log.meta.extra["time_base"] == "gps"
    # the boot clock maps to GPS time: GPS messages arrive after their solution time, by
    # a few ms at the least (the envelope) and more at the median
    assert 0.0 <= log.meta.extra["median_gps_delay_s"] < 0.1
    assert "32 messages, offset" in log.meta.extra["time_from"]  # 6.5 s: too short for a rate
    imu = log.imu
    t = imu["t_gps_s"].to_numpy()
    assert len(imu) == 1298 and (len(t) - 1) / (t[-1] - t[0]) == pytest.approx(200, rel=0.02)
    assert imu["t_gps_s"].iloc[0] == pytest.approx(gps_from_unix(1618986658.6) - 0.15, abs=0.2)
    assert log.baro is not None and log.airspeed is not None
    assert log.baro["pressure_pa"].median() == pytest.approx(
        np.median(_pyulog("sample_log_small.ulg", "vehicle_air_data")["baro_pressure_pa"]))


def test_sitl_log_groundtruth_and_parameters() -> None:
    path = shared_data(D + "sample_logging_tagged_and_default_params.ulg")
    log, sols = read_all(path)
    assert log.meta.lever_arm_ba_b_m == (0.0, 0.0, 0.0)
    assert log.meta.extra["parameters"]["IMU_GYRO_RATEMAX"] == 800
    gt = sols["groundtruth"]
    assert len(gt) == 1078
    # simulated: the estimator's attitude follows the simulator's truth closely
    ref = log.reference.table
    yaw_gt = np.interp(ref["t_gps_s"], gt.table["t_gps_s"], np.unwrap(gt.table["yaw_rad"]))
    err = np.angle(np.exp(1j * (ref["yaw_rad"].to_numpy() - yaw_gt)))
    assert np.degrees(np.median(np.abs(err))) < 2.0
    assert np.degrees(np.nanmax(np.abs(ref["roll_rad"] - np.interp(
        ref["t_gps_s"], gt.table["t_gps_s"], gt.table["roll_rad"])))) < 2.0
    lat_gt = np.degrees(gt.table["lat_rad"].dropna().iloc[0])
    assert lat_gt == pytest.approx(47.3977, abs=1e-3)  # PX4 SITL's default home, Zurich
    assert len(log.receiver_pvt) == 190
    op = open_file(path)
    assert op.format == "ulog" and list(op.solutions) == ["groundtruth"]


def test_appended_log() -> None:
    path = shared_data(D + "sample_appended_multiple.ulg")
    assert sniff(path) == "ulog"
    log = read(path)
    assert len(log.imu) == 2373
    t = log.imu["t_gps_s"].to_numpy()
    assert t[-1] - t[0] == pytest.approx(9.6, abs=0.3)


def test_cut_log_reads_to_the_last_complete_message(tmp_path: Path) -> None:
    data = shared_data(D + "sample_log_small.ulg").read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[: len(data) // 2 + 7])
    log = read(cut)
    full = read(shared_data(D + "sample_log_small.ulg"))
    n = len(log.imu)
    assert 0 < n < len(full.imu)
    np.testing.assert_array_equal(log.imu.to_numpy()[:, 1:], full.imu.to_numpy()[:n, 1:])
    # the GPS time fit sees fewer GPS messages: the same to a few ms
    np.testing.assert_allclose(log.imu["t_gps_s"], full.imu["t_gps_s"][:n], rtol=0, atol=5e-3)
    w = log.meta.extra["warnings"]
    assert len(w) == 1 and "ends inside a ULog message at byte" in w[0] and "GPST" in w[0]


def test_imu_topic_rates_and_vehicle_imu_deltas() -> None:
    log = read(shared_data(D + "sample_log_small.ulg"))
    rates = log.meta.extra["imu_topic_rates_hz"]
    # the logger's profile keeps the per-sensor topics at 1-2 Hz; sensor_combined ~205 Hz
    assert rates["sensor_combined"] == pytest.approx(204.58, abs=0.01)
    assert rates["vehicle_imu"] == pytest.approx(2.0, abs=0.01)
    assert rates["sensor_accel[2]"] == pytest.approx(1.0, abs=0.001)
    assert set(rates) == {"sensor_combined", "vehicle_imu", "vehicle_imu[1]", "vehicle_imu[2]",
                          "sensor_accel", "sensor_accel[1]", "sensor_accel[2]", "sensor_gyro",
                          "sensor_gyro[1]", "sensor_gyro[2]"}
    assert log.meta.extra["contents"]["used"]["imu"] == "sensor_combined"
    vi = _pyulog("sample_log_small.ulg", "vehicle_imu")
    imu = imu_from_vehicle_imu(vi, lambda us: np.asarray(us, dtype=np.float64) * 1e-6)
    assert len(imu) == 12
    # first sample: delta_velocity z −0.0471799 m/s over 4930 µs
    assert imu["acc_z_mps2"].iloc[0] == pytest.approx(-0.047179945 / 4930e-6, rel=1e-6)
    assert imu["t_gps_s"].iloc[0] == pytest.approx(20.830221)
    # the same specific force as sensor_combined, to the vibration level
    assert imu["acc_z_mps2"].median() == pytest.approx(
        np.median(_pyulog("sample_log_small.ulg", "sensor_combined")["accelerometer_m_s2[2]"]),
        abs=0.1)


def test_gps_dump_bytes_read_as_ubx(tmp_path: Path) -> None:
    """gps_dump as PX4 logs it (uint8 len, top bit = to the receiver; uint8[79] data),
    built from the first 40 kB of the walk's u-blox file with commands interleaved."""
    from mavpost.formats.ubx import read as read_ubx
    from mavpost.formats.ubx import read_stream

    ubx = shared_data("gnss_imu_walk_0827/gnss_1730.ubx").read_bytes()[:40000]
    chunks = [ubx[k:k + 79] for k in range(0, len(ubx), 79)]
    rows = []
    for k, c in enumerate(chunks):
        rows.append((0, len(c), c))
        if k % 50 == 7:  # a command to the receiver: not part of its stream
            rows.append((0, 0x80 | 8, b"\xb5\x62\x06\x01\x03\x00\xf1\x00"))
        if k % 60 == 3:  # a second receiver
            rows.append((1, 10, b"\x00" * 10))
    d: dict[str, np.ndarray] = {"timestamp": np.arange(len(rows), dtype=np.uint64),
                                "instance": np.array([r[0] for r in rows], np.uint8),
                                "len": np.array([r[1] for r in rows], np.uint8)}
    for i in range(79):
        d[f"data[{i}]"] = np.array([r[2][i] if i < len(r[2]) else 0 for r in rows], np.uint8)
    raw = ubx_from_gps_dump(d)
    assert raw == ubx
    cut = tmp_path / "walk40k.ubx"
    cut.write_bytes(ubx)
    a, b = read_stream(tmp_path / "x.ulg", raw).gnss_obs, read_ubx(cut).gnss_obs
    assert len(a) == len(b) > 500
    pd.testing.assert_frame_equal(a, b)
