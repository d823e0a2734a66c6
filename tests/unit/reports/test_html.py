"""The HTML report: every section and figure, escaping, and a real headless Chromium
that loads it offline."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mavpost.evaluate.align import AlignConfig
from mavpost.evaluate.gnss_use import GnssUse
from mavpost.geo.rotations import C_from_euler
from mavpost.log import FlightLog, Metadata
from mavpost.reports.assemble import report_inputs
from mavpost.reports.html import SECTIONS, ReportInputs, render_html, write_html
from mavpost.reports.replays import PlannerReplay, read_replay_json
from tests.unit.evaluate.flights import T0, circle
from tests.unit.reports.chromium import load_page

EVIL = "<script>document.body.dataset.pwned = 'yes'</script>"
EVIL_IMG = '<img src="x" onerror="document.body.dataset.pwned = \'img\'">'

FIGURES = ["fig-roll-satellites", "fig-attitude-errors", "fig-cumulative-frequency",
           "fig-position-errors", "fig-velocity-errors", "fig-ground-track", "fig-sky-plot",
           "fig-satellite-use", "fig-innovations-0-0", "fig-states-0", "fig-planning-0"]


def _inputs() -> ReportInputs:
    rng = np.random.default_rng(7)
    t_ref = T0 + np.arange(0.0, 120.0, 0.02)
    ref = circle(t_ref, name="reference", C_br=C_from_euler(*np.radians([0.1, -0.1, 0.3])))
    t = T0 + np.arange(1.0, 119.0, 0.1)
    ins = circle(t, name="ins")
    n = len(t)
    tab = ins.table
    for c, s in (("roll_rad", 0.005), ("pitch_rad", 0.005), ("yaw_rad", 0.01)):
        tab[c] = tab[c] + rng.normal(0, s, n)
        tab[c.replace("_rad", "_sigma_rad")] = s
    for c, s in (("lat_rad", 1e-7), ("vn_mps", 0.05)):
        tab[c] = tab[c] + rng.normal(0, s, n)
    tab["pn_sigma_m"] = tab["pe_sigma_m"] = tab["pd_sigma_m"] = 0.7
    tab["vn_sigma_mps"] = tab["ve_sigma_mps"] = tab["vd_sigma_mps"] = 0.05
    tab["bg_x_rps"] = 1e-3 + 1e-5 * (t - T0)
    tab["n_sat"] = np.where((t - T0) % 30 < 5, 3, 7)
    gnss = circle(t[::5], name=EVIL, point="antenna")
    gnss.table[["roll_rad", "pitch_rad", "yaw_rad"]] = np.nan
    log = FlightLog(meta=Metadata(marker=EVIL, receiver=EVIL_IMG, lever_arm_ba_b_m=(0.0, 0.0, 0.0),
                                  extra={"comment": "</pre>" + EVIL}))
    inp = report_inputs([ins, gnss], names=["ins", EVIL], reference=ref, log=log,
                        align_config=AlignConfig(boresight="estimate",
                                                 antenna_lever_arm_b_m=(0.0, 0.0, 0.0)),
                        options={"note": EVIL}, title="test <b>report</b>")
    sats = [f"G{k:02d}" for k in range(1, 7)]
    ep = t[::5]
    sky = pd.DataFrame({"t_gps_s": np.repeat(ep, 6), "sat": np.tile(sats, len(ep)),
                        "el_rad": np.tile(np.radians([15, 30, 45, 60, 75, 85]), len(ep)),
                        "az_rad": np.radians(np.repeat(ep - T0, 6) + np.tile(np.arange(6) * 60,
                                                                             len(ep))),
                        "used": True, "rejected": False})
    per = pd.DataFrame({"sat": sats, "observations": len(ep), "used": len(ep) - 2,
                        "rejected": 2, "slips_lli": np.arange(6)})
    use = GnssUse(sky, per, ep, np.full(len(ep), 6))
    innov = pd.DataFrame({"t_gps_s": t, "kind": "pseudorange", "value": rng.normal(0, 1, n),
                          "sigma": 1.0, "unit": "m"})
    return ReportInputs(**{**inp.__dict__, "gnss": use, "innovations": {"ins": innov},
                           "planner_replays": {EVIL: PlannerReplay(EVIL, EVIL_IMG,
                                                                   replay_doc(EVIL))}})


def replay_doc(evil: str) -> dict:
    """A replay JSON as ``mavpost plan replay --json`` writes it, with a hostile planner
    name and pose source."""
    rec = {"planner": "rrt-connect", "status": "success", "min_clearance_sensed_m": 0.8,
           "min_clearance_true_m": None}
    cycles = [{"scan": k, "t_gps_s": T0 + 2.0 * k, "start_m": [float(k), 0.0],
               "goal_m": [k + 5.0, 3.0], "straight_path_blocked": k % 2 == 0,
               "records": [rec, {**rec, "planner": evil, "min_clearance_sensed_m": 1.1}],
               "paths_seed0": {"rrt-connect": [[k, 0.0], [k + 2.0, 2.5], [k + 5.0, 3.0]],
                               evil: [[k, 0.0], [k + 5.0, 3.0]]}} for k in range(4)]
    stats = {"min": 0.8, "median": 0.9, "p90": 1.0, "max": 1.1, "n": 4}
    planners = {name: {"runs": 4, "successes": 4, "success_share": 1.0, "time_s": stats,
                       "time_first_s": stats, "length_m": stats,
                       "min_clearance_sensed_m": stats} for name in ("rrt-connect", evil)}
    return {"what": "mavpost plan replay", "kind": "ground", "frame": evil,
            "pose_source": evil, "truth_world": None, "n_scans": 40,
            "summary": {"planners": planners, "cycles": {"planning_cycles": 4, "with_goal": 4,
                                                         "straight_path_blocked": 2}},
            "cycles": cycles}


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    path = tmp_path_factory.mktemp("report") / "report.html"
    write_html(path, _inputs())
    return path, path.read_text(encoding="utf-8")


def test_every_section_figure_and_the_table_are_there(report: tuple[Path, str]) -> None:
    _, text = report
    for sid, _title in SECTIONS:
        assert f'<section id="{sid}">' in text
    for fid in FIGURES:
        assert f'<figure id="{fid}"><img class="figure"' in text
    assert '<table class="table1">' in text
    assert "Roll angle 1σ [°]" in text
    assert text.count('class="note"') == 0 or "No " in text


def test_everything_from_the_inputs_is_escaped(report: tuple[Path, str]) -> None:
    _, text = report
    low = text.lower()
    assert "<script" not in low
    assert "onerror=" not in low.replace("onerror=&quot;", "")
    assert "&lt;script&gt;document.body.dataset.pwned" in text
    assert "test &lt;b&gt;report&lt;/b&gt;" in text
    # self-contained: nothing to fetch
    assert "http://" not in low and "https://" not in low and "src=\"x\"" not in low
    assert "default-src 'none'" in text


def test_missing_inputs_give_notes_not_figures() -> None:
    t = T0 + np.arange(0.0, 30.0, 0.25)
    gnss = circle(t, name="spp", point="antenna")
    gnss.table[["roll_rad", "pitch_rad", "yaw_rad"]] = np.nan
    text = render_html(report_inputs([gnss]))
    assert 'id="fig-ground-track"' in text
    for fid in ("fig-attitude-errors", "fig-cumulative-frequency", "fig-position-errors",
                "fig-sky-plot", "fig-roll-satellites"):
        assert f'id="{fid}"' not in text
    for note in ("No reference given", "No log given", "No planner replay",
                 "carry no filter innovations", "no roll angle"):
        assert note in text
    # an RTK-like reference without attitude: position and velocity only, said so
    ref = circle(T0 + np.arange(0.0, 30.0, 0.05), name="rtk")
    ref.table[["roll_rad", "pitch_rad", "yaw_rad"]] = np.nan
    ins = circle(t, name="ins")
    text = render_html(report_inputs([ins], reference=ref))
    assert "The reference has no attitude: position and velocity only." in text
    assert 'id="fig-position-errors"' in text and 'id="fig-attitude-errors"' not in text


def _png_pixels(png: bytes) -> np.ndarray:
    from matplotlib.image import imread

    return np.asarray(imread(io.BytesIO(png), format="png"))


def test_the_report_in_a_real_browser(report: tuple[Path, str]) -> None:
    """Headless Chromium loads the file offline: no request but the file and its data:
    images, no console error, no script run, every figure decoded, a non-blank page."""
    path, _ = report
    probe = """JSON.stringify({
      figures: Array.from(document.querySelectorAll('figure')).map(f => f.id),
      images: Array.from(document.images).map(i => i.complete && i.naturalWidth > 0),
      table_rows: document.querySelectorAll('table.table1 tbody tr').length,
      sections: Array.from(document.querySelectorAll('section')).map(s => s.id),
      scripts: document.scripts.length,
      pwned: document.body.dataset.pwned || null,
      title: document.title})"""
    res = load_page(path, probe)
    import json

    seen = json.loads(res.value)
    bad = [u for u in res.requests if not u.startswith(("file://", "data:"))]
    assert bad == [], f"the page asked the network for {bad}"
    assert res.requests[0] == path.resolve().as_uri()
    errors = [m for m in res.console if m[0] in ("error", "warning", "assert")]
    assert errors == [] and res.exceptions == []
    assert seen["pwned"] is None and seen["scripts"] == 0
    assert seen["title"] == "test <b>report</b>"
    assert seen["figures"] == FIGURES
    assert seen["images"] == [True] * len(FIGURES)
    assert seen["table_rows"] >= 8
    assert seen["sections"] == [sid for sid, _ in SECTIONS]
    px = _png_pixels(res.screenshot_png)
    assert px.shape[0] > 500 and px.shape[1] > 800
    grey = px[..., :3].mean(axis=2)
    assert grey.std() > 0.05 and (grey < 0.5).mean() > 0.005  # text and lines, not blank


def test_a_filters_measurement_records_become_the_innovation_table() -> None:
    from mavpost.reports.assemble import innovations_table

    m = pd.DataFrame({"t_gps_s": [1.0, 1.0, 2.0], "sat": ["G01", "G02", "G01"],
                      "kind": ["pr", "tdcp", "pr"], "used": [True, True, False],
                      "reason": ["", "", "gate"], "slip": [False] * 3,
                      "innovation": [1.5, 0.01, 40.0], "innovation_var": [4.0, 1e-4, 4.0],
                      "sigma": [2.0, 0.01, 2.0]})
    tab = innovations_table(m)
    assert tab["kind"].tolist() == ["pseudorange", "carrier-phase range change"]
    np.testing.assert_allclose(tab["sigma"], [2.0, 0.01])
    assert tab["unit"].tolist() == ["m", "m"]


def test_a_filters_records_give_innovations_and_per_satellite_use() -> None:
    from mavpost.reports.assemble import measurement_use

    t = T0 + np.arange(0.0, 30.0, 0.25)
    ins = circle(t, name="ins")
    n = len(t)
    m = pd.DataFrame({"t_gps_s": np.repeat(t, 2), "sat": np.tile(["G01", "G02"], n),
                      "kind": "pr", "used": np.tile([True, False], n),
                      "reason": np.tile(["", "gate"], n), "slip": False,
                      "innovation": 0.5, "innovation_var": 1.0, "sigma": 1.0})
    m.loc[3, "slip"] = True
    use = measurement_use(m)
    assert use.to_dict("list") == {"sat": ["G01", "G02"], "offered": [n, n], "used": [n, 0],
                                   "rejected": [0, n], "slips": [0, 1]}
    text = render_html(report_inputs([ins], measurements={"ins": m}))
    assert 'id="fig-filter-use-0"' in text and 'id="fig-innovations-0-0"' in text


def test_a_planner_replay_json_goes_into_the_report(tmp_path: Path) -> None:
    """The JSON of ``plan replay --json``: read back, its statistics in a table and its
    paths and clearances drawn; a file that is not a replay is one error naming it."""
    import json

    from mavpost.errors import FormatError

    path = tmp_path / "intel.json"
    path.write_text(json.dumps(replay_doc("apf")))
    rep = read_replay_json(path)
    assert rep.name == "intel" and rep.summary["cycles"]["with_goal"] == 4
    t = T0 + np.arange(0.0, 30.0, 0.25)
    text = render_html(report_inputs([circle(t, name="ins")], planner_replays={"intel": rep}))
    assert 'id="fig-planning-0"' in text and "<h3>intel</h3>" in text
    assert "<td>rrt-connect</td><td>4</td><td>4 (100 %)</td><td>0.9 / 1 / 1.1</td>" in text
    assert "straight path blocked 2" in text
    bad = tmp_path / "other.json"
    bad.write_text(json.dumps({"solutions": []}))
    with pytest.raises(FormatError, match="not a planner replay"):
        read_replay_json(bad)
    bad.write_text("{")
    with pytest.raises(FormatError, match="not JSON"):
        read_replay_json(bad)


def test_one_replay_figure_draws_the_map_and_survives_malformed_parts() -> None:
    """The one figure builder of a replay JSON: the sensed map and track when the JSON has
    them, the blocked cycles' paths and the clearances; malformed parts are left out."""
    from mavpost.reports.replays import replay_figure

    doc = replay_doc("apf")
    doc["map"] = {"north_up": False, "occupied_xy_m": [[1.0, 2.0], [1.5, 2.0]],
                  "track_m": [[0.0, 0.0], [3.0, 0.0]]}
    ax, bx = replay_figure(doc).axes
    assert {"sensed obstacles", "track", "rrt-connect", "apf"} <= set(
        ax.get_legend_handles_labels()[1])
    assert sum(len(ln.get_xdata()) for ln in bx.get_lines()) == 8   # 4 cycles × 2 planners
    broken = {**doc, "map": "no", "cycles": [None, {"paths_seed0": [1, 2],
                                                  "records": "x", "goal_m": "here",
                                                  "straight_path_blocked": True}]}
    ax, bx = replay_figure(broken).axes
    assert not ax.get_lines() and not bx.get_lines()
