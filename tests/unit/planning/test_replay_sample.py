"""The replay on the bundled sample flight: paths against the true world, limits, the
moving obstacle, determinism.  A few cycles only (full replays are in benchmarks/)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mavpost.fileio import jsonable
from mavpost.formats.registry import open_log
from mavpost.planning.replay import PlanReplay, ReplayConfig, replay, replay_json
from mavpost.planning.scans import ScanBeams, scan_beams
from mavpost.planning.truth import TruthWorld, truth_world
from mavpost.reports.planning import write_replay_html
from mavpost.reports.replays import replay_figure
from mavpost.sample_data import sample_data_dir

TIMING = ("time_s", "time_first_s")


@pytest.fixture(scope="module")
def flight() -> tuple[ScanBeams, TruthWorld]:
    d = sample_data_dir()
    log = open_log([d / "flight.mcap"])
    return scan_beams(log), truth_world(d / "truth.json")


@pytest.fixture(scope="module")
def window(flight: tuple[ScanBeams, TruthWorld]) -> ScanBeams:
    """Scans from 10 s before to 20 s after the first return seen in the air."""
    beams, _ = flight
    ret = np.isfinite(beams.range_m).any(axis=1) & (-beams.pos_m[:, 2] > 30.0)
    t0 = float(beams.t_gps_s[np.flatnonzero(ret)[0]])
    return beams.select((beams.t_gps_s > t0 - 10.0) & (beams.t_gps_s < t0 + 20.0))


def _check_records(rep: object, truth: TruthWorld) -> None:
    recs = rep.records()  # type: ignore[attr-defined]
    assert recs
    for r in recs:
        if r["status"] != "success":
            continue
        # every successful path is clear of the true obstacles inflated by the vehicle
        # radius, checked every 0.5 m with the moving obstacle where it was at that time
        assert not r["true_collision"], r
        assert r["min_clearance_true_m"] >= rep.config.vehicle_radius_m  # type: ignore
        if r["planner"] == "kino-rrt":
            assert r["limit_violation"] is False


@pytest.fixture(scope="module")
def small(flight: tuple[ScanBeams, TruthWorld], window: ScanBeams) -> PlanReplay:
    return replay(window, ReplayConfig(every=20, max_cycles=2, seeds=1, max_iter=2000),
                  flight[1])


def test_replay_paths_are_clear_of_the_true_world(flight: tuple[ScanBeams, TruthWorld],
                                                  small: PlanReplay) -> None:
    truth = flight[1]
    rep = small
    assert len(rep.cycles) == 2
    assert "log's reference channel" in rep.pose_source
    s = rep.summary()
    assert s["cycles"]["straight_path_blocked"] >= 1   # goals beyond obstacles make work
    for name in ("apf", "rrt-connect", "rrt-goal"):
        assert s["planners"][name]["runs"] == 2
    assert s["planners"]["rrt-connect"]["successes"] >= 1
    _check_records(rep, truth)
    # a goal lies behind the return it was placed beyond, and that return is on a true
    # obstacle (the reference pose, mounting and lever arm put it there)
    c = rep.cycles[0]
    assert c.goal_obstacle is not None
    # the straight line was blocked by the obstacle the goal was placed behind
    assert c.blocked_straight and c.goal_obstacle in c.blocking
    o = s["obstacles"]
    assert c.goal_obstacle in o["planned_around"] and c.goal_obstacle in o["detected"]
    d = o["per_obstacle"][str(c.goal_obstacle)]
    assert d["cycles_planned_around"] >= 1 and d["successes"]["rrt-connect"] >= 1


def test_replay_json_figure_and_page(small: PlanReplay, tmp_path: Path) -> None:
    doc = json.loads(json.dumps(jsonable(replay_json(small), "replay", default=str)))
    assert doc["map"]["occupied_xy_m"] and doc["map"]["north_up"]
    for name, p in doc["summary"]["planners"].items():
        assert set(p["time_first_s"]) >= {"median", "p90", "max"}, name
    fig = replay_figure(doc)
    assert len(fig.axes) == 2                       # map with paths, clearances
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "sensed obstacles" in labels and "track" in labels
    out = tmp_path / "r.html"
    write_replay_html(small, out, ["flight.mcap"])
    page = out.read_text()
    assert "planned around" in page and "cycles blocking" in page and "<svg" in page


def test_same_seed_same_replay(flight: tuple[ScanBeams, TruthWorld], window: ScanBeams) -> None:
    truth = flight[1]
    cfg = ReplayConfig(every=25, max_cycles=2, seeds=2, planners=("apf", "rrt-connect"))
    a, b = replay(window, cfg, truth), replay(window, cfg, truth)
    strip = [{k: v for k, v in r.items() if k not in TIMING} for r in a.records()]
    assert strip == [{k: v for k, v in r.items() if k not in TIMING} for r in b.records()]
    np.testing.assert_array_equal(a.occupied, b.occupied)


def test_moving_obstacle_tracked_and_avoided(flight: tuple[ScanBeams, TruthWorld]) -> None:
    beams, truth = flight
    w = truth.world
    assert w.sph_p0_m is not None and len(w.sph_radius_m) == 1
    # the time the vehicle comes nearest to the moving obstacle (from the truth, to pick
    # the scans; the replay itself never sees the truth world)
    p_w = truth.from_ecef(beams.to_ecef(beams.pos_m))
    d = np.linalg.norm(p_w - w.sphere_centres(beams.t_gps_s, len(p_w))[:, 0], axis=1)
    t_c = float(beams.t_gps_s[int(np.argmin(d))])
    sel = beams.select((beams.t_gps_s > t_c - 30.0) & (beams.t_gps_s < t_c + 3.0))
    rep = replay(sel, ReplayConfig(every=10, seeds=1, planners=("rrt-connect", "rrt-goal")),
                 truth)
    moving = [t for t in rep.tracks if t["status"] == "moving"]
    assert moving, "the balloon was not tracked as moving"
    v_true = w.sph_v_mps[0]                                            # in w (NED)
    # planning frame and w are both NED tangent planes at the start: the same axes to
    # well below a milliradian over the flight's few km.  The median over the track's
    # life: at the closest pass the fan cuts only a sliver of the balloon
    v_med = np.median(np.array([t["velocity_mps"][:2] for t in moving]), axis=0)
    np.testing.assert_allclose(v_med, v_true[:2], atol=1.0)
    _check_records(rep, truth)
    assert any(r["status"] == "success" for r in rep.records())
