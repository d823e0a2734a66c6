"""Speed of the planning replay on a fixed window of the bundled sample flight.

    python benchmarks/bench_plan_replay_speed.py [--repeat 1] [--json OUT.json]

The window is scans 600–1499 (the first masts, trees and a building come into view), with a
fixed goal (the vehicle's position at scan 1500, so every version of the code plans the same
queries), a planning cycle every 50 scans and 2 seeds, every planner.  It prints the wall time
of the whole replay, of the scan integration alone (ray casting and tracking, no planners), and
per planner the summed planning time and validity checks.  Run it on two commits to compare
them (the numbers of one run are taken under the machine's load at the time: compare runs made
back to back).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np
from _common import machine

from mavpost.formats.registry import open_log
from mavpost.planning.replay import ReplayConfig, replay
from mavpost.planning.scans import scan_beams
from mavpost.planning.truth import truth_world
from mavpost.sample_data import sample_data_dir

FIRST, LAST = 600, 1500


def run(repeat: int) -> dict[str, Any]:
    """Time the window's replay ``repeat`` times; the best of each figure."""
    d = sample_data_dir()
    beams = scan_beams(open_log([d / "flight.mcap"]))
    truth = truth_world(d / "truth.json")
    sel = beams.select(np.arange(FIRST, LAST))
    goal = tuple(float(v) for v in beams.pos_m[LAST])
    out: dict[str, Any] = {"machine": machine(), "window_scans": [FIRST, LAST], "goal_m": goal}
    best: dict[str, float] = {}
    for _ in range(repeat):
        t = time.perf_counter()
        replay(sel, ReplayConfig(planners=("rrt-connect",), every=10 ** 9, goal=goal), truth)
        scans_s = time.perf_counter() - t
        t = time.perf_counter()
        rep = replay(sel, ReplayConfig(every=50, seeds=2, goal=goal), truth)
        total_s = time.perf_counter() - t
        best["scan_integration_s"] = min(best.get("scan_integration_s", np.inf), scans_s)
        best["replay_total_s"] = min(best.get("replay_total_s", np.inf), total_s)
        for name in rep.config.planners:
            rs = [r for r in rep.records() if r["planner"] == name]
            key = f"{name}_plan_s"
            best[key] = min(best.get(key, np.inf), float(sum(r["time_s"] for r in rs)))
            out[f"{name}_checks"] = int(sum(r["checks"] for r in rs))
            out[f"{name}_successes"] = f"{sum(r['status'] == 'success' for r in rs)}/{len(rs)}"
        out["cycles"] = len(rep.cycles)
    out.update(best)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    res = run(a.repeat)
    print(json.dumps(res, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
