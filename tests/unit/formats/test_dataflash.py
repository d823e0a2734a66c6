"""ArduPilot DataFlash: both real logs of the shared data, checked against pymavlink."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavpost.formats.dataflash import read, read_all
from mavpost.formats.registry import open_file, sniff
from mavpost.geo.time import SECONDS_PER_WEEK
from mavpost.log import FlightLog
from tests.datapaths import shared_data

COPTER = "ardupilot_erle_flights/arducopter_218.BIN"
PLANE = "ardupilot_erle_flights/arduplane_05_12_2014_E.BIN"


@pytest.fixture(scope="module")
def copter() -> tuple[FlightLog, dict]:
    return read_all(shared_data(COPTER))


def _pymavlink(path: Path, mtype: str, n: int) -> list:
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(path), zero_time_base=False)
    out = []
    while len(out) < n:
        m = r.recv_match(type=mtype)
        if m is None:
            break
        out.append(m)
    return out


def test_copter_counts_values_and_time(copter: tuple[FlightLog, dict]) -> None:
    log, sols = copter
    assert len(log.imu) == 16750 and len(log.receiver_pvt) == 1816
    assert len(sols["ahr2"]) == 3022 and len(sols["att"]) == 3350
    assert len(log.reference) == 3350 and log.reference.config["source"].startswith("EKF1")
    imu = _pymavlink(shared_data(COPTER), "IMU", 300)
    np.testing.assert_array_equal(log.imu["gyro_x_rps"][:300], [m.GyrX for m in imu])
    np.testing.assert_array_equal(log.imu["acc_z_mps2"][:300], [m.AccZ for m in imu])
    gps = _pymavlink(shared_data(COPTER), "GPS", 1)[0]
    pvt = log.receiver_pvt.iloc[0]
    # first fix: week 1821, 471293.4 s of week, 42.8537722 N -2.644997 E, 517.45 m AMSL, 5 sats
    assert pvt.t_gps_s == pytest.approx(1821 * SECONDS_PER_WEEK + 471293.4, abs=1e-6)
    assert np.degrees(pvt.lat_rad) == pytest.approx(gps.Lat, abs=1e-12) == 42.8537722
    assert pvt.h_m == pytest.approx(517.45) and pvt.n_sat == 5 and pvt.fix == 3
    assert np.median(np.diff(log.receiver_pvt["t_gps_s"])) == pytest.approx(0.2, abs=1e-6)
    # the boot clock of this board runs 8.3 % slow against GPS time: the fit says so
    ex = log.meta.extra
    assert ex["time_from"] == "GPS week/ms (1816 messages, line)"
    assert ex["boot_rate_error_ppm"] == pytest.approx(83200, abs=300)
    assert any("8.32 % slow" in w for w in ex["warnings"])
    assert any("above mean sea level" in w for w in ex["warnings"])
    # IMU messages every 20 ms of boot time, i.e. 46.2 Hz of GPS time
    t = log.imu["t_gps_s"].to_numpy()
    assert (len(t) - 1) / (t[-1] - t[0]) == pytest.approx(50 / 1.0832, rel=1e-3)
    assert log.meta.extra["parameters"]["SYSID_SW_MREV"] == 120.0
    assert "UBX1" in ex["contents"]["not_used"]
    assert log.gnss_obs is None and not {"GRXH", "GRXS", "GRAW"} & set(ex["contents"]["found"])
    # accuracies: the UBX3 message written just before each GPS (first: 3.401 m, 2.488 m,
    # 0.77 m/s in pymavlink's own walk)
    assert ex["contents"]["used"]["receiver_pvt"] == "GPS (fix ≥ 2D) + UBX3"
    assert pvt.h_acc_m == pytest.approx(3.401, abs=1e-5)
    assert pvt.v_acc_m == pytest.approx(2.488, abs=1e-5)
    assert pvt.vel_acc_mps == pytest.approx(0.77, abs=1e-6)
    assert log.receiver_pvt[["h_acc_m", "v_acc_m", "vel_acc_mps"]].notna().all().all()
    assert log.receiver_pvt["vel_acc_mps"].median() == pytest.approx(0.32, abs=1e-6)


def test_copter_reference_agrees_with_the_flown_attitude(copter: tuple[FlightLog, dict]) -> None:
    log, sols = copter
    ref, att = log.reference.table, sols["att"].table
    droll = np.degrees(ref["roll_rad"].to_numpy() - att["roll_rad"].to_numpy())
    assert np.median(np.abs(droll)) < 2.0  # EKF1 vs DCM: a few degrees, not a truth test
    assert ref["lat_rad"].notna().mean() > 0.8  # AHR2 position interpolated


def test_plane_log_ends_inside_a_message() -> None:
    log = read(shared_data(PLANE))
    assert len(log.imu) == 7675
    assert set(log.receiver_pvt["fix"]) == {3}  # no-fix rows (Status 1, week 0) left out
    warn = log.meta.extra["warnings"]
    assert any("ends inside a DataFlash message at byte 1794025" in w for w in warn)
    assert sniff(shared_data(PLANE)) == "dataflash"
    op = open_file(shared_data(PLANE))
    assert set(op.solutions) == {"ahr2", "att"}


def test_cut_and_damaged_copies(tmp_path: Path, copter: tuple[FlightLog, dict]) -> None:
    data = shared_data(COPTER).read_bytes()
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[: len(data) // 2 + 5])
    log = read(cut)
    n = len(log.imu)
    assert 0 < n < len(copter[0].imu)
    np.testing.assert_array_equal(log.imu.to_numpy()[:, 1:], copter[0].imu.to_numpy()[:n, 1:])
    assert any("ends inside a DataFlash message" in w for w in log.meta.extra["warnings"])
    bad = tmp_path / "bad.bin"
    k = len(data) // 3
    bad.write_bytes(data[:k] + b"\x00" * 700 + data[k:])
    log2 = read(bad)
    assert len(log2.imu) >= len(copter[0].imu) - 2
    assert any("bytes that are not DataFlash" in w for w in log2.meta.extra["warnings"])
