"""The MCAP container: exact round trip, Foxglove-compatible schemas, broken files."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import Writer

from mavpost.errors import FormatError, SchemaError
from mavpost.formats import mcap as mc
from mavpost.formats.mcap import gps_from_ns, ns_from_gps, read_mcap, write_mcap
from mavpost.log import IMU, FlightLog, LaserScans, Metadata
from tests.unit.formats.sample_logs import T0, full_log

TABLES = ["imu", "gnss_obs", "gnss_epochs", "ephemeris", "glonass_ephemeris",
          "receiver_pvt", "baro", "airspeed"]


@pytest.fixture(scope="module")
def logs() -> tuple[FlightLog, dict]:
    return full_log(np.random.default_rng(7))


def _messages(path: Path) -> list[tuple]:
    with open(path, "rb") as f:
        return list(make_reader(f).iter_messages(log_time_order=False))


@pytest.mark.parametrize("compression", ["zstd", "lz4", None])
def test_round_trip_every_channel(tmp_path: Path, logs: tuple, compression: str | None) -> None:
    log, sols = logs
    path = write_mcap(tmp_path / "f.mcap", log, sols, compression=compression)
    back, sols2 = read_mcap(path)
    assert set(back.channels()) == set(log.channels())
    for name in TABLES:
        pd.testing.assert_frame_equal(getattr(back, name), getattr(log, name), check_exact=True)
    assert "alt_m" not in back.baro.columns  # absent optional columns stay absent
    assert back.imu["counter"].dtype == np.int64
    a, b = log.laser, back.laser
    np.testing.assert_array_equal(b.t_gps_s, a.t_gps_s)
    np.testing.assert_array_equal(b.angles_rad, a.angles_rad)
    np.testing.assert_array_equal(b.ranges_m, a.ranges_m)  # NaN where NaN, float32 values exact
    np.testing.assert_array_equal(b.poses, a.poses)
    assert (b.max_range_m, b.range_sigma_m) == (a.max_range_m, a.range_sigma_m)
    assert b.ranges_m.dtype == np.float64
    pd.testing.assert_frame_equal(back.reference.table, log.reference.table, check_exact=True)
    assert back.reference.name == "truth"
    assert back.reference.config == {"filter": "truth", "q": [1e-3, 2.5], "n": 3}
    assert set(sols2) == {"eskf20", "spp"}
    for k, s in sols.items():
        pd.testing.assert_frame_equal(sols2[k].table, s.table, check_exact=True)
        assert sols2[k].name == s.name
    assert back.iono == log.iono
    m, m2 = log.meta, back.meta
    for f in ("lever_arm_ba_b_m", "C_br", "lever_arm_bl_b_m", "C_bl", "approx_r_e_m",
              "marker", "receiver", "sensor_specs", "extra"):
        assert getattr(m2, f) == getattr(m, f), f
    assert m2.sources == (*m.sources, str(path))


def test_times_exact_and_sorted(tmp_path: Path, logs: tuple) -> None:
    log, _ = logs
    path = write_mcap(tmp_path / "f.mcap", log)
    msgs = _messages(path)
    log_times = [m.log_time for _, _, m in msgs]
    assert log_times == sorted(log_times)
    imu = [(ch, m) for _, ch, m in msgs if ch.topic == "/imu"]
    ns = np.array([m.log_time for _, m in imu])
    np.testing.assert_array_equal(gps_from_ns(ns), log.imu["t_gps_s"].to_numpy())
    assert all(m.publish_time == m.log_time for _, m in imu)
    assert [m.sequence for _, m in imu] == list(range(len(imu)))
    # the first IMU message is 2024-05-03 00:00:00 on the GPS scale, POSIX epoch
    assert ns[0] == (1714694400 * 10**9)


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=-3.1e8, max_value=1.8e9, allow_nan=False))
def test_ns_conversion_is_exact(t: float) -> None:
    ns = int(ns_from_gps(t)[0])
    # nearest ns, up to the rounding of frac·1e9 in float64 (< 1e-6 ns)
    assert abs(Fraction(ns) - (Fraction(t) + 315964800) * 10**9) <= Fraction(1, 2) + 1e-6
    back = gps_from_ns(ns)[0]
    if abs(t) >= 2**23:  # float spacing > 1 ns: bit-identical
        assert back == t
    else:
        # the stamp is within 0.5 ns of t; converting back adds half a float spacing
        assert abs(back - t) <= 0.5e-9 + 0.5 * np.spacing(abs(t)) + 1e-15


def test_times_that_cannot_be_stored() -> None:
    with pytest.raises(SchemaError):
        ns_from_gps([np.nan])
    with pytest.raises(SchemaError):
        ns_from_gps([-4e8])


def test_empty_tables_and_scans(tmp_path: Path) -> None:
    laser = LaserScans(np.zeros(0), np.linspace(-1, 1, 5), np.zeros((0, 5)), 10.0)
    log = FlightLog(imu=IMU.empty(), laser=laser)
    back, sols = read_mcap(write_mcap(tmp_path / "e.mcap", log))
    pd.testing.assert_frame_equal(back.imu, IMU.empty())
    assert back.laser.ranges_m.shape == (0, 5)
    assert sols == {}
    assert back.reference is None and back.gnss_obs is None


def test_no_return_mapping(tmp_path: Path) -> None:
    r = np.array([[1.0, np.nan, np.inf, 12.0, 9.5]])
    log = FlightLog(laser=LaserScans(np.array([T0]), np.linspace(-1, 1, 5), r, 10.0))
    path = write_mcap(tmp_path / "l.mcap", log)
    back, _ = read_mcap(path)
    np.testing.assert_array_equal(back.laser.ranges_m, [[1.0, np.nan, np.nan, np.nan, 9.5]])
    (_, _, msg), = [x for x in _messages(path) if x[1].topic == "/laser/scan"]
    raw = np.frombuffer(msg.data[-4 - 5 * 4:-4], dtype="<f4")
    np.testing.assert_array_equal(raw, [1.0, np.inf, np.inf, np.inf, 9.5])  # REP 117: +inf


def test_foxglove_schema_names_and_encodings(tmp_path: Path, logs: tuple) -> None:
    log, sols = logs
    path = write_mcap(tmp_path / "f.mcap", log, sols)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        header = reader.get_header()
    assert header.profile == "ros2"
    by_topic = {c.topic: (summary.schemas[c.schema_id], c) for c in summary.channels.values()}
    expected = {
        "/imu": ("sensor_msgs/msg/Imu", "ros2msg", "cdr"),
        "/imu/temperature": ("sensor_msgs/msg/Temperature", "ros2msg", "cdr"),
        "/laser/scan": ("sensor_msgs/msg/LaserScan", "ros2msg", "cdr"),
        "/reference/fix": ("foxglove.LocationFix", "jsonschema", "json"),
        "/solutions/eskf20/fix": ("foxglove.LocationFix", "jsonschema", "json"),
        "/gnss/receiver_pvt/fix": ("foxglove.LocationFix", "jsonschema", "json"),
        "/gnss/obs": ("mavpost.GnssObsEpoch", "jsonschema", "json"),
        "/imu/saturation": ("mavpost.ImuSaturation", "jsonschema", "json"),
        "/baro": ("mavpost.Baro", "jsonschema", "json"),
        "/reference": ("mavpost.NavSolution", "jsonschema", "json"),
    }
    for topic, (name, senc, menc) in expected.items():
        schema, ch = by_topic[topic]
        assert (schema.name, schema.encoding, ch.message_encoding) == (name, senc, menc), topic
    for schema, _ in by_topic.values():
        if schema.encoding == "jsonschema":
            doc = json.loads(schema.data)
            assert doc["title"] == schema.name and doc["$id"] and doc["description"]
            assert doc["type"] == "object"
    baro = json.loads(by_topic["/baro"][0].data)
    assert "[unit: Pa]" in baro["properties"]["pressure_pa"]["description"]
    assert "GPS time on the POSIX epoch" in baro["description"]
    # every JSON message is strict JSON (no NaN tokens)
    def no_constants(c: str) -> None:
        pytest.fail(f"non-JSON constant {c}")

    for _, ch, msg in _messages(path):
        if ch.message_encoding == "json":
            json.loads(msg.data, parse_constant=no_constants)
    with open(path, "rb") as f:
        meta = next(iter(make_reader(f).iter_metadata()))
    assert meta.name == "mavpost" and meta.metadata["format"] == "mavpost-mcap"


def test_ros2msg_schemas_decode_with_mcap_ros2(tmp_path: Path, logs: tuple) -> None:
    decoder = pytest.importorskip("mcap_ros2.decoder")
    log, _ = logs
    path = write_mcap(tmp_path / "f.mcap", log)
    seen: dict[str, object] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[decoder.DecoderFactory()])
        for _, ch, msg, dec in reader.iter_decoded_messages(
                topics=["/imu", "/imu/temperature", "/laser/scan"]):
            seen.setdefault(ch.topic, (msg, dec))
    msg, imu = seen["/imu"]
    row = log.imu.iloc[0]
    assert imu.orientation_covariance[0] == -1.0
    assert (imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z) == tuple(
        row[["gyro_x_rps", "gyro_y_rps", "gyro_z_rps"]])
    assert imu.linear_acceleration.z == row["acc_z_mps2"]
    assert imu.header.stamp.sec * 10**9 + imu.header.stamp.nanosec == msg.log_time
    assert imu.header.frame_id == "base_link_frd"
    _, temp = seen["/imu/temperature"]
    first_temp = log.imu["temp_degc"].dropna().iloc[0]
    assert temp.temperature == first_temp
    _, scan = seen["/laser/scan"]
    assert len(scan.ranges) == 91 and scan.range_max == pytest.approx(30.0)
    assert scan.angle_min == pytest.approx(-np.pi / 2)
    assert scan.angle_max == pytest.approx(np.pi / 2)
    r0 = log.laser.ranges_m[0]
    got = np.array(scan.ranges)
    np.testing.assert_array_equal(np.isinf(got), np.isnan(r0))
    np.testing.assert_array_equal(got[~np.isnan(r0)], r0[~np.isnan(r0)])


def test_location_fix_content(tmp_path: Path, logs: tuple) -> None:
    log, _ = logs
    path = write_mcap(tmp_path / "f.mcap", log)
    fixes = [(m, json.loads(m.data)) for _, ch, m in _messages(path)
             if ch.topic == "/reference/fix"]
    m, fix = fixes[0]
    row = log.reference.table.iloc[0]
    assert fix["latitude"] == np.degrees(row["lat_rad"])
    assert fix["altitude"] == row["h_m"]
    assert fix["timestamp"]["sec"] * 10**9 + fix["timestamp"]["nsec"] == m.log_time
    assert fix["position_covariance_type"] == 2
    assert fix["position_covariance"][4] == pytest.approx(row["pn_sigma_m"] ** 2)  # north in ENU


def test_truncated_file(tmp_path: Path) -> None:
    # a recording cut by a power loss: read up to its last complete chunk, with a warning
    log, _ = full_log(np.random.default_rng(8), n_imu=12000, n_scans=600)  # several chunks
    data = write_mcap(tmp_path / "f.mcap", log).read_bytes()
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[: len(data) // 2])
    got = read_mcap(bad)[0]
    warn = got.meta.extra["warnings"]
    assert len(warn) == 1 and "cut.mcap: the file ends inside an MCAP record at byte" in warn[0]
    assert "read up to the last complete chunk" in warn[0] and "GPST" in warn[0]
    n = len(got.imu)
    assert 0 < n < len(log.imu)
    pd.testing.assert_frame_equal(got.imu, log.imu.iloc[:n].reset_index(drop=True))
    t_cut = got.imu["t_gps_s"].iloc[-1]
    assert got.gnss_obs["t_gps_s"].max() <= t_cut + 1.0
    bad.write_bytes(data[:300])  # inside the header records: nothing to read
    with pytest.raises(FormatError, match=r"cut\.mcap, byte \d+: truncated MCAP"):
        read_mcap(bad)


@pytest.mark.parametrize("where", [0.01, 0.5, 0.9])
def test_garbled_file(tmp_path: Path, logs: tuple, where: float) -> None:
    log, _ = logs
    data = bytearray(write_mcap(tmp_path / "f.mcap", log).read_bytes())
    k = int(len(data) * where)
    data[k:k + 100] = bytes(b ^ 0x5A for b in data[k:k + 100])
    bad = tmp_path / "garbled.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(FormatError, match=r"garbled\.mcap, byte \d+: corrupt MCAP record"):
        read_mcap(bad)


def test_not_mcap_and_foreign_mcap(tmp_path: Path) -> None:
    txt = tmp_path / "a.mcap"
    txt.write_text("hello")
    with pytest.raises(FormatError, match="not an MCAP file"):
        read_mcap(txt)
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        s = w.register_schema("x", "jsonschema", b"{}")
        c = w.register_channel("/x", "json", s)
        w.add_message(c, 1, b"{}", 1)
        w.finish()
    with pytest.raises(FormatError, match="not written by mavpost"):
        read_mcap(foreign)
    assert mc.sniff(foreign, foreign.read_bytes()[:64]) and not mc.sniff(txt, b"hello")


def test_write_is_atomic(tmp_path: Path, logs: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    log, _ = logs
    path = write_mcap(tmp_path / "f.mcap", log)
    before = path.read_bytes()

    def boom(self: Writer) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(Writer, "finish", boom)
    with pytest.raises(OSError, match="disk full"):
        write_mcap(path, FlightLog(imu=log.imu))
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["f.mcap"]


def test_bad_arguments(tmp_path: Path, logs: tuple) -> None:
    log, sols = logs
    with pytest.raises(ValueError, match="compression"):
        write_mcap(tmp_path / "x.mcap", log, compression="bz2")
    with pytest.raises(SchemaError, match="solution key"):
        write_mcap(tmp_path / "x.mcap", log, {"a/b": sols["spp"]})
    with pytest.raises(SchemaError, match=r"meta\.extra"):
        write_mcap(tmp_path / "x.mcap", FlightLog(meta=Metadata(extra={"f": object()})))
    assert not (tmp_path / "x.mcap").exists()


def test_cdr_decoder_mixed_layouts_and_big_endian() -> None:
    ns = ns_from_gps(T0 + np.arange(3) * 0.01)
    a = mc._cdr_new(ns, "imu", mc._imu_body(), 8)
    b = mc._cdr_new(ns, "a_longer_frame_id", mc._imu_body(), 8)
    a["angular_velocity"] = [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
    b["angular_velocity"] = -a["angular_velocity"]
    be = np.zeros(1, dtype=mc._cdr_dtype(4, mc._imu_body(), 8, ">"))
    be["encap"] = np.void(b"\x00\x00\x00\x00")
    be["strlen"], be["frame_id"], be["sec"], be["nanosec"] = 4, b"imu", 5, 6
    be["angular_velocity"] = [[0.5, 0.25, 0.125]]
    payloads = mc._cdr_payloads(a) + mc._cdr_payloads(b) + mc._cdr_payloads(be)
    out = mc._cdr_unpack(payloads, lambda p: mc._imu_body(), 8)
    np.testing.assert_array_equal(out["angular_velocity"][:6],
                                  np.vstack([a["angular_velocity"], b["angular_velocity"]]))
    np.testing.assert_array_equal(out["angular_velocity"][6], [0.5, 0.25, 0.125])
    assert (out["sec"][6], out["nanosec"][6]) == (5, 6)
    big = mc._cdr_unpack(mc._cdr_payloads(be), lambda p: mc._imu_body(), 8)  # fast path, BE
    np.testing.assert_array_equal(big["angular_velocity"], be["angular_velocity"])
    with pytest.raises(mc._CdrError, match="layout needs"):
        mc._cdr_unpack([payloads[0][:-8]], lambda p: mc._imu_body(), 8)
    with pytest.raises(mc._CdrError, match="encapsulation"):
        mc._cdr_unpack([b"\x07" * 40], lambda p: mc._imu_body(), 8)


def test_float64_ranges_round_to_float32(tmp_path: Path) -> None:
    r = np.random.default_rng(4).uniform(0.1, 40.0, size=(10, 7))
    log = FlightLog(laser=LaserScans(T0 + np.arange(10.0), np.linspace(-1, 1, 7), r, 40.0))
    back, _ = read_mcap(write_mcap(tmp_path / "r.mcap", log))
    np.testing.assert_array_equal(back.laser.ranges_m, r.astype(np.float32).astype(np.float64))
    assert np.max(np.abs(back.laser.ranges_m - r)) < 40.0 * 2**-24  # < 2.4 µm at 40 m


def test_skip_leaves_out_only_the_named_tables(tmp_path: Path, logs: tuple) -> None:
    log, sols = logs
    path = write_mcap(tmp_path / "f.mcap", log, sols)
    full = mc.read(path)
    part = mc.read(path, skip=("reference", "laser"))
    assert full.reference is not None and full.laser is not None
    assert part.reference is None and part.laser is None
    for name in TABLES:
        a, b = getattr(full, name), getattr(part, name)
        assert (a is None) == (b is None), name
        if a is not None:
            pd.testing.assert_frame_equal(a, b)
    with pytest.raises(ValueError, match="cannot skip"):
        mc.read(path, skip=("imu",))
