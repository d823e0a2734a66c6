"""Planning speed: time to a first solution of RRT-Connect and goal-biased RRT on fixed 2-D
and 3-D worlds, against OMPL (PyPI ``ompl``, optional: geometric RRT and RRTConnect with a
Python validity checker on the same world) and against a plain-Python linear-scan RRT; and
the planning replay of the bundled sample flight (success, true clearance, limits).

    python benchmarks/bench_planning.py [--runs 20] [--write]
    python benchmarks/bench_planning.py --replay [--every 100] [--planners apf,rrt-goal]
        [--seeds 20] [--json A.json]
    python benchmarks/bench_planning.py --compose A.json B.json [--write]

Timings are taken on a shared machine under load from other jobs: compare the ratios
within one run, not the absolute figures across runs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import machine, write_section

from mavpost.planning.base import Problem
from mavpost.planning.rrt import RRT, LinearScanRRT, RRTConnect
from mavpost.planning.world import AnalyticWorld, Checker

R_SAFE = 1.5
START = "<!-- bench_planning start -->"
END = "<!-- bench_planning end -->"
REPLAY_START = "<!-- bench_planning replay start -->"
REPLAY_END = "<!-- bench_planning replay end -->"


def forest(dim: int) -> tuple[AnalyticWorld, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A fixed forest of 60 cylinders in a 200 m box (seed 42); 3-D: heights 20–100 m."""
    rng = np.random.default_rng(42)
    start = np.array([10.0, 10.0] + ([-30.0] if dim == 3 else []))
    goal = np.array([190.0, 190.0] + ([-30.0] if dim == 3 else []))
    xy, rad = [], []
    while len(xy) < 60:
        c = rng.uniform(20, 180, 2)
        r = rng.uniform(2, 6)
        if min(np.linalg.norm(c - start[:2]), np.linalg.norm(c - goal[:2])) > r + 10:
            xy.append(c)
            rad.append(r)
    h = rng.uniform(20, 100, 60) if dim == 3 else np.full(60, np.inf)
    w = AnalyticWorld(dim=dim, cyl_xy_m=np.array(xy), cyl_radius_m=np.array(rad), cyl_height_m=h)
    lo = np.array([0.0, 0.0] + ([-80.0] if dim == 3 else []))
    hi = np.array([200.0, 200.0] + ([-5.0] if dim == 3 else []))
    return w, start, goal, lo, hi


def ours(planner: Any, dim: int, runs: int) -> list[float]:
    w, s, g, lo, hi = forest(dim)
    out = []
    for seed in range(runs):
        ck = Checker(w, R_SAFE, lo, hi)
        res = planner.plan(Problem(ck, s, g, R_SAFE), np.random.default_rng(seed))
        out.append(res.time_first_s if res.success else float("nan"))
    return out


def ompl_times(name: str, dim: int, runs: int, step: float) -> list[float] | None:
    try:
        from ompl import base as ob
        from ompl import geometric as og
    except ImportError:
        return None
    try:
        from ompl import util as ou
        ou.setLogLevel(ou.LOG_WARN)
    except (ImportError, AttributeError):
        pass
    w, s, g, lo, hi = forest(dim)
    out = []
    for _ in range(runs):
        sp = ob.RealVectorStateSpace(dim)
        b = ob.RealVectorBounds(dim)
        for k in range(dim):
            b.setLow(k, float(lo[k]))
            b.setHigh(k, float(hi[k]))
        sp.setBounds(b)
        ss = og.SimpleSetup(sp)

        def valid(st: Any) -> bool:
            q = np.array([st[k] for k in range(dim)])
            return bool(w.clearance(q[None])[0] >= R_SAFE)

        ss.setStateValidityChecker(valid)
        a, z = sp.allocState(), sp.allocState()
        for k in range(dim):
            a[k] = float(s[k])
            z[k] = float(g[k])
        ss.setStartAndGoalStates(a, z, R_SAFE)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution((R_SAFE / 2) / si.getMaximumExtent())
        pl = og.RRTConnect(si) if name == "RRTConnect" else og.RRT(si)
        pl.setRange(step)
        if name == "RRT":
            pl.setGoalBias(0.05)
        ss.setPlanner(pl)
        t = time.perf_counter()
        solved = ss.solve(60.0)
        dt = time.perf_counter() - t
        out.append(dt if solved and ss.haveExactSolutionPath() else float("nan"))
    return out


def med(x: list[float]) -> str:
    ok = [v for v in x if np.isfinite(v)]
    if not ok:
        return "–"
    return f"{statistics.median(ok) * 1e3:.1f} ms ({len(ok)}/{len(x)} solved)"


def speed(runs: int) -> list[str]:
    rows = ["| world | planner | mavpost | OMPL 2 (Python checker) | plain-Python linear-scan "
            "RRT |", "|---|---|---|---|---|"]
    for dim in (2, 3):
        w, _s, _g, lo, hi = forest(dim)
        step = RRT().step_for(Checker(w, R_SAFE, lo, hi))
        lin = ours(LinearScanRRT(), dim, runs)
        for label, mine, oname in (("RRT-Connect", RRTConnect(), "RRTConnect"),
                                   ("goal-biased RRT (5 %)", RRT(goal_bias=0.05), "RRT")):
            t_m = ours(mine, dim, runs)
            t_o = ompl_times(oname, dim, runs, step)
            rows.append(f"| {dim}-D forest | {label} | {med(t_m)} | "
                        f"{'not installed' if t_o is None else med(t_o)} | {med(lin)} |")
            print(rows[-1], flush=True)
    return rows


def replay_run(every: int, planners: tuple[str, ...], seeds: int, seed: int,
               json_out: str | None, max_cycles: int | None = None,
               scans: tuple[int, int] | None = None) -> dict[str, Any]:
    """The full sample-flight replay of some planners; its summary (and where it ran)."""
    from mavpost.formats.registry import open_log
    from mavpost.planning.replay import ReplayConfig, replay
    from mavpost.planning.scans import scan_beams
    from mavpost.planning.truth import truth_world
    from mavpost.sample_data import sample_data_dir

    d = sample_data_dir()
    beams = scan_beams(open_log([d / "flight.mcap"]))
    if scans is not None:
        beams = beams.select(np.arange(scans[0], min(scans[1], len(beams))))
    truth = truth_world(d / "truth.json")
    t = time.perf_counter()
    rep = replay(beams, ReplayConfig(planners=planners, seeds=seeds, seed=seed, every=every,
                                     max_cycles=max_cycles), truth)
    doc = {"machine": machine(), "every": every, "seeds": seeds, "seed": seed,
           "planners": list(planners), "elapsed_s": time.perf_counter() - t,
           "command": " ".join(sys.argv), "summary": rep.summary()}
    if json_out:
        with open(json_out, "w") as f:
            json.dump(doc, f, indent=1)
    return doc


def compose(docs: list[dict[str, Any]]) -> list[str]:
    """RESULTS.md lines for replays run by :func:`replay_run`."""
    rows = [REPLAY_START, "### Sample-flight replay (bench_planning.py --replay)", ""]
    for doc in docs:
        s = doc["summary"]
        c, o = s["cycles"], s.get("obstacles", {})
        rows += [f"`{doc['command']}` — {doc['machine']}; {doc['elapsed_s']:.0f} s.", "",
                 f"Planning cycles {c['planning_cycles']} (every {doc['every']} scans), "
                 f"{c['with_goal']} with a goal, straight path blocked in "
                 f"{c['straight_path_blocked']}; {doc['seeds']} seeds per cycle.  True "
                 f"obstacles detected {o.get('n_detected')} of {o.get('in_truth_world')}, "
                 f"planned around {o.get('n_planned_around')} "
                 f"({', '.join(str(i) for i in o.get('planned_around', []))}).", "",
                 "| planner | runs | success | time to first median / p90 / max [s] | "
                 "checks median / p90 / max | length median [m] | true min clearance [m] | "
                 "moving obstacle min clearance [m] | true collisions | trapped / limit "
                 "violations |", "|---|---|---|---|---|---|---|---|---|---|"]
        for name, p in s["planners"].items():
            tf, ck = p["time_first_s"], p["checks"]
            ct = p.get("min_clearance_true_m", {})
            cm = p.get("min_clearance_moving_true_m", {})
            other = p.get("trapped", p.get("limit_violations", "–"))
            rows.append(f"| {name} | {p['runs']} | {p['successes']} "
                        f"({100 * (p['success_share'] or 0):.0f} %) | {_f(tf['median'])} / "
                        f"{_f(tf['p90'])} / {_f(tf['max'])} | {_f(ck['median'])} / "
                        f"{_f(ck['p90'])} / {_f(ck['max'])} | {_f(p['length_m']['median'])} | "
                        f"{_f(ct.get('min'))} | {_f(cm.get('min'))} | "
                        f"{p.get('true_collisions')} | {other} |")
        per = o.get("per_obstacle", {})
        if per:
            names = list(s["planners"])
            rows += ["", "Per true obstacle (labelled from the truth world, for checking): "
                     "cycles whose straight line it blocked, of those the cycles with a "
                     "path found, and the successful runs per planner:", "",
                     "| id | kind | detected | cycles blocking | planned around | "
                     + " | ".join(names) + " |", "|---|---|---|---|---|" + "---|" * len(names)]
            for i, d in per.items():
                rows.append(f"| {i} | {d['kind']} | {'yes' if d['detected'] else 'no'} | "
                            f"{d['cycles_blocking']} | {d['cycles_planned_around']} | "
                            + " | ".join(str(d["successes"][n]) for n in names) + " |")
        rows.append("")
    rows.append(REPLAY_END)
    return rows


def _f(v: Any) -> str:
    return "–" if v is None else f"{v:.3g}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--replay", action="store_true",
                    help="replay the whole sample flight instead of the speed table")
    ap.add_argument("--every", type=int, default=100)
    ap.add_argument("--planners", default="apf,rrt,rrt-goal,rrt-connect,kino-rrt",
                    help="planners of the replay (comma-separated)")
    ap.add_argument("--seeds", type=int, default=20, help="seeds of the replay")
    ap.add_argument("--seed", type=int, default=0, help="base seed of the replay")
    ap.add_argument("--json", default=None, help="write the replay's summary here")
    ap.add_argument("--scans", default=None,
                    help="replay only the scans FIRST:LAST (a window of the flight)")
    ap.add_argument("--max-cycles", type=int, default=None,
                    help="stop the replay after this many cycles with a goal")
    ap.add_argument("--compose", nargs="+", default=None,
                    help="write the replay section of RESULTS.md from these --json files")
    a = ap.parse_args()
    if a.compose:
        docs = [json.loads(Path(p).read_text()) for p in a.compose]
        text = "\n".join(compose(docs))
        print(text)
        if a.write:
            write_section(REPLAY_START, REPLAY_END, text)
        return
    if a.replay:
        win = tuple(int(v) for v in a.scans.split(":")) if a.scans else None
        doc = replay_run(a.every, tuple(a.planners.split(",")), a.seeds, a.seed, a.json,
                         a.max_cycles, win)  # type: ignore[arg-type]
        print("\n".join(compose([doc])))
        return
    lines = [START, "## Planning (bench_planning.py)", "",
             f"Machine: {machine()} — shared with other jobs, so compare within a row.", "",
             f"Time to a first solution, median over {a.runs} seeds, on fixed forests of 60 "
             f"cylinders in a 200 m box (start and goal at opposite corners), safety radius "
             f"{R_SAFE} m, edges checked every {R_SAFE / 2} m, the same step for all "
             "(OMPL: setRange, state-validity resolution set to the same spacing, "
             "goal bias 0.05, a Python validity callback on the same world):", ""]
    lines += speed(a.runs)
    lines.append(END)
    text = "\n".join(lines)
    print(text)
    if a.write:
        write_section(START, END, text)


if __name__ == "__main__":
    sys.exit(main())
