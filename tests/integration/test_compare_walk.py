"""Real data: the handheld walk's GNSS and tightly-coupled GNSS/INS solutions against the
receiver's RTK track (an RTKLIB .pos, no attitude): position and velocity only, said so,
in the table and the report."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.imu_csv import read_tag
from tests.datapaths import shared_data

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def assert_report_without_attitude(sol: Path, ref: str, tmp_path: Path) -> str:
    """``report html`` of a solution against the antenna RTK track: position and velocity
    error figures, no attitude figure, and the reason said; returns the page."""
    html = tmp_path / "walk.html"
    res = CliRunner().invoke(cli, ["report", "html", str(sol), "--reference", ref,
                                   "--reference-lever-arm", "antenna", "-o", str(html)])
    assert res.exit_code == 0, res.output
    text = html.read_text()
    assert 'id="fig-position-errors"' in text and 'id="fig-velocity-errors"' in text
    assert "The reference has no attitude: position and velocity only." in text
    assert 'id="fig-attitude-errors"' not in text
    return text


def test_walk_solution_against_its_rtk_track(tmp_path: Path) -> None:
    d = shared_data("gnss_imu_walk_0827")
    sol = tmp_path / "walk.csv"
    r = CliRunner()
    res = r.invoke(cli, ["process", "log", str(d / "gnss_1730.ubx"), "--filter", "spp",
                         "--systems", "GE", "--iono", "none", "-o", str(sol)])
    assert res.exit_code == 0, res.output
    js = tmp_path / "walk.json"
    ref = str(d / "gnss_1730_sf.pos")
    res = r.invoke(cli, ["compare", "reference", str(sol), "--reference", ref,
                         "--reference-lever-arm", "antenna", "--time-offset", "estimate",
                         "--boresight", "estimate", "--json", str(js)])
    assert res.exit_code == 0, res.output
    assert "without attitude" in res.output
    assert "the reference has no attitude: position and velocity only" in res.output
    s = json.loads(js.read_text())["solutions"][0]
    assert "attitude_deg" not in s and "boresight" not in s
    assert s["epochs_compared"] > 500
    # single-frequency-class SPP without an ionosphere model: metres; TDCP: cm/s
    assert 1.0 < s["position_m"]["horizontal"]["p50"] < 15.0
    assert s["velocity_mps"]["north"]["rms"] < 0.1 and s["velocity_mps"]["east"]["rms"] < 0.1
    # the receiver's velocity columns lag the carrier-phase epoch velocity by about half
    # an epoch (0.125 s at 4 Hz); the estimate is well determined
    off = s["time_offset_s"]
    assert off["source"] == "estimated" and abs(s["time_offset_sigma_s"]) < 0.02
    assert -0.2 < off["value"] < -0.05
    assert_report_without_attitude(sol, ref, tmp_path)


def _cut(src: Path, dst: Path, t_end_gps_s: float) -> None:
    """The part of a data-set file written up to ``t_end_gps_s`` (its RTKLIB time tags
    say how many bytes were written when), with its time tags, as the logger would have
    left it had it stopped then (an IMU CSV ends at its last whole line)."""
    tag_path = src.with_name(src.name + ".tag")
    tag, _ = read_tag(tag_path)
    k = int((tag.t0_gps_s + tag.tick_ms / 1000.0 <= t_end_gps_s).sum()) - 1
    data = src.read_bytes()[: int(tag.size_bytes[k])]
    if src.suffix == ".csv":
        data = data[: data.rfind(b"\n") + 1]
    dst.write_bytes(data)
    raw = tag_path.read_bytes()
    start = len(raw) - 8 * len(tag.tick_ms)
    dst.with_name(dst.name + ".tag").write_bytes(raw[: start + 8 * (k + 1)])


def test_walk_tightly_coupled_solution_against_its_rtk_track(tmp_path: Path) -> None:
    """The walk's tightly-coupled GNSS/INS solution (tdcp20: pseudoranges and carrier
    phase with the IMU) against the receiver's RTK track, position and velocity only, in
    the table, the JSON and the report.  The first 60 s of the walk (its static start
    and 45 s of walking) keep the test short: reading the whole UBX file alone takes
    longer than this test.  Galileo: in those 60 s the file's navigation messages give
    ephemerides of seven Galileo satellites but of three GPS ones only (the fourth comes
    at 110 s), and the filter estimates the clock of one system."""
    d = shared_data("gnss_imu_walk_0827")
    t0 = read_tag(d / "gnss_1730.ubx.tag")[0].t0_gps_s
    for name in ("gnss_1730.ubx", "imu_1730.csv"):
        _cut(d / name, tmp_path / name, t0 + 60.0)
    sol = tmp_path / "walk_tdcp20.csv"
    r = CliRunner()
    res = r.invoke(cli, ["process", "log", str(tmp_path / "gnss_1730.ubx"),
                         str(tmp_path / "imu_1730.csv"), "--imu-mapping",
                         str(EXAMPLES / "walk_0827_imu.toml"), "--config",
                         str(EXAMPLES / "mems_icm20948.toml"), "--systems", "E",
                         "--rate", "10", "-o", str(sol)])
    assert res.exit_code == 0, res.output
    assert "tdcp20, 20 states" in res.output and "heading valid from" in res.output
    js = tmp_path / "walk_tdcp20.json"
    ref = str(d / "gnss_1730_sf.pos")
    res = r.invoke(cli, ["compare", "reference", str(sol), "--reference", ref,
                         "--reference-lever-arm", "antenna", "--boresight", "estimate",
                         "--json", str(js)])
    assert res.exit_code == 0, res.output
    assert "the reference has no attitude: position and velocity only" in res.output
    s = json.loads(js.read_text())["solutions"][0]
    assert s["name"] == "walk_tdcp20"
    assert "attitude_deg" not in s and "boresight" not in s
    assert s["epochs_compared"] > 500          # 10 Hz over the 60 s, some before the heading
    # single frequency without an ionosphere model (no NeQuick): metres, as SPP
    assert 1.0 < s["position_m"]["horizontal"]["p50"] < 15.0
    # carrier-phase aided: the velocity error stays a small part of walking speed (1.4 m/s)
    for axis in ("north", "east", "down"):
        assert s["velocity_mps"][axis]["rms"] < 0.3, axis
    assert "walk_tdcp20" in assert_report_without_attitude(sol, ref, tmp_path)
