"""ROS 1 bags (2.0 and 1.2, damaged index, cut files) and ROS 2 bags/MCAP."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavpost.errors import ConfigError, FormatError
from mavpost.formats.registry import open_log, sniff
from mavpost.formats.rosbag import C_FRD_FLU, read_bag
from mavpost.geo.rotations import C_from_euler, euler_from_C
from mavpost.geo.time import gps_from_unix, utc_from_gps
from mavpost.log import FlightLog
from tests.datapaths import shared_data

HUSKY = "ros1_husky_robot_localization/test1.bag"
MATCHER = "laser/rosbag1-hokuyo-scan-tools/laser_scan_matcher_demo.bag"
SPARSIFIER = "laser/rosbag1-hokuyo-scan-tools/laser_scan_sparsifier_demo.bag"
N_ROS2 = 1200  # messages (in time order) of the husky bag copied into the ROS 2 test bags


@pytest.fixture(scope="module")
def husky() -> FlightLog:
    return read_bag(shared_data(HUSKY))


def test_husky_topics_counts_and_rates(husky: FlightLog) -> None:
    ex = husky.meta.extra["rosbag"]
    assert ex["used"] == {"imu": "/imu/data", "gnss": "/fix",
                          "odometry": "/husky_velocity_controller/odom"}
    assert {k: v["messages"] for k, v in ex["topics"].items()} == {
        "/imu/data": 11865, "/husky_velocity_controller/odom": 3952, "/fix": 989}
    assert len(husky.imu) == 11865 and len(husky.receiver_pvt) == 989
    assert len(husky.odometry) == 3952 and len(husky.reference.table) == 11865
    t = husky.imu["t_gps_s"].to_numpy()
    assert 1 / np.median(np.diff(t)) == pytest.approx(30.0, rel=0.01)
    assert t[-1] - t[0] == pytest.approx(395.3, abs=0.5)
    tf = husky.receiver_pvt["t_gps_s"].to_numpy()
    assert 1 / np.median(np.diff(tf)) == pytest.approx(2.5, rel=0.01)
    # start 2015-05-21 19:11:38 UTC; GPS time is 16 s ahead of UTC then
    assert utc_from_gps(t[0]) == pytest.approx(gps_from_unix(1432235498.0) - 16.0, abs=1.0)
    assert t[0] - utc_from_gps(t[0]) == 16.0
    assert husky.meta.extra["warnings"] == []


def test_husky_values_match_rosbags_deserialisation(husky: FlightLog) -> None:
    from rosbags.highlevel import AnyReader

    with AnyReader([shared_data(HUSKY)]) as r:
        conn = {c.topic: c for c in r.connections}
        imu = [r.deserialize(raw, c.msgtype) for k, (c, _, raw) in
               zip(range(200), r.messages(connections=[conn["/imu/data"]]), strict=False)]
        fix = [r.deserialize(raw, c.msgtype) for c, _, raw in
               r.messages(connections=[conn["/fix"]])]
    acc_flu = np.array([[m.linear_acceleration.x, m.linear_acceleration.y,
                         m.linear_acceleration.z] for m in imu])
    gyr_flu = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                        for m in imu])
    # FLU → FRD: y and z change sign
    np.testing.assert_array_equal(husky.imu[["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]]
                                  .to_numpy()[:200], acc_flu * [1, -1, -1])
    np.testing.assert_array_equal(husky.imu[["gyro_x_rps", "gyro_y_rps", "gyro_z_rps"]]
                                  .to_numpy()[:200], gyr_flu * [1, -1, -1])
    lat = np.array([m.latitude for m in fix])
    np.testing.assert_array_equal(husky.receiver_pvt["lat_rad"].to_numpy(), np.radians(lat))
    np.testing.assert_array_equal(husky.receiver_pvt["h_m"].to_numpy(),
                                  [m.altitude for m in fix])
    stamp = imu[0].header.stamp
    assert husky.imu["t_gps_s"].iloc[0] == pytest.approx(
        gps_from_unix(stamp.sec + stamp.nanosec * 1e-9), abs=1e-6)


def test_husky_attitude_and_accelerometer_agree_on_gravity(husky: FlightLog) -> None:
    # the IMU's orientation (ENU/FLU) turned into C_nb (NED/FRD) must map the measured
    # specific force onto "up" (-z in NED): a check of both frame conversions
    r = husky.reference.table
    C_nb = C_from_euler(r["roll_rad"].to_numpy(), r["pitch_rad"].to_numpy(),
                        r["yaw_rad"].to_numpy())
    f_b = husky.imu[["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]].to_numpy()
    f_n = np.einsum("nij,nj->ni", C_nb, f_b)
    med = np.median(f_n, axis=0)
    assert abs(med[0]) < 0.1 and abs(med[1]) < 0.1
    assert med[2] == pytest.approx(-9.80, abs=0.05)


def test_ros_orientation_convention() -> None:
    from mavpost.formats.rosbag import _C_nb_from_ros

    # ROS identity: body x (forward) along ENU east → yaw 90° in NED, level
    roll, pitch, yaw = euler_from_C(_C_nb_from_ros(np.array([[0.0, 0.0, 0.0, 1.0]]))[0])
    assert (roll, pitch) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert yaw == pytest.approx(np.pi / 2, abs=1e-12)
    # ROS yaw +30° (counter-clockwise from east, towards north) → heading 60° (from north)
    h = np.radians(30.0) / 2
    _, _, yaw = euler_from_C(_C_nb_from_ros(np.array([[0.0, 0.0, np.sin(h), np.cos(h)]]))[0])
    assert np.degrees(yaw) == pytest.approx(60.0, abs=1e-9)
    np.testing.assert_array_equal(C_FRD_FLU @ [1.0, 2.0, 3.0], [1.0, -2.0, -3.0])


def test_husky_odometry_in_the_z_down_frame(husky: FlightLog) -> None:
    od = husky.odometry
    # last message: x -15.7929, y -19.6731 (FLU odom) and yaw from q = (0, 0, -0.9562, -0.2926)
    last = od.iloc[-1]
    assert (last.x_o_m, last.y_o_m, last.z_o_m) == pytest.approx((-15.792890, 19.673142, 0.0),
                                                                 abs=1e-6)
    ros_yaw = 2 * np.arctan2(-0.9562212154897196, -0.29264481380568363)
    assert np.cos(last.yaw_rad + ros_yaw) == pytest.approx(1.0, abs=1e-9)  # yaw sign flips


def test_laser_matcher_bag_with_a_bad_index() -> None:
    log = read_bag(shared_data(MATCHER))
    L = log.laser
    assert L is not None and L.ranges_m.shape == (360, 681)
    assert (L.angles_rad[0], L.angles_rad[-1]) == pytest.approx((-2.0862, 2.0862), abs=1e-4)
    assert np.diff(L.angles_rad).mean() == pytest.approx(0.006136, abs=1e-6)
    assert L.max_range_m == pytest.approx(5.6, abs=1e-6)
    assert np.nanmax(L.ranges_m) == pytest.approx(5.468, abs=1e-3)
    assert np.isnan(L.ranges_m).mean() == pytest.approx(0.054, abs=0.002)
    assert np.median(np.diff(L.t_gps_s)) == pytest.approx(0.1, abs=1e-3)
    assert L.t_gps_s[-1] - L.t_gps_s[0] == pytest.approx(35.8, abs=0.1)
    assert utc_from_gps(L.t_gps_s[0]) - gps_from_unix(0.0) + utc_from_gps(gps_from_unix(0.0)) > 0
    notes = log.meta.extra["rosbag"]["notes"]
    assert "says 5560 data bytes for 278 entries" in notes[0]


def test_laser_sparsifier_bag_format_12() -> None:
    log = read_bag(shared_data(SPARSIFIER))
    L = log.laser
    assert log.meta.extra["rosbag"]["bag_format"] == "ROS 1 bag 1.2"
    assert L is not None and L.ranges_m.shape == (123, 512)
    assert (L.angles_rad[0], L.angles_rad[-1]) == pytest.approx((-1.5708, 1.5647), abs=1e-4)
    assert np.isnan(L.ranges_m).mean() == pytest.approx(0.022, abs=0.002)
    assert L.t_gps_s[-1] - L.t_gps_s[0] == pytest.approx(12.2, abs=0.1)


def test_cut_bags_read_to_the_last_complete_chunk(husky: FlightLog, tmp_path: Path) -> None:
    data = shared_data(HUSKY).read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    log = read_bag(cut)
    w = log.meta.extra["warnings"]
    assert len(w) == 1 and "ends inside a ROS bag record at byte" in w[0] and "GPST" in w[0]
    full = husky
    n = len(log.imu)
    assert 0 < n < len(full.imu)
    np.testing.assert_array_equal(log.imu.to_numpy(), full.imu.to_numpy()[:n])
    v12 = shared_data(SPARSIFIER).read_bytes()
    cut12 = tmp_path / "cut12.bag"
    cut12.write_bytes(v12[:100_000])
    log12 = read_bag(cut12)
    assert 0 < len(log12.laser) < 123
    assert "last complete record" in log12.meta.extra["warnings"][0]
    head = tmp_path / "head.bag"
    head.write_bytes(data[:10])
    with pytest.raises(FormatError, match=r"head\.bag, byte 0"):
        read_bag(head)


def test_topic_override_and_registry(tmp_path: Path) -> None:
    assert sniff(shared_data(HUSKY)) == "rosbag"
    path = shared_data(SPARSIFIER)
    assert sniff(path) == "rosbag"
    with pytest.raises(ConfigError, match="is sensor_msgs/msg/LaserScan, not sensor_msgs/msg/Imu"):
        read_bag(path, {"imu": "scan"})
    with pytest.raises(ConfigError, match=r"no topic '/scan' for laser; topics: scan \("):
        open_log([path], options={"rosbag": {"topics": {"laser": "/scan"}}})
    log = open_log([path], options={"rosbag": {"topics": {"laser": "scan"}}})
    assert log.laser is not None and len(log.laser) == 123
    with pytest.raises(ConfigError, match="kinds"):
        read_bag(path, {"camera": "/x"})


@pytest.fixture(scope="module")
def ros2_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The husky bag's /fix and odometry messages in ROS 2 bags (SQLite 3 and MCAP),
    converted message by message with rosbags (ROS 1 bytes → CDR)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from mavpost.formats.rosbag import _walk_v2

    path = shared_data(HUSKY)
    walk = _walk_v2(path, path.read_bytes())
    ros2 = get_typestore(Stores.ROS2_HUMBLE)
    d = tmp_path_factory.mktemp("ros2")
    out = {}
    for storage, plugin in (("sqlite3", StoragePlugin.SQLITE3), ("mcap", StoragePlugin.MCAP)):
        names = ("/fix", "/husky_velocity_controller/odom")
        msgs = sorted((t, name, raw) for name in names
                      for t, raw in zip(walk.topics[name].stamps_ns, walk.topics[name].raws,
                                        strict=True))[:N_ROS2]
        with Writer(d / storage, version=8, storage_plugin=plugin) as w:
            conns = {n: w.add_connection(n, walk.topics[n].msgtype, typestore=ros2)
                     for n in names}
            for t, name, raw in msgs:  # in time order, as a recorder writes them
                w.write(conns[name], t, ros2.ros1_to_cdr(raw, walk.topics[name].msgtype))
        out[storage] = next(p for p in (d / storage).iterdir() if p.suffix in (".db3", ".mcap"))
    return out


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bags_read_like_the_ros1_bag(ros2_bags: dict[str, Path], husky: FlightLog,
                                          storage: str, tmp_path: Path) -> None:
    path = ros2_bags[storage]
    assert sniff(path) == "rosbag"
    log = read_bag(path)
    assert log.meta.extra["rosbag"]["bag_format"] == "ROS 2 bag"
    n_fix, n_odom = len(log.receiver_pvt), len(log.odometry)
    assert n_fix + n_odom == N_ROS2 and n_fix > 200
    np.testing.assert_array_equal(log.receiver_pvt.to_numpy(),
                                  husky.receiver_pvt.to_numpy()[:n_fix])
    np.testing.assert_allclose(log.odometry.to_numpy(), husky.odometry.to_numpy()[:n_odom],
                               rtol=0, atol=1e-12)
    if storage == "mcap":  # the same file alone, without its metadata.yaml
        alone = tmp_path / "alone.mcap"
        alone.write_bytes(path.read_bytes())
        assert sniff(alone) == "rosbag"
        log2 = read_bag(alone)
        assert log2.meta.extra["rosbag"]["bag_format"] == "ROS 2 MCAP"
        np.testing.assert_array_equal(log2.receiver_pvt.to_numpy(),
                                      husky.receiver_pvt.to_numpy()[:n_fix])
        cut = tmp_path / "cut.mcap"
        raw = path.read_bytes()
        cut.write_bytes(raw[:-200])  # the summary at the end is cut, the data chunk is whole
        log3 = read_bag(cut)
        assert (len(log3.receiver_pvt), len(log3.odometry)) == (n_fix, n_odom)
        assert "ends inside an MCAP record" in log3.meta.extra["warnings"][0]
        cut.write_bytes(raw[: len(raw) // 2])  # inside the only data chunk: nothing complete
        with pytest.raises(FormatError, match=r"cut\.mcap, byte \d+: no complete MCAP chunk"):
            read_bag(cut)
