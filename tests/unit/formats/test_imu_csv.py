"""IMU CSV + RTKLIB time tags: the walk data set, mappings, mounting, cut files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavpost.errors import ConfigError, FormatError
from mavpost.formats.imu_csv import (
    G0_MPS2,
    C_bs_from_axes,
    ImuCsvMapping,
    load_mapping,
    mapping_from_dict,
    read_imu_csv,
    read_tag,
)
from mavpost.formats.registry import open_log, sniff
from mavpost.formats.timefit import lower_envelope_fit
from mavpost.geo.rotations import C_from_euler
from mavpost.geo.time import gps_seconds
from mavpost.log import FlightLog
from tests.datapaths import shared_data

ROOT = Path(__file__).resolve().parents[3]
WALK_TOML = ROOT / "examples" / "walk_0827_imu.toml"
SF_COLUMNS = ["time", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z",
              "skip", "skip", "skip", "skip"]


@pytest.fixture(scope="module")
def walk() -> Path:
    return shared_data("gnss_imu_walk_0827/imu_1730.csv")


@pytest.fixture(scope="module")
def walk_log(walk: Path) -> FlightLog:
    return read_imu_csv(walk, load_mapping(WALK_TOML))


def test_walk_counts_rate_and_span(walk_log: FlightLog) -> None:
    imu = walk_log.imu
    # 20,457 lines: the first (39 bytes, 6 fields) and the last (cut after 5 fields) are partial
    assert len(imu) == 20455
    ex = walk_log.meta.extra["imu_csv"]
    assert (ex["first_line"], ex["last_line"]) == (2, 20456)
    dt = np.diff(imu["t_gps_s"].to_numpy())
    assert np.median(dt) == pytest.approx(0.006, abs=1e-6)  # 6 ms tick spacing, ~167 Hz
    # the tag file starts 2025-08-28 17:30:40.961 GPST; samples reach it within 0.1 s
    t_tag = gps_seconds(2025, 8, 28, 17, 30, 40.961)
    assert ex["tick_fit"]["tag_start_gps_s"] == pytest.approx(t_tag, abs=1e-6)
    # (before the mapping's time_offset_s, the latency measured against the GNSS)
    off = ex["time_offset_s"]
    assert off == pytest.approx(-0.045)
    assert 0.0 < imu["t_gps_s"].iloc[0] - off - t_tag < 0.1
    assert imu["t_gps_s"].iloc[-1] - imu["t_gps_s"].iloc[0] == pytest.approx(134.252, abs=0.01)
    warn = walk_log.meta.extra["warnings"]
    assert len(warn) == 1 and "ends inside a line at byte 981495" in warn[0]


def test_walk_tick_fit_is_a_clock_not_a_guess(walk_log: FlightLog) -> None:
    fit = walk_log.meta.extra["imu_csv"]["tick_fit"]
    # the file was recorded with CRLF line ends and stored with LF: sizes are corrected,
    # and the tick then runs within a few tens of ppm of the GPS-tagged arrival clock
    assert fit["crlf_corrected"] is True
    assert abs(fit["rate_error_ppm"]) < 50
    assert 0.0 <= fit["median_lag_s"] < 0.03


def test_walk_first_sample_in_body_frame(walk_log: FlightLog) -> None:
    # line 2: -0.017,-0.007,1.011 g, 0.038,-0.160,0.160 °/s; mounting rpy (180, 0, -90):
    # body x = -sensor y, body y = -sensor x, body z = -sensor z
    row = walk_log.imu.iloc[0]
    np.testing.assert_allclose(
        [row.acc_x_mps2, row.acc_y_mps2, row.acc_z_mps2],
        np.array([0.007, 0.017, -1.011]) * G0_MPS2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        [row.gyro_x_rps, row.gyro_y_rps, row.gyro_z_rps],
        np.radians([0.160, -0.038, -0.160]), rtol=0, atol=1e-15)
    # static at the start: gravity points down the body z axis (specific force up)
    f = walk_log.imu[["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]].to_numpy()[:200]
    assert np.mean(f[:, 2]) < -9.8 and np.linalg.norm(f.mean(0)[:2]) < 0.3


def test_walk_times_agree_with_the_data_sets_own_processing(walk_log: FlightLog) -> None:
    # imu_1730_sf.csv is the repository's own GPST-stamped copy (filtered samples, rad/s):
    # its line k is our sample k; the two timings agree to the transport lag (~10 ms)
    sf_path = shared_data("gnss_imu_walk_0827/imu_1730_sf.csv")
    sf = read_imu_csv(sf_path, mapping_from_dict({
        "columns": SF_COLUMNS, "time": "gpst_posix_s", "gyro_unit": "rps",
        "mount_rpy_deg": [180, 0, -90]}))
    assert len(sf.imu) == len(walk_log.imu) == 20455
    d = walk_log.imu["t_gps_s"].to_numpy() - sf.imu["t_gps_s"].to_numpy()
    d -= walk_log.meta.extra["imu_csv"]["time_offset_s"]  # the repository's has none
    assert np.max(np.abs(d)) < 0.02
    assert sf.meta.extra["warnings"] == []
    # its first value is 1756402240.961 (GPST counted like POSIX seconds)
    assert sf.imu["t_gps_s"].iloc[0] == pytest.approx(1756402240.961 - 315964800.0, abs=1e-6)


def test_registered_and_open_log(walk: Path) -> None:
    assert sniff(walk) == "imu_csv"
    assert sniff(walk.with_name("imu_1730_sf.csv")) is None  # no tag, no mapping
    log = open_log([walk], options={"imu_csv": {"mapping": load_mapping(WALK_TOML)}})
    assert len(log.imu) == 20455
    # without a mounting the reader says it assumed one
    log = open_log([walk])
    assert any("mounting is not given" in w for w in log.meta.extra["warnings"])
    sf = walk.with_name("imu_1730_sf.csv")
    m = mapping_from_dict({"columns": SF_COLUMNS, "time": "gpst_posix_s", "gyro_unit": "rps",
                           "axes": "-y,-x,-z"})
    assert sniff(sf, {"imu_csv": {"mapping": m}}) == "imu_csv"


def test_cut_file_reads_to_the_last_complete_line(walk: Path, tmp_path: Path) -> None:
    data = walk.read_bytes()
    cut = tmp_path / "imu.csv"
    end = data.index(b"\n", 500_000) + 20  # in the middle of a line
    cut.write_bytes(data[:end])
    (tmp_path / "imu.csv.tag").write_bytes(walk.with_name("imu_1730.csv.tag").read_bytes())
    log = read_imu_csv(cut, load_mapping(WALK_TOML))
    full = read_imu_csv(walk, load_mapping(WALK_TOML))
    n = len(log.imu)
    assert n == data[:end].count(b"\n") - 1  # every complete line but the partial first
    np.testing.assert_allclose(log.imu["t_gps_s"], full.imu["t_gps_s"][:n], atol=2e-3)
    last_nl = data.rindex(b"\n", 0, end)
    assert f"at byte {last_nl + 1}" in log.meta.extra["warnings"][0]
    bad = tmp_path / "bad.csv"
    lines = data[:20000].split(b"\n")
    lines[100] = b"1,2,x,4,5,6,7"
    bad.write_bytes(b"\n".join(lines))
    (tmp_path / "bad.csv.tag").write_bytes(walk.with_name("imu_1730.csv.tag").read_bytes())
    with pytest.raises(FormatError, match="line 101"):
        read_imu_csv(bad, load_mapping(WALK_TOML))


def test_tag_file(walk: Path, tmp_path: Path) -> None:
    tag, warn = read_tag(walk.with_name("imu_1730.csv.tag"))
    assert tag.tick_ms.size == (76556 - 76) // 8 == 9560 and warn == []
    assert tag.tick_ms[-1] == 134271 and tag.size_bytes[-1] == 1001983
    raw = walk.with_name("imu_1730.csv.tag").read_bytes()
    short = tmp_path / "t.tag"
    short.write_bytes(raw[:-3])
    tag2, warn2 = read_tag(short)
    assert tag2.tick_ms.size == 9559 and "ends inside a record" in warn2[0]
    junk = tmp_path / "j.tag"
    junk.write_bytes(b"not a tag" * 20)
    with pytest.raises(FormatError, match="not an RTKLIB time-tag file"):
        read_tag(junk)


def test_lower_envelope_is_the_linear_programme() -> None:
    from scipy.optimize import linprog

    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0.0, 100.0, 400))
    y = 5.0 + 1.00002 * x + rng.exponential(0.01, x.size)
    a, b = lower_envelope_fit(x, y)
    xc = x - x.mean()
    res = linprog([-x.size, -xc.sum()], A_ub=np.column_stack([np.ones(x.size), xc]), b_ub=y,
                  bounds=[(None, None)] * 2, method="highs")
    assert b == pytest.approx(res.x[1], rel=1e-9)
    assert a == pytest.approx(res.x[0] - res.x[1] * x.mean(), abs=1e-7)
    assert np.all(y - (a + b * x) >= -1e-9)


def test_time_offset_key(walk: Path) -> None:
    """time_offset_s shifts every sample; a wild value is a ConfigError."""
    m0 = mapping_from_dict({"mount_rpy_deg": [180, 0, -90]})
    m1 = mapping_from_dict({"mount_rpy_deg": [180, 0, -90], "time_offset_s": -0.25})
    a = read_imu_csv(walk, m0).imu["t_gps_s"].to_numpy()
    b = read_imu_csv(walk, m1).imu["t_gps_s"].to_numpy()
    assert np.allclose(b - a, -0.25, atol=1e-9)
    with pytest.raises(ConfigError, match="time_offset_s"):
        mapping_from_dict({"time_offset_s": 3600})


def test_mounting_conventions() -> None:
    C = np.asarray(mapping_from_dict({"mount_rpy_deg": [180, 0, -90]}).C_bs)
    np.testing.assert_array_equal(C, C_bs_from_axes(["-y", "-x", "-z"]))
    np.testing.assert_allclose(C, C_from_euler(np.pi, 0.0, -np.pi / 2), atol=1e-15)
    # a sensor in ROS FLU axes (x fwd, y left, z up) → body FRD
    flu = C_bs_from_axes(["x", "-y", "-z"])
    np.testing.assert_array_equal(flu @ [0.0, 1.0, 9.8], [0.0, -1.0, -9.8])
    with pytest.raises(ConfigError, match="rotation"):
        ImuCsvMapping(C_bs=((-1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)))  # a mirror
    with pytest.raises(ConfigError, match="once"):
        C_bs_from_axes(["x", "x", "z"])
    with pytest.raises(ConfigError, match="missing"):
        mapping_from_dict({"columns": "acc_x,acc_y,gyro_x,gyro_y,gyro_z,tick"})
    with pytest.raises(ConfigError, match="unknown keys"):
        mapping_from_dict({"colums": []})


def test_inspect_takes_the_mapping_on_the_command_line(walk: Path) -> None:
    from click.testing import CliRunner

    from mavpost.cli.main import cli

    r = CliRunner().invoke(cli, ["inspect", "--imu-mount-rpy", "180,0,-90", "--json", str(walk)])
    assert r.exit_code == 0, r.output
    import json

    s = json.loads(r.output)["files"][0]
    assert s["format"] == "imu_csv" and s["channels"]["imu"]["rows"] == 20455
    assert not any("mounting is not given" in w for w in s["meta"]["warnings"])
    r = CliRunner().invoke(cli, ["inspect", "--imu-axes", "x,x,z", str(walk)])
    assert r.exit_code == 2 and "each sensor axis must appear once" in r.output
