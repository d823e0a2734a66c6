"""`mavpost compare reference` and `mavpost report html` on constructed solution files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.solution_csv import write_solution_csv
from mavpost.geo.rotations import C_from_euler
from tests.unit.evaluate.flights import T0, circle

STATS = ("mean", "sigma", "rms", "max", "p50", "p75", "p95")


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("cmp")
    rng = np.random.default_rng(1)
    b = np.radians([0.1, -0.1, 0.3])
    ref = circle(T0 + np.arange(0.0, 100.0, 0.02), name="reference", C_br=C_from_euler(*b))
    t = T0 + np.arange(2.0, 98.0, 0.1)
    out = {"ref": write_solution_csv(d / "ref.csv", ref)}
    for name, s_att in (("kf17", 0.004), ("kf20", 0.002)):
        sol = circle(t, name=name)
        for c in ("roll_rad", "pitch_rad", "yaw_rad"):
            sol.table[c] += rng.normal(0, s_att, len(t))
        out[name] = write_solution_csv(d / f"{name}.csv", sol)
    gnss = circle(t, name="spp", point="antenna")
    gnss.table[["roll_rad", "pitch_rad", "yaw_rad"]] = np.nan
    out["gnss"] = write_solution_csv(d / "gnss.csv", gnss)
    return out


def test_compare_reference_prints_table1_and_writes_every_json_key(
        files: dict[str, Path], tmp_path: Path) -> None:
    js = tmp_path / "out.json"
    res = CliRunner().invoke(cli, ["compare", "reference", str(files["kf17"]),
                                   str(files["kf20"]), str(files["gnss"]), "--reference",
                                   str(files["ref"]), "--boresight", "estimate",
                                   "--lever-arm", "0,0,0", "--json", str(js),
                                   "--name", "tdcp17", "--name", "tdcp20", "--name", "gnss"])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert any(ln.startswith("Roll angle 1σ [°]") for ln in lines)
    assert "tdcp17: 960 of 960 epochs compared" in res.output
    assert "boresight estimated roll/pitch/yaw" in res.output
    doc = json.loads(js.read_text())
    sols = doc["solutions"]
    assert [s["name"] for s in sols] == ["tdcp17", "tdcp20", "gnss"]
    for s in sols[:2]:
        for axis in ("roll", "pitch", "yaw"):
            assert set(STATS) <= set(s["attitude_deg"][axis])
            assert 0.0 <= s["attitude_deg"][axis]["frac_below_0_5"] <= 1.0
        for axis in ("north", "east", "down", "horizontal"):
            assert set(STATS) <= set(s["position_m"][axis])
        for axis in ("north", "east", "down"):
            assert set(STATS) <= set(s["velocity_mps"][axis])
        np.testing.assert_allclose(s["boresight"]["roll_pitch_yaw_deg"], [0.1, -0.1, 0.3],
                                   atol=0.02)
    # the σ of the simulated attitude noise is what the table shows
    assert sols[0]["attitude_deg"]["roll"]["sigma"] == pytest.approx(np.degrees(0.004), rel=0.1)
    assert sols[1]["attitude_deg"]["yaw"]["sigma"] == pytest.approx(np.degrees(0.002), rel=0.1)
    # not estimated: no attitude entry at all (no empty ones)
    assert "attitude_deg" not in sols[2] and "boresight" not in sols[2]
    assert sols[2]["point_compared"] == "antenna"
    assert doc["reference"]["has_attitude"] is True


def test_compare_reference_errors_are_one_line(files: dict[str, Path], tmp_path: Path) -> None:
    r = CliRunner()
    bad = r.invoke(cli, ["compare", "reference", str(files["kf17"]), "--reference",
                         str(files["ref"]), "--boresight", "1,2"])
    assert bad.exit_code == 2 and "--boresight" in bad.output and "Traceback" not in bad.output
    names = r.invoke(cli, ["compare", "reference", str(files["kf17"]), "--reference",
                           str(files["ref"]), "--name", "a", "--name", "b"])
    assert names.exit_code == 2 and "one per solution" in names.output
    nodir = r.invoke(cli, ["compare", "reference", str(files["kf17"]), "--reference",
                           str(files["ref"]), "--json", str(tmp_path / "no" / "x.json")])
    assert nodir.exit_code == 2 and "does not exist" in nodir.output


def test_report_html_writes_one_file(files: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "r.html"
    res = CliRunner().invoke(cli, ["report", "html", str(files["kf20"]), str(files["gnss"]),
                                   "--reference", str(files["ref"]), "--boresight", "estimate",
                                   "-o", str(out)])
    assert res.exit_code == 0, res.output
    text = out.read_text()
    assert '<table class="table1">' in text and 'id="fig-cumulative-frequency"' in text
    assert [p.name for p in tmp_path.iterdir()] == ["r.html"]


def test_report_html_embeds_planner_replays(files: dict[str, Path], tmp_path: Path) -> None:
    from tests.unit.reports.test_html import replay_doc

    rep = tmp_path / "intel_replay.json"
    rep.write_text(json.dumps(replay_doc("rrt")))
    out = tmp_path / "r.html"
    res = CliRunner().invoke(cli, ["report", "html", str(files["kf20"]), "--plan-replay",
                                   str(rep), "-o", str(out)])
    assert res.exit_code == 0, res.output
    text = out.read_text()
    assert "<h3>intel_replay</h3>" in text and 'id="fig-planning-0"' in text
    bad = tmp_path / "not_a_replay.json"
    bad.write_text("[]")
    res = CliRunner().invoke(cli, ["report", "html", str(files["kf20"]), "--plan-replay",
                                   str(bad), "-o", str(tmp_path / "x.html")])
    assert res.exit_code == 2 and "not_a_replay.json" in res.output
    assert "not a planner replay" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "x.html").exists()
