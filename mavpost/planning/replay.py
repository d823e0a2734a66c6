"""Replay of the planners over a log's laser scans, cycle by cycle, with metrics.

Every scan (in order) is ray-cast into the evidence grid and fed to the moving-obstacle
tracker (:mod:`mavpost.planning.grid`, :mod:`mavpost.planning.tracking`).  Every
``every``-th scan is a *planning cycle*: from the vehicle's state at that scan, each
planner plans to the cycle's goal in the world sensed so far (the static distance field
plus the tracked moving obstacles: swept over ``horizon_s`` for the geometric planners and
the potential field, predicted in time for the kinodynamic planner), once per seed.

Goals (``goal`` in :class:`ReplayConfig`):

* ``"waypoints"``: the next of the log's mission waypoints (``meta.extra["waypoints"]``,
  (x, y[, z]) in the planning frame) that is farther than ``beyond_m / 2``;
* a fixed point (x, y[, z]);
* ``"beyond"`` (the default when the log has no waypoints): a goal placed *beyond a
  detected obstacle* of the map sensed so far (:mod:`mavpost.planning.goals`): each cycle
  takes the detected obstacle within ``goal_max_range_m`` targeted least often so far and
  puts the goal ``beyond_m`` past its far side on the line from the vehicle through it, so
  that the straight path crosses it and the planners have to work.

Per cycle the replay records whether the straight line start → goal was blocked in the
sensed world, and per planner and seed: status, planning time, time to the first
solution, validity checks, nodes, path length, the smallest clearance in the sensed world
and — where a truth world is given — to the *true* obstacles (checked every 0.5 m, with
the moving obstacle at the time the vehicle would be there at its speed), the turn rate
and bank along the path (kinodynamic: of its controls; geometric: what the polyline's
corners would need), climb, and whether the potential field was trapped.

Where a truth world is given, the replay also says which *true* obstacles each cycle's
straight line was blocked by (for checking only: the sensed cells the line passes within
the safety radius of are labelled by the true obstacle they lie on, and a tracked moving
obstacle by the true moving one it follows), so that "obstacles planned around" counts the
true obstacles a successful path had to go around, per obstacle and planner.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from mavpost.errors import ConfigError, DataError
from mavpost.planning.apf import PotentialField
from mavpost.planning.base import (
    SUCCESS,
    Planner,
    PlanResult,
    Problem,
    VehicleLimits,
    path_length,
    polyline_turns,
)
from mavpost.planning.goals import GoalPick, MapGoals
from mavpost.planning.grid import EvidenceGrid, GridSpec
from mavpost.planning.kino import KinoRRT
from mavpost.planning.rrt import RRT, RRTConnect
from mavpost.planning.scans import ScanBeams
from mavpost.planning.tracking import Tracker, TrackerConfig, split_clusters
from mavpost.planning.truth import TruthLabeller, TruthWorld
from mavpost.planning.world import Checker, World, path_clearance, stack_worlds

FloatArray = npt.NDArray[np.float64]

PLANNER_NAMES = ("apf", "rrt", "rrt-goal", "rrt-connect", "kino-rrt")


@dataclass(frozen=True)
class ReplayConfig:
    """How a replay runs.  Fields left None take the preset of the log's kind: ``air``
    (3-D, a flight with a navigation solution) or ``ground`` (2-D, a planar log).

    Attributes:
        planners: names from :data:`PLANNER_NAMES`.
        seeds: seeds per cycle and planner (0 … seeds−1, offset by ``seed``).
        seed: base seed.
        every: scans per planning cycle (1: every scan).
        max_cycles: stop after this many planning cycles with a goal (None: all).
        goal: ``"auto"``, ``"beyond"``, ``"waypoints"`` or a point (x, y[, z]).
        vehicle_radius_m, margin_m: safety radius = their sum.
        cell_m: grid cell size.
        shadow_m: blocked depth behind each return until seen free.
        free_band_m: 3-D beams mark free only within this height of the laser.
        beyond_m: how far behind a return a goal is placed.
        goal_max_range_m: returns farther than this are not used for goals.
        box_margin_m: the planning box is the start-goal box grown by this.
        min_alt_m, alt_band_m: 3-D box: z within ±alt_band of start and goal, and at
            least ``min_alt_m`` above the frame's origin (the take-off point).
        horizon_s: how far ahead moving obstacles are swept.
        speed_mps: the planning speed (None: the vehicle's speed at the cycle, at least
            ``min_speed_mps``).
        min_speed_mps: lower bound of the planning speed (ground logs stand still).
        limits: vehicle limits of the kinodynamic planner (None: the preset's — a small
            fixed wing at 25 m/s in the air, a robot at 0.5 m/s on the ground).
        max_iter: sampling budget of the RRT family (kinodynamic: 3/5 of it).
        apf_rho0_m: potential field influence distance (None: 3 safety radii).
        moving_in_time: the kinodynamic planner, which carries time in its state, checks
            its arcs against the moving obstacles predicted to the time it would be there;
            False: it sees the swept capsules, as the geometric planners always do
            (:mod:`mavpost.planning.tracking`).
    """

    planners: tuple[str, ...] = PLANNER_NAMES
    seeds: int = 1
    seed: int = 0
    every: int = 1
    max_cycles: int | None = None
    goal: str | tuple[float, ...] = "auto"
    vehicle_radius_m: float | None = None
    margin_m: float | None = None
    cell_m: float | None = None
    shadow_m: float | None = None
    free_band_m: float | None = None
    beyond_m: float | None = None
    goal_max_range_m: float | None = None
    box_margin_m: float | None = None
    min_alt_m: float = 20.0
    alt_band_m: float = 40.0
    horizon_s: float | None = None
    speed_mps: float | None = None
    min_speed_mps: float | None = None
    limits: VehicleLimits | None = None
    max_iter: int = 5000
    apf_rho0_m: float | None = None
    moving_in_time: bool = True

    def __post_init__(self) -> None:
        bad = [p for p in self.planners if p not in PLANNER_NAMES]
        if bad or not self.planners:
            raise ConfigError(f"unknown planner(s) {bad}; choose from {', '.join(PLANNER_NAMES)}")
        if self.seeds < 1 or self.every < 1:
            raise ConfigError("seeds and every must be at least 1")


PRESETS: dict[str, dict[str, float]] = {
    # a small fixed-wing (2 m span) with a long-range laser at 10 Hz
    "air": {"vehicle_radius_m": 1.0, "margin_m": 4.0, "cell_m": 2.0, "shadow_m": 60.0,
            "free_band_m": 20.0, "beyond_m": 100.0, "goal_max_range_m": 400.0,
            "box_margin_m": 150.0, "horizon_s": 30.0,
            "min_speed_mps": 15.0},
    # an indoor robot (~0.5 m wide) with a planar laser
    "ground": {"vehicle_radius_m": 0.3, "margin_m": 0.1, "cell_m": 0.1, "shadow_m": 0.3,
               "free_band_m": float("inf"), "beyond_m": 1.5, "goal_max_range_m": 8.0,
               "box_margin_m": 3.0, "horizon_s": 10.0,
               "min_speed_mps": 0.3},
}


LIMITS = {"air": VehicleLimits(),
          "ground": VehicleLimits(speed_mps=0.5, speed_range_mps=(0.3, 1.0),
                                  max_bank_rad=float(np.deg2rad(45.0)), max_climb_mps=0.0,
                                  max_accel_mps2=0.5)}


def resolve(cfg: ReplayConfig, kind: str) -> ReplayConfig:
    """The config with every None field taken from the preset of ``kind``."""
    pre: dict[str, Any] = {k: v for k, v in PRESETS[kind].items() if getattr(cfg, k) is None}
    if cfg.limits is None:
        pre["limits"] = LIMITS[kind]
    return replace(cfg, **pre)


def make_planner(name: str, cfg: ReplayConfig, limits: VehicleLimits) -> Planner:
    """The planner of a name, with the replay's budgets."""
    r_safe = float(cfg.vehicle_radius_m or 0) + float(cfg.margin_m or 0)
    if name == "apf":
        rho0 = cfg.apf_rho0_m or 3.0 * r_safe
        return PotentialField(rho0_m=rho0, step_m=max(r_safe / 2, 0.05),
                              progress_tol_m=r_safe / 4, max_steps=max(cfg.max_iter, 500))
    if name == "rrt":
        return RRT(goal_bias=0.0, max_iter=cfg.max_iter, name="rrt")
    if name == "rrt-goal":
        return RRT(goal_bias=0.05, max_iter=cfg.max_iter, name="rrt-goal")
    if name == "rrt-connect":
        return RRTConnect(max_iter=cfg.max_iter)
    return KinoRRT(limits=limits, max_iter=max(3 * cfg.max_iter // 5, 100))


@dataclass(frozen=True)
class Cycle:
    """One planning cycle: its scan, state, goal and the planners' records.

    ``goal_obstacle`` is the true obstacle the goal's target lies on and ``blocking`` the
    true obstacles the straight line start → goal is blocked by in the sensed map (both
    from the truth world, for checking; None and () without one)."""

    scan: int
    t_gps_s: float
    start_m: FloatArray
    goal_m: FloatArray
    goal_source: str
    blocked_straight: bool
    goal_obstacle: int | None
    records: tuple[dict[str, Any], ...]
    paths: Mapping[str, FloatArray]
    blocking: tuple[int, ...] = ()


@dataclass(frozen=True)
class PlanReplay:
    """The result of a replay.

    Attributes:
        config: the resolved configuration.
        kind: ``air`` or ``ground``.
        frame, pose_source: words for the frame and the pose source.
        n_scans: scans replayed; cycles: the cycles with a goal.
        n_cycles_total: planning cycles (with or without a goal).
        map_spec, occupied, blocked: the final map.
        track_m: (N, dim) the vehicle's positions at the scans.
        tracks: moving-obstacle track states (t, centre, velocity, status) over time.
        truth: the truth world used for checking (None: none given).
        truth_track_m: the vehicle track in the truth frame (3-D) or None.
        obstacle_kinds: labels of the truth obstacles.
        detected_obstacles: ids of the true obstacles the final map or a moving track
            holds (labelled from the truth world, for checking).
    """

    config: ReplayConfig
    kind: str
    frame: str
    pose_source: str
    n_scans: int
    cycles: tuple[Cycle, ...]
    n_cycles_total: int
    map_spec: GridSpec
    occupied: npt.NDArray[np.bool_]
    blocked: npt.NDArray[np.bool_]
    track_m: FloatArray
    tracks: tuple[dict[str, Any], ...]
    truth_path: str | None
    obstacle_kinds: tuple[str, ...] = ()
    detected_obstacles: tuple[int, ...] = ()

    def records(self) -> list[dict[str, Any]]:
        """Every planner record of every cycle (one per planner and seed)."""
        return [r for c in self.cycles for r in c.records]

    def summary(self) -> dict[str, Any]:
        """Per-planner statistics and the replay's counts (see :func:`summarise`)."""
        return summarise(self)


def _stats(x: Sequence[float]) -> dict[str, float | None]:
    a = np.asarray([v for v in x if v is not None and np.isfinite(v)], dtype=np.float64)
    if a.size == 0:
        return {"min": None, "median": None, "p90": None, "max": None, "n": 0}
    return {"min": float(a.min()), "median": float(np.median(a)),
            "p90": float(np.percentile(a, 90)), "max": float(a.max()), "n": int(a.size)}


def summarise(rep: PlanReplay) -> dict[str, Any]:
    """Per planner: success share, and median / p90 / max over cycles and seeds of time,
    time to first solution, checks, length, clearances, turn rate, bank; counts of the
    replay (cycles, blocked straight lines, obstacles planned around)."""
    out: dict[str, Any] = {"planners": {}}
    recs = rep.records()
    for name in rep.config.planners:
        rs = [r for r in recs if r["planner"] == name]
        ok = [r for r in rs if r["status"] == SUCCESS]
        d: dict[str, Any] = {
            "runs": len(rs), "successes": len(ok),
            "success_share": (len(ok) / len(rs)) if rs else None,
            "statuses": {s: sum(r["status"] == s for r in rs)
                         for s in sorted({r["status"] for r in rs})},
            "time_s": _stats([r["time_s"] for r in rs]),
            "time_first_s": _stats([r["time_first_s"] for r in ok]),
            "checks": _stats([r["checks"] for r in rs]),
            "length_m": _stats([r["length_m"] for r in ok]),
            "min_clearance_sensed_m": _stats([r["min_clearance_sensed_m"] for r in ok]),
            "max_turn_rate_dps": _stats([r["max_turn_rate_dps"] for r in ok]),
            "max_bank_deg": _stats([r["max_bank_deg"] for r in ok]),
        }
        if rep.truth_path is not None:
            d["min_clearance_true_m"] = _stats([r["min_clearance_true_m"] for r in ok])
            d["min_clearance_moving_true_m"] = _stats(
                [r["min_clearance_moving_true_m"] for r in ok])
            d["true_collisions"] = sum(bool(r["true_collision"]) for r in ok)
        if name == "apf":
            d["trapped"] = sum(bool(r["trapped"]) for r in rs)
        if name == "kino-rrt":
            d["max_climb_mps"] = _stats([r["max_climb_mps"] for r in ok])
            d["limit_violations"] = sum(bool(r["limit_violation"]) for r in ok)
        out["planners"][name] = d
    blocked = [c for c in rep.cycles if c.blocked_straight]
    out["cycles"] = {"planning_cycles": rep.n_cycles_total, "with_goal": len(rep.cycles),
                     "straight_path_blocked": len(blocked)}
    if rep.truth_path is not None:
        out["obstacles"] = obstacle_counts(rep)
    out["moving_tracks"] = sorted({int(t["id"]) for t in rep.tracks if t["status"] == "moving"})
    return out


def obstacle_counts(rep: PlanReplay) -> dict[str, Any]:
    """Per true obstacle: how many cycles had their straight line blocked by it, in how many
    of those a planner found a path (it was *planned around*: every success is checked
    against the truth world, see ``true_collision``), and per planner the successful runs
    of those cycles; also how often it was the goal's target.  Needs a truth world."""
    per: dict[int, dict[str, Any]] = {}
    for i, kind in enumerate(rep.obstacle_kinds):
        per[i] = {"kind": kind, "detected": i in rep.detected_obstacles, "goal_target": 0,
                  "cycles_blocking": 0, "cycles_planned_around": 0,
                  "successes": {n: 0 for n in rep.config.planners}}
    for c in rep.cycles:
        if c.goal_obstacle is not None and c.goal_obstacle in per:
            per[c.goal_obstacle]["goal_target"] += 1
        ok = [r for r in c.records if r["status"] == SUCCESS]
        for i in c.blocking:
            if i not in per:
                continue
            per[i]["cycles_blocking"] += 1
            if ok:
                per[i]["cycles_planned_around"] += 1
            for r in ok:
                per[i]["successes"][r["planner"]] += 1
    around = sorted(i for i, d in per.items() if d["cycles_planned_around"] > 0)
    return {"in_truth_world": len(rep.obstacle_kinds),
            "detected": list(rep.detected_obstacles),
            "n_detected": len(rep.detected_obstacles),
            "goal_targets": sorted(i for i, d in per.items() if d["goal_target"] > 0),
            "planned_around": around, "n_planned_around": len(around),
            "per_obstacle": {str(i): d for i, d in per.items()}}


class _Goals:
    """The goal rule of a replay (see module docstring)."""

    def __init__(self, cfg: ReplayConfig, beams: ScanBeams, waypoints: FloatArray | None,
                 r_safe_m: float) -> None:
        self.cfg = cfg
        self.beams = beams
        self.wp = waypoints
        self.wp_i = 0
        self.fixed: FloatArray | None = None
        self.map_goals = MapGoals(float(cfg.beyond_m or 0), float(cfg.goal_max_range_m or 0),
                                  2.0 * r_safe_m, r_safe_m, cfg.min_alt_m)
        g = cfg.goal
        if not isinstance(g, str):
            v = np.asarray(g, dtype=np.float64)
            if len(v) < beams.dim:
                v = np.concatenate([v, [beams.pos_m[0, 2] if beams.dim == 3 else 0.0]])
            self.fixed = v[:beams.dim]
            self.mode = "fixed"
        elif g in ("auto", "waypoints") and waypoints is not None and len(waypoints):
            self.mode = "waypoints"
        elif g == "waypoints":
            raise DataError("the log holds no mission waypoints; use the goal 'beyond' "
                            "(behind detected obstacles) or give a goal point")
        else:
            self.mode = "beyond"

    def pick(self, k: int, grid: EvidenceGrid, moving: list[tuple[int, FloatArray, float]],
             blocked_at: Any) -> GoalPick | None:
        """The goal of the cycle at scan k, or None."""
        b, cfg = self.beams, self.cfg
        pos = b.pos_m[k]
        if self.mode == "fixed":
            assert self.fixed is not None
            return GoalPick(self.fixed, "given goal", None, None, 0)
        if self.mode == "waypoints":
            assert self.wp is not None
            while self.wp_i < len(self.wp) and float(np.linalg.norm(
                    self.wp[self.wp_i][:2] - pos[:2])) < float(cfg.beyond_m or 0) / 2:
                self.wp_i += 1
            if self.wp_i >= len(self.wp):
                return None
            return GoalPick(self.wp[self.wp_i][:b.dim], f"waypoint {self.wp_i}", None, None, 0)
        return self.map_goals.pick(grid, pos, moving, blocked_at)


def _kind(beams: ScanBeams) -> str:
    return "air" if beams.dim == 3 else "ground"


def replay(beams: ScanBeams, cfg: ReplayConfig, truth: TruthWorld | None = None,
           waypoints: FloatArray | None = None,
           progress: Any = None) -> PlanReplay:
    """Replay the planners over the scans (see module docstring).

    Args:
        beams: the scans' beams and the vehicle's states (:mod:`mavpost.planning.scans`).
        cfg: the replay configuration (None fields from the preset of the log's kind).
        truth: the true obstacle world, for checking only (never planned in).
        waypoints: (W, dim) mission waypoints in the planning frame, or None.
        progress: optional callable(k, n) told of each scan.
    Raises:
        DataError: the log is unsuitable (no scans, a truth world for a planar log).
    """
    if len(beams) == 0:
        raise DataError("no laser scans to replay")
    kind = _kind(beams)
    cfg = resolve(cfg, kind)
    if truth is not None and beams.origin_lla is None:
        raise DataError("a truth world needs a flight's navigation frame; this log is planar")
    dim = beams.dim
    r_safe = float(cfg.vehicle_radius_m or 0) + float(cfg.margin_m or 0)
    reach = min(beams.max_range_m, float(cfg.goal_max_range_m or 0) + float(cfg.beyond_m or 0)
                * 2.5 + float(cfg.box_margin_m or 0))
    lo_xy = beams.pos_m[:, :2].min(axis=0) - reach
    hi_xy = beams.pos_m[:, :2].max(axis=0) + reach
    spec = GridSpec.covering(lo_xy, hi_xy, float(cfg.cell_m or 1))
    if spec.nx * spec.ny > 60_000_000:
        raise ConfigError(f"the map would need {spec.nx} × {spec.ny} cells; give a larger "
                          "cell size")
    grid = EvidenceGrid(spec, shadow_m=float(cfg.shadow_m or 0),
                        free_band_m=float(cfg.free_band_m or np.inf))
    dalpha = float(np.median(np.abs(np.diff(np.arctan2(beams.dir_m[0, :, 1],
                                                       beams.dir_m[0, :, 0]))))) \
        if beams.dir_m.shape[1] > 1 else 0.01
    tracker = Tracker(TrackerConfig(gap_min_m=max(3 * float(cfg.cell_m or 1), 0.2),
                                    gate_m=max(15.0 if kind == "air" else 0.5, 4 * r_safe),
                                    min_speed_mps=1.0 if kind == "air" else 0.3,
                                    radius_pad_m=r_safe, dalpha_rad=dalpha,
                                    max_radius_m=20.0 if kind == "air" else 1.5))
    assert cfg.limits is not None
    planners = {n: make_planner(n, cfg, cfg.limits) for n in cfg.planners}
    goals = _Goals(cfg, beams, waypoints, r_safe)
    labeller = None if truth is None else TruthLabeller(truth, beams, r_safe,
                                                        float(cfg.cell_m or 1))
    cycles: list[Cycle] = []
    n_total = 0
    n = len(beams)
    for k in range(n):
        if progress is not None:
            progress(k, n)
        pts, ok = beams.hit_points(k)
        r = beams.range_m[k]
        clusters = split_clusters(pts, ok, np.where(ok, r, 0.0), dalpha, tracker.cfg.gap_min_m)
        prior = grid.prior_free(pts[:, :2])
        static = tracker.update(float(beams.t_gps_s[k]), pts, clusters, prior,
                                beams.origin_m[k])
        grid.integrate(np.broadcast_to(beams.origin_m[k], pts.shape), beams.dir_m[k], r,
                       beams.max_range_m, static)
        if k % cfg.every:
            continue
        n_total += 1
        if cfg.max_cycles is not None and len(cycles) >= cfg.max_cycles:
            break
        start = beams.pos_m[k].copy()
        if dim == 3 and -start[2] < cfg.min_alt_m:
            continue

        def blocked_at(g: FloatArray) -> bool:
            return grid.blocked_near(g, r_safe)

        active = tracker.active()
        moving = [(a.id, a.centre_m + a.velocity_mps * (float(beams.t_gps_s[k]) - a.t_gps_s),
                   a.radius_m) for a in active if a.status == "moving"]
        picked = goals.pick(k, grid, moving, blocked_at)
        if picked is None:
            continue
        goal, how = picked.goal_m, picked.how
        lo, hi = _box(start, goal, cfg, dim)
        rho0 = cfg.apf_rho0_m or 3.0 * r_safe
        static_world = grid.world(lo, hi, dim, pad_m=rho0 + r_safe)
        speed = cfg.speed_mps or max(float(np.linalg.norm(beams.vel_mps[k])),
                                     float(cfg.min_speed_mps or 0))
        moving_w = tracker.moving_world(float(beams.t_gps_s[k]), float(cfg.horizon_s or 0),
                                        dim)
        swept = None if moving_w is None else moving_w.swept()
        mw: World | None = moving_w if cfg.moving_in_time else swept
        parts: list[World] = [static_world] + ([mw] if mw is not None else [])
        world: World = stack_worlds(dim, parts)
        straight = Checker(world, r_safe, lo, hi)
        blocked_line = not straight.edge_free(start, goal)
        goal_obstacle = None
        blocking: tuple[int, ...] = ()
        if labeller is not None:
            t_k = float(beams.t_gps_s[k])
            if picked.aim_m is not None:
                goal_obstacle = labeller.label_target(picked, start, active, t_k)
            if blocked_line:
                blocking = labeller.blocking(grid, start, goal, active, swept, t_k)
        heading = float(beams.heading_rad[k])
        vel = beams.vel_mps[k]
        gamma = float(np.arctan2(-vel[2], np.hypot(vel[0], vel[1]))) if dim == 3 else 0.0
        records: list[dict[str, Any]] = []
        paths: dict[str, FloatArray] = {}
        for pi, (name, planner) in enumerate(planners.items()):
            for s in range(cfg.seeds):
                rng = np.random.default_rng([cfg.seed, s, k, pi])
                ck = Checker(world, r_safe, lo, hi)
                prob = Problem(ck, start, goal, goal_tol_m=r_safe, t0_s=float(beams.t_gps_s[k]),
                               heading_rad=heading, gamma_rad=gamma, speed_mps=speed)
                res = planner.plan(prob, rng)
                rec = _record(res, k, s, beams, world, truth, speed, cfg, r_safe)
                records.append(rec)
                if s == 0 and res.success:
                    paths[name] = res.samples if res.samples is not None else res.path
        cycles.append(Cycle(k, float(beams.t_gps_s[k]), start, goal, how, blocked_line,
                            goal_obstacle, tuple(records), paths, blocking))
    hist = tuple({"t_gps_s": h.t_gps_s, "id": h.id, "centre_m": h.centre_m.tolist(),
                  "velocity_mps": h.velocity_mps.tolist(), "radius_m": h.radius_m,
                  "status": h.status, "n_seen": h.n_seen} for h in tracker.history)
    occupied = grid.occupied()
    detected: tuple[int, ...] = ()
    if labeller is not None:
        z_mid = float(np.median(beams.pos_m[:, -1]))
        detected = labeller.detected(occupied, spec, z_mid, float(beams.t_gps_s[-1]), hist)
    return PlanReplay(cfg, kind, beams.frame, beams.pose_source, n, tuple(cycles), n_total,
                      spec, occupied, grid.blocked(), beams.pos_m.copy(), hist,
                      None if truth is None else truth.path,
                      () if truth is None else truth.kinds, detected)


def _box(start: FloatArray, goal: FloatArray, cfg: ReplayConfig,
         dim: int) -> tuple[FloatArray, FloatArray]:
    m = float(cfg.box_margin_m or 0)
    lo = np.minimum(start, goal) - m
    hi = np.maximum(start, goal) + m
    if dim == 3:
        lo[2] = min(start[2], goal[2]) - cfg.alt_band_m
        hi[2] = min(max(start[2], goal[2]) + cfg.alt_band_m, -cfg.min_alt_m)
        lo[2] = min(lo[2], hi[2] - 1.0)
    return lo, hi


def _record(res: PlanResult, k: int, seed: int, beams: ScanBeams, world: World,
            truth: TruthWorld | None, speed: float, cfg: ReplayConfig,
            r_safe: float) -> dict[str, Any]:
    rec: dict[str, Any] = {
        "scan": k, "seed": seed, "planner": res.planner, "status": res.status,
        "time_s": res.time_s, "time_first_s": res.time_first_s, "checks": res.n_checks,
        "nodes": res.n_nodes, "trapped": res.trapped, "length_m": None,
        "min_clearance_sensed_m": None, "min_clearance_true_m": None,
        "min_clearance_moving_true_m": None, "true_collision": None,
        "max_turn_rate_dps": None, "max_bank_deg": None, "max_climb_mps": None,
        "limit_violation": None,
    }
    if not res.success:
        return rec
    dense = res.samples if res.samples is not None else res.path
    rec["length_m"] = path_length(dense)
    t0 = float(beams.t_gps_s[k])
    if res.sample_t_s is not None:
        times = res.sample_t_s
    else:
        seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
        times = t0 + np.concatenate([[0.0], np.cumsum(seg)]) / max(speed, 1e-6)
    rec["min_clearance_sensed_m"] = float(path_clearance(world, dense, 0.5, times)[1].min())
    if truth is not None:
        p_w = truth.from_ecef(beams.to_ecef(dense))
        c = path_clearance(truth.world, p_w, 0.5, times)[1]
        rec["min_clearance_true_m"] = float(c.min())
        mov = truth.moving_only()
        if mov is not None:
            rec["min_clearance_moving_true_m"] = float(
                path_clearance(mov, p_w, 0.5, times)[1].min())
        rec["true_collision"] = bool(c.min() < float(cfg.vehicle_radius_m or 0))
    if res.controls:
        om = np.abs(res.controls["turn_rate_rps"])
        bank = np.abs(res.controls["bank_rad"])
        climb = np.abs(res.controls["climb_mps"])
        v = res.controls["speed_mps"]
        lim = cfg.limits
        assert lim is not None
        tol = 1e-9
        rec["max_turn_rate_dps"] = float(np.rad2deg(om.max()))
        rec["max_bank_deg"] = float(np.rad2deg(bank.max()))
        rec["max_climb_mps"] = float(climb.max()) if beams.dim == 3 else 0.0
        rec["limit_violation"] = bool(
            np.any(om > lim.max_turn_rate_rps(v) + tol) or np.any(bank > lim.max_bank_rad + tol)
            or np.any(climb > lim.max_climb_mps + tol)
            or np.any(v < lim.speed_range_mps[0] - tol) or np.any(v > lim.speed_range_mps[1] + tol))
    else:
        om, bank = polyline_turns(res.path, speed)
        rec["max_turn_rate_dps"] = float(np.rad2deg(om.max())) if om.size else 0.0
        rec["max_bank_deg"] = float(np.rad2deg(bank.max())) if bank.size else 0.0
    return rec


def replay_json(rep: PlanReplay, include_paths: bool = True) -> dict[str, Any]:
    """The replay as plain JSON: configuration, frame, pose source, summary, cycles."""
    cfg = asdict(rep.config)
    out: dict[str, Any] = {
        "what": "mavpost plan replay",
        "config": cfg,
        "kind": rep.kind,
        "frame": rep.frame,
        "pose_source": rep.pose_source,
        "truth_world": rep.truth_path,
        "n_scans": rep.n_scans,
        "summary": rep.summary(),
        "map": map_json(rep),
        "cycles": [
            {"scan": c.scan, "t_gps_s": c.t_gps_s, "start_m": c.start_m.tolist(),
             "goal_m": c.goal_m.tolist(), "goal_source": c.goal_source,
             "straight_path_blocked": c.blocked_straight, "goal_obstacle": c.goal_obstacle,
             "blocking_obstacles": list(c.blocking),
             "records": list(c.records),
             **({"paths_seed0": {k: v.tolist() for k, v in c.paths.items()}}
                if include_paths else {})}
            for c in rep.cycles],
    }
    return out



def map_json(rep: PlanReplay, max_cells: int = 20000, max_track: int = 2000) -> dict[str, Any]:
    """The final map as plain JSON: occupied cell centres (at most ``max_cells``, evenly
    thinned), the cell size, the vehicle's track (at most ``max_track`` points) and the axes
    (``north_up``: x north, y east)."""
    s = rep.map_spec
    ii, jj = np.nonzero(rep.occupied)
    step = max(1, int(np.ceil(len(ii) / max_cells)))
    xy = np.stack([s.x0_m + (ii[::step] + 0.5) * s.cell_m,
                   s.y0_m + (jj[::step] + 0.5) * s.cell_m], axis=1)
    tstep = max(1, int(np.ceil(len(rep.track_m) / max_track)))
    return {"cell_m": s.cell_m, "occupied_xy_m": np.round(xy, 2).tolist(),
            "thinned_by": step, "track_m": np.round(rep.track_m[::tstep], 2).tolist(),
            "north_up": rep.kind == "air"}
