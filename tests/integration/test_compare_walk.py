"""Real data: the handheld walk's GNSS solution against the receiver's RTK track (an
RTKLIB .pos, no attitude): position and velocity only, said so, in the table and the
report."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from mavpost.cli.main import cli
from tests.datapaths import shared_data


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
    html = tmp_path / "walk.html"
    res = r.invoke(cli, ["report", "html", str(sol), "--reference", ref,
                         "--reference-lever-arm", "antenna", "-o", str(html)])
    assert res.exit_code == 0, res.output
    text = html.read_text()
    assert 'id="fig-position-errors"' in text and 'id="fig-velocity-errors"' in text
    assert "The reference has no attitude: position and velocity only." in text
    assert 'id="fig-attitude-errors"' not in text
