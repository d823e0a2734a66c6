"""Figures and the self-contained HTML page of a planning replay.

Figures return a :class:`matplotlib.figure.Figure` and never show it; the page embeds
them as SVG, so one file holds everything.
"""

from __future__ import annotations

import html
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure

from mavpost.fileio import atomic_output
from mavpost.planning.grid import GridSpec
from mavpost.planning.replay import PlanReplay

COLOURS = {"apf": "tab:orange", "rrt": "tab:green", "rrt-goal": "tab:olive",
           "rrt-connect": "tab:blue", "kino-rrt": "tab:red"}


def occupancy_figure(occupied: npt.NDArray[np.bool_], spec: GridSpec, *,
                     track_m: npt.NDArray[np.float64] | None = None, title: str = "",
                     north_up: bool = False, size_in: float = 8.0) -> Figure:
    """The occupied cells of a map (black on white), with the vehicle's track.

    Args:
        occupied: (nx, ny) cells.
        spec: the grid.
        track_m: (N, ≥2) positions to draw, or None.
        title: axes title.
        north_up: the frame is north-east (x north, y east): draw east to the right and
            north up; otherwise x to the right and y up.
        size_in: figure width.
    """
    x0, x1, y0, y1 = spec.extent
    fig = Figure(figsize=(size_in, size_in * 0.75), layout="constrained")
    ax = fig.add_subplot()
    if north_up:
        ax.imshow(occupied, origin="lower", extent=(y0, y1, x0, x1), cmap="gray_r",
                  interpolation="nearest")
        if track_m is not None:
            ax.plot(track_m[:, 1], track_m[:, 0], color="0.55", lw=0.6, label="track")
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
    else:
        ax.imshow(occupied.T, origin="lower", extent=(x0, x1, y0, y1), cmap="gray_r",
                  interpolation="nearest")
        if track_m is not None:
            ax.plot(track_m[:, 0], track_m[:, 1], color="0.55", lw=0.6, label="track")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    return fig


def replay_map_figure(rep: PlanReplay, max_cycles: int = 40) -> Figure:
    """The final map with the track, the goals and the first seed's paths of up to
    ``max_cycles`` cycles whose straight path was blocked."""
    north_up = rep.kind == "air"
    occ = rep.occupied
    fig = occupancy_figure(occ, rep.map_spec, track_m=rep.track_m, north_up=north_up,
                           title="Sensed map, track, goals and planned paths (seed 0)")
    ax = fig.axes[0]

    def xy(p: npt.NDArray[np.float64]) -> tuple[Any, Any]:
        p = np.atleast_2d(p)
        return (p[:, 1], p[:, 0]) if north_up else (p[:, 0], p[:, 1])

    shown = [c for c in rep.cycles if c.blocked_straight][:max_cycles]
    done: set[str] = set()
    for c in shown:
        for name, path in c.paths.items():
            ax.plot(*xy(path), color=COLOURS.get(name, "k"), lw=0.7,
                    label=name if name not in done else None)
            done.add(name)
        ax.plot(*xy(c.goal_m), marker="x", color="k", ms=4, ls="none")
    if shown:
        pts = np.concatenate([np.concatenate([c.start_m[None], c.goal_m[None]]) for c in shown])
        a, b = xy(pts)
        pad = 0.15 * max(np.ptp(a), np.ptp(b), 1.0)
        ax.set_xlim(a.min() - pad, a.max() + pad)
        ax.set_ylim(b.min() - pad, b.max() + pad)
    ax.legend(loc="best", fontsize=7)
    return fig


def clearance_figure(rep: PlanReplay) -> Figure:
    """Per planner, the smallest clearance of each successful path (true where a truth
    world was given, else sensed) against the cycle's time."""
    key = "min_clearance_true_m" if rep.truth_path else "min_clearance_sensed_m"
    fig = Figure(figsize=(9.0, 3.8), layout="constrained")
    ax = fig.add_subplot()
    t0 = rep.cycles[0].t_gps_s if rep.cycles else 0.0
    for name in rep.config.planners:
        rs = [(r["scan"], r[key]) for r in rep.records()
              if r["planner"] == name and r[key] is not None]
        if not rs:
            continue
        t = {c.scan: c.t_gps_s - t0 for c in rep.cycles}
        ax.plot([t[s] for s, _ in rs], [v for _, v in rs], ".", ms=3,
                color=COLOURS.get(name, "k"), label=name)
    r_v = float(rep.config.vehicle_radius_m or 0)
    ax.axhline(r_v, color="k", lw=0.8, ls="--", label="vehicle radius")
    ax.set_xlabel("time since the first cycle [s]")
    ax.set_ylabel(("true" if rep.truth_path else "sensed") + " min clearance [m]")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, ncol=3)
    return fig


def _svg(fig: Figure) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg")
    text = buf.getvalue()
    return text[text.index("<svg"):]


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.3g}"
    return html.escape(str(v))


def stats_table(summary: dict[str, Any]) -> str:
    """An HTML table of the per-planner statistics (median / p90 / max)."""
    cols = [("time_s", "planning time [s]"), ("time_first_s", "time to first [s]"),
            ("checks", "validity checks"), ("length_m", "path length [m]"),
            ("min_clearance_true_m", "true min clearance [m]"),
            ("min_clearance_sensed_m", "sensed min clearance [m]"),
            ("max_turn_rate_dps", "max turn rate [°/s]"), ("max_bank_deg", "max bank [°]")]
    head = "<tr><th>planner</th><th>runs</th><th>success</th><th>other</th>" + "".join(
        f"<th>{html.escape(label)}<br><small>median / p90 / max</small></th>"
        for _, label in cols) + "</tr>"
    rows = []
    for name, d in summary["planners"].items():
        other = {k: v for k, v in d.items() if k in ("trapped", "true_collisions",
                                                     "limit_violations")}
        cells = []
        for key, _ in cols:
            s = d.get(key)
            cells.append("<td>–</td>" if not s else
                         f"<td>{_fmt(s['median'])} / {_fmt(s['p90'])} / {_fmt(s['max'])}</td>")
        share = d["success_share"]
        rows.append(f"<tr><td>{html.escape(name)}</td><td>{d['runs']}</td>"
                    f"<td>{d['successes']} ({_fmt(None if share is None else 100 * share)} %)"
                    f"</td><td>{html.escape(json.dumps(other))}</td>{''.join(cells)}</tr>")
    return f"<table>{head}{''.join(rows)}</table>"


def obstacles_table(summary: dict[str, Any]) -> str:
    """An HTML table of the per-true-obstacle counts (empty without a truth world)."""
    o = summary.get("obstacles")
    if not o:
        return ""
    names = list(summary["planners"])
    head = ("<tr><th>id</th><th>kind</th><th>detected</th><th>goal target</th>"
            "<th>cycles blocking</th><th>planned around</th>"
            + "".join(f"<th>{html.escape(n)}</th>" for n in names) + "</tr>")
    rows = [f"<tr><td>{i}</td><td>{html.escape(d['kind'])}</td>"
            f"<td>{'yes' if d['detected'] else 'no'}</td><td>{d['goal_target']}</td>"
            f"<td>{d['cycles_blocking']}</td><td>{d['cycles_planned_around']}</td>"
            + "".join(f"<td>{d['successes'][n]}</td>" for n in names) + "</tr>"
            for i, d in o["per_obstacle"].items()]
    return f"<table>{head}{''.join(rows)}</table>"


def write_replay_html(rep: PlanReplay, path: str | Path, sources: list[str]) -> None:
    """Write the replay page (map, paths, clearances, statistics) as one HTML file."""
    s = rep.summary()
    figs = [replay_map_figure(rep), clearance_figure(rep)]
    body = [f"<h1>Planning replay</h1><p>Logs: {html.escape(', '.join(sources))}<br>"
            f"Poses: {html.escape(rep.pose_source)}; frame: {html.escape(rep.frame)}<br>"
            f"Scans: {rep.n_scans}; planning cycles: {s['cycles']['planning_cycles']}, "
            f"with a goal: {s['cycles']['with_goal']}, straight path blocked: "
            f"{s['cycles']['straight_path_blocked']}; seeds per cycle: {rep.config.seeds}</p>"]
    if "obstacles" in s:
        o = s["obstacles"]
        body.append(f"<p>True obstacles (checking only, {html.escape(str(rep.truth_path))}): "
                    f"{o['in_truth_world']}, detected {o['n_detected']}; planned around "
                    f"(the straight path blocked by it and a path found): "
                    f"{o['n_planned_around']} — ids {o['planned_around']}</p>")
    body.append(stats_table(s))
    body.append(obstacles_table(s))
    body += [f"<figure>{_svg(f)}</figure>" for f in figs]
    cfg = json.dumps({k: v for k, v in json.loads(json.dumps(
        rep.config.__dict__, default=lambda o: o.__dict__)).items()}, indent=1)
    body.append(f"<h2>Configuration</h2><pre>{html.escape(cfg)}</pre>")
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>mavpost planning replay"
            "</title><style>body{font-family:sans-serif;max-width:1200px;margin:auto}"
            "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #bbb;"
            "padding:3px 6px}</style></head><body>" + "".join(body) + "</body></html>")
    with atomic_output(path) as tmp:
        tmp.write_text(page, encoding="utf-8")
