"""Planner replays in the main report: read the JSON that ``mavpost plan replay --json``
writes and draw it.

The report embeds a replay from that JSON (its ``summary`` and ``cycles``), not from a
:class:`~mavpost.planning.replay.PlanReplay`, so a replay run once (it can take minutes)
goes into any number of reports.  :func:`replay_figure` is the one figure of a replay
JSON (the report's and any other caller's): the sensed map and track when the JSON has
them, the seed-0 paths of the cycles whose straight path was blocked, with their starts
and goals, and each successful path's smallest clearance against time.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from mavpost.errors import FormatError
from mavpost.reports.planning import COLOURS

REPLAY_WHAT = "mavpost plan replay"
"""The ``what`` field of a replay JSON."""


@dataclass(frozen=True)
class PlannerReplay:
    """One replay for the report.

    Attributes:
        name: shown in the report (the JSON file's stem unless given).
        source: the file it was read from.
        doc: the replay JSON (``what, config, kind, frame, pose_source, summary,
            cycles``…).
    """

    name: str
    source: str
    doc: Mapping[str, Any]

    @property
    def summary(self) -> Mapping[str, Any]:
        """The replay's ``summary`` (per-planner statistics and counts)."""
        s = self.doc.get("summary")
        return s if isinstance(s, Mapping) else {}


def read_replay_json(path: str | Path, name: str | None = None) -> PlannerReplay:
    """A replay JSON written by ``mavpost plan replay --json``.

    Raises:
        FormatError: not JSON, or not a replay (no ``what: mavpost plan replay``,
            ``summary`` or ``cycles``).
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(p, "file", f"cannot be read ({err}); give the JSON of "
                          "'mavpost plan replay --json'") from None
    except json.JSONDecodeError as err:
        raise FormatError(p, f"line {err.lineno}", f"not JSON ({err.msg}); give the JSON "
                          "of 'mavpost plan replay --json'") from None
    if not isinstance(doc, dict) or doc.get("what") != REPLAY_WHAT:
        raise FormatError(p, "top level", "not a planner replay (no \"what\": "
                          f"\"{REPLAY_WHAT}\"); give the JSON of 'mavpost plan replay "
                          "--json'")
    if not isinstance(doc.get("summary"), dict) or not isinstance(doc.get("cycles"), list):
        raise FormatError(p, "top level", "a planner replay without its summary or cycles; "
                          "write it again with 'mavpost plan replay --json'")
    return PlannerReplay(name or p.stem, str(p), doc)


def _points(v: Any) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return np.zeros((0, 2))
    a = np.atleast_2d(a)
    return a[:, :2] if a.ndim == 2 and a.shape[1] >= 2 else np.zeros((0, 2))


def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else np.nan


def replay_figure(doc: Mapping[str, Any], max_cycles: int = 40, title: str = "") -> Figure:
    """A replay JSON (``mavpost plan replay --json``, or
    :func:`mavpost.planning.replay.replay_json`) as one figure; malformed or missing parts
    are left out, never an error.

    Left: the sensed map and the track when the JSON has its ``map``, the seed-0 paths of
    up to ``max_cycles`` blocked cycles per planner, with starts (o) and goals (x); north
    up for an aircraft (``map.north_up``, else ``kind == "air"``: x north, y east).
    Right: the smallest clearance of each successful path (true where the replay had the
    truth world, else sensed) against time since the first cycle.
    """
    m = doc.get("map")
    m = m if isinstance(m, Mapping) else {}
    north_up = bool(m.get("north_up", doc.get("kind") == "air"))
    raw = doc.get("cycles")
    cycles = [c for c in (raw if isinstance(raw, list) else []) if isinstance(c, Mapping)]
    fig = Figure(figsize=(10.5, 4.4), layout="constrained")
    ax, bx = fig.subplots(1, 2, width_ratios=(1.3, 1.0))

    def xy(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (p[:, 1], p[:, 0]) if north_up else (p[:, 0], p[:, 1])

    occ, track = _points(m.get("occupied_xy_m")), _points(m.get("track_m"))
    if len(occ):
        ax.plot(*xy(occ), "s", color="k", ms=1.2, mew=0, label="sensed obstacles")
    if len(track):
        ax.plot(*xy(track), color="0.6", lw=0.6, label="track")
    seen: set[str] = set()
    for c in [c for c in cycles if c.get("straight_path_blocked")][:max_cycles]:
        paths = c.get("paths_seed0")
        for name, path in (paths.items() if isinstance(paths, Mapping) else ()):
            pts = _points(path)
            if len(pts):
                ax.plot(*xy(pts), color=COLOURS.get(str(name), "k"), lw=0.7,
                        label=str(name) if str(name) not in seen else None)
                seen.add(str(name))
        for key, mk in (("start_m", "o"), ("goal_m", "x")):
            pts = _points(c.get(key))
            if len(pts):
                ax.plot(*xy(pts), marker=mk, color="k", ms=4, ls="none")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]" if north_up else "x [m]")
    ax.set_ylabel("north [m]" if north_up else "y [m]")
    ax.set_title(title or ("Sensed map, track, goals and planned paths (seed 0)" if len(occ)
                           else "Planned paths (seed 0) of the blocked cycles"), fontsize=9)
    if seen or len(occ) or len(track):
        ax.legend(fontsize=7, loc="best")
    truth = doc.get("truth_world") is not None
    key = "min_clearance_true_m" if truth else "min_clearance_sensed_m"
    t0 = next((_num(c.get("t_gps_s")) for c in cycles), np.nan)
    by_planner: dict[str, list[tuple[float, float]]] = {}
    for c in cycles:
        t = _num(c.get("t_gps_s")) - t0
        recs = c.get("records")
        for r in (recs if isinstance(recs, list) else []):
            if isinstance(r, Mapping) and r.get("status") == "success":
                by_planner.setdefault(str(r.get("planner")), []).append((t, _num(r.get(key))))
    for name, tc in by_planner.items():
        a = np.asarray(tc, dtype=np.float64)
        bx.plot(a[:, 0], a[:, 1], ".", ms=4, color=COLOURS.get(name, "k"), label=name)
    bx.set_xlabel("time since the first cycle [s]")
    bx.set_ylabel(("true" if truth else "sensed") + " smallest clearance [m]")
    bx.grid(True, lw=0.3)
    if by_planner:
        bx.legend(fontsize=7)
    return fig


def summary_rows(rep: PlannerReplay) -> list[list[str]]:
    """Per planner, the report's text cells: planner, runs, successes (share), planning
    time, time to the first path, path length and smallest clearance (median / p90 /
    max, or min for the clearance).  Plain text: the report escapes it."""

    def stat(d: Any, keys: Sequence[str]) -> str:
        if not isinstance(d, Mapping):
            return "–"
        vals = [_num(d.get(k)) for k in keys]
        return " / ".join("–" if not np.isfinite(v) else f"{v:.3g}" for v in vals)

    rows = []
    planners = rep.summary.get("planners")
    for name, d in (planners.items() if isinstance(planners, Mapping) else ()):
        if not isinstance(d, Mapping):
            continue
        share = _num(d.get("success_share"))
        clear = d.get("min_clearance_true_m") or d.get("min_clearance_sensed_m")
        rows.append([str(name), str(d.get("runs", "–")),
                     f"{d.get('successes', '–')}"
                     + ("" if not np.isfinite(share) else f" ({100 * share:.0f} %)"),
                     stat(d.get("time_s"), ("median", "p90", "max")),
                     stat(d.get("time_first_s"), ("median", "p90", "max")),
                     stat(d.get("length_m"), ("median", "p90", "max")),
                     stat(clear, ("min", "median"))])
    return rows
