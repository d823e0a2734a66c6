"""`mavpost plan replay` on real planar logs (CARMEN, ROS 1 bag) and its errors."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.sample_data import sample_data_dir
from tests.datapaths import shared_data


def _run(args: list[str]) -> tuple[int, str]:
    r = CliRunner().invoke(cli, args)
    return r.exit_code, r.output


def test_replay_carmen_writes_metrics_and_page(tmp_path: Path) -> None:
    log = shared_data("laser/carmen-intel-corrected/intel-corrected.log.gz")
    out_j, out_h = tmp_path / "m.json", tmp_path / "r.html"
    code, text = _run(["plan", "replay", str(log), "--planner", "rrt-connect", "--every", "150",
                       "--max-cycles", "2", "--seeds", "2", "--json", str(out_j),
                       "-o", str(out_h)])
    assert code == 0, text
    assert "poses: the poses logged with the scans" in text
    doc = json.loads(out_j.read_text())
    assert doc["kind"] == "ground" and doc["config"]["seeds"] == 2
    s = doc["summary"]
    assert s["cycles"]["with_goal"] == 2
    assert s["planners"]["rrt-connect"]["runs"] == 4
    for c in doc["cycles"]:
        for r in c["records"]:
            assert r["status"] != "success" or r["min_clearance_sensed_m"] >= 0.3
    page = out_h.read_text()
    assert page.startswith("<!DOCTYPE html>") and "<svg" in page and "rrt-connect" in page


def test_replay_ros_bag_by_scan_matching(tmp_path: Path) -> None:
    bag = shared_data("laser/rosbag1-hokuyo-scan-tools/laser_scan_sparsifier_demo.bag")
    out_j = tmp_path / "m.json"
    code, text = _run(["plan", "replay", str(bag), "--planner", "rrt-goal", "--every", "60",
                       "--seeds", "1", "--json", str(out_j)])
    assert code == 0, text
    assert "scan matching" in text
    doc = json.loads(out_j.read_text())
    assert doc["summary"]["planners"]["rrt-goal"]["runs"] >= 1


def test_replay_needs_laser_scans(tmp_path: Path) -> None:
    code, text = _run(["plan", "replay", str(sample_data_dir() / "flight.nav"),
                       "--json", str(tmp_path / "x.json")])
    assert code == 3
    assert "no laser scans" in text and "Traceback" not in text
    assert not (tmp_path / "x.json").exists()


def test_replay_bad_goal_is_one_line(tmp_path: Path) -> None:
    log = shared_data("laser/carmen-intel-corrected/intel-corrected.log.gz")
    code, text = _run(["plan", "replay", str(log), "--goal", "here"])
    assert code == 2 and "--goal 'here'" in text and len(text.strip().splitlines()) == 1
