"""`mavpost plan`: sense-and-avoid path planning replayed over logged laser scans."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import click

from mavpost.errors import ConfigError, DataError
from mavpost.fileio import atomic_output, check_output_file, jsonable

if TYPE_CHECKING:
    from mavpost.log import NavSolution

PLANNER_CHOICES = ["apf", "rrt", "rrt-goal", "rrt-connect", "kino-rrt", "all"]


def _goal(text: str) -> str | tuple[float, ...]:
    if text in ("auto", "beyond", "waypoints"):
        return text
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError as err:
        raise ConfigError(f"--goal {text!r}: give 'beyond', 'waypoints' or a point "
                          "X,Y or X,Y,Z in metres of the planning frame") from err
    if len(v) not in (2, 3):
        raise ConfigError(f"--goal {text!r}: a point has 2 or 3 coordinates")
    return v


def _solution(path: str) -> NavSolution:
    from mavpost.formats.registry import open_file

    opened = open_file(path)
    if opened.solutions:
        return next(iter(opened.solutions.values()))
    if opened.log.reference is not None:
        return opened.log.reference
    raise DataError(f"{path}: holds no navigation solution; give a solution CSV, an RTKLIB "
                    ".pos file or an MCAP file with a solution")


@click.group()
def plan() -> None:
    """Sense-and-avoid path planning."""


@plan.command("replay")
@click.argument("logs", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--solution", "solution_path", type=click.Path(exists=True, dir_okay=False),
              help="Navigation solution for the vehicle's pose (default: the log's reference "
              "channel, else the poses logged with the scans).")
@click.option("--planner", "planner", type=click.Choice(PLANNER_CHOICES), default="all",
              show_default=True, help="Planner to replay.")
@click.option("--goal", "goal", default="auto", show_default=True,
              help="'beyond' (behind detected obstacles), 'waypoints' (the log's mission "
              "waypoints), 'auto' (waypoints if the log has any, else beyond) or a point "
              "X,Y[,Z] in metres of the planning frame.")
@click.option("--seeds", type=click.IntRange(1), default=20, show_default=True,
              help="Seeds per planning cycle and planner.")
@click.option("--seed", type=int, default=0, show_default=True, help="Base seed.")
@click.option("--every", type=click.IntRange(1), default=1, show_default=True,
              help="Scans per planning cycle (1: plan at every scan).")
@click.option("--max-cycles", type=click.IntRange(1), default=None,
              help="Stop after this many planning cycles with a goal.")
@click.option("--truth", "truth_path", type=click.Path(exists=True, dir_okay=False),
              default=None, help="A simulated flight's truth.json, to measure the paths' "
              "true clearance (default: truth.json beside the log, if there is one). "
              "Never used for planning.")
@click.option("--laser-fov-deg", type=click.FloatRange(0, 360, min_open=True), default=None,
              help="Override the laser's field of view (beams spread evenly, centred ahead).")
@click.option("--json", "json_out", type=click.Path(dir_okay=False),
              help="Write the metrics as JSON.")
@click.option("-o", "html_out", type=click.Path(dir_okay=False),
              help="Write the replay page (HTML).")
def plan_replay(logs: tuple[str, ...], solution_path: str | None, planner: str, goal: str,
                seeds: int, seed: int, every: int, max_cycles: int | None,
                truth_path: str | None, laser_fov_deg: float | None, json_out: str | None,
                html_out: str | None) -> None:
    """Replay path planners over the laser scans of LOGS, cycle by cycle, and report
    success, time, validity checks, path length, clearance, turn rate and bank."""
    import dataclasses

    import numpy as np

    from mavpost.formats.registry import open_log
    from mavpost.planning.replay import PLANNER_NAMES, ReplayConfig, replay, replay_json
    from mavpost.planning.scans import scan_beams
    from mavpost.planning.truth import truth_world

    inputs = [*logs, *([solution_path] if solution_path else [])]
    for out, what in ((json_out, "--json"), (html_out, "-o")):
        if out is not None:
            check_output_file(out, what=what, inputs=inputs)
    log = open_log(list(logs))
    if laser_fov_deg is not None and log.laser is not None:
        m = len(log.laser.angles_rad)
        half = np.deg2rad(laser_fov_deg) / 2
        log = log.replace(laser=dataclasses.replace(
            log.laser, angles_rad=np.linspace(-half, half, m)))
    sol = _solution(solution_path) if solution_path else None
    beams = scan_beams(log, sol, f"solution {solution_path}" if solution_path else "")
    if truth_path is None:
        first = Path(logs[0])
        cand = (first if first.is_dir() else first.parent) / "truth.json"
        truth_path = str(cand) if cand.is_file() and beams.dim == 3 else None
    truth = truth_world(truth_path) if truth_path else None
    wp = log.meta.extra.get("waypoints")
    waypoints = np.asarray(wp, dtype=np.float64) if wp is not None else None
    names = PLANNER_NAMES if planner == "all" else (planner,)
    cfg = ReplayConfig(planners=names, seeds=seeds, seed=seed, every=every,
                       max_cycles=max_cycles, goal=_goal(goal))
    click.echo(f"poses: {beams.pose_source}; frame: {beams.frame}")
    if truth is not None:
        click.echo(f"truth world (checking only, never planned in): {truth_path}")
    rep = replay(beams, cfg, truth, waypoints)
    s = rep.summary()
    c = s["cycles"]
    click.echo(f"scans {rep.n_scans}, planning cycles {c['planning_cycles']}, with a goal "
               f"{c['with_goal']}, straight path blocked {c['straight_path_blocked']}")
    if "obstacles" in s:
        o = s["obstacles"]
        click.echo(f"obstacles planned around: {o['n_planned_around']} of "
                   f"{o['in_truth_world']} in the truth world ({o['n_detected']} detected); "
                   f"ids {', '.join(str(i) for i in o['planned_around']) or 'none'}")
    for name, d in s["planners"].items():
        t = d["time_first_s"]
        line = (f"{name:12s} success {d['successes']}/{d['runs']}"
                f"  time to first median {_num(t['median'])} s p90 {_num(t['p90'])} s"
                f"  checks median {_num(d['checks']['median'])}")
        if "true_collisions" in d:
            line += (f"  true min clearance {_num(d['min_clearance_true_m']['min'])} m, "
                     f"collisions {d['true_collisions']}")
        if "trapped" in d:
            line += f"  trapped {d['trapped']}"
        if "limit_violations" in d:
            line += f"  limit violations {d['limit_violations']}"
        click.echo(line)
    if json_out:
        doc = jsonable(replay_json(rep), "replay", default=str)
        doc["logs"] = list(logs)
        with atomic_output(json_out) as tmp:
            tmp.write_text(json.dumps(doc, indent=1))
        click.echo(f"metrics: {json_out}")
    if html_out:
        from mavpost.reports.planning import write_replay_html

        write_replay_html(rep, html_out, list(logs))
        click.echo(f"page: {html_out}")


def _num(v: float | None) -> str:
    return "–" if v is None else f"{v:.3g}"
