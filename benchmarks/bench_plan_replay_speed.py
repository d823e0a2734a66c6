"""Speed of the planning replay on a fixed window of the bundled sample flight.

    python benchmarks/bench_plan_replay_speed.py [--repeat 1] [--json OUT.json]
    python benchmarks/bench_plan_replay_speed.py --kernels [--write]

The window is scans 600–1499 (the first masts, trees and a building come into view), with a
fixed goal (the vehicle's position at scan 1500, so every version of the code plans the same
queries), a planning cycle every 50 scans and 2 seeds, every planner.  It prints the wall time
of the whole replay, of the scan integration alone (ray casting and tracking, no planners), and
per planner the summed planning time and validity checks.  Run it on two commits to compare
them (the numbers of one run are taken under the machine's load at the time: compare runs made
back to back).

``--kernels`` times the replay's inner pieces against their previous numpy forms, kept here
as peers and run in the same process (so the ratios hold under any load): the distance
field's bilinear interpolation (every validity check of the sensed map), the kinodynamic
arc integration, and the split of a scan into clusters (every scan); CPU time per call,
best of 5 repeats.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np
from _common import machine, write_section

from mavpost.formats.registry import open_log
from mavpost.planning.replay import ReplayConfig, replay
from mavpost.planning.scans import scan_beams
from mavpost.planning.truth import truth_world
from mavpost.sample_data import sample_data_dir

FIRST, LAST = 600, 1500
START = "<!-- bench_plan_replay_speed start -->"
END = "<!-- bench_plan_replay_speed end -->"


def interp_numpy(f: np.ndarray, spec: Any, xy: np.ndarray) -> np.ndarray:
    """The distance field's bilinear interpolation as it was in numpy (the peer)."""
    u = np.clip((xy[:, 0] - spec.x0_m) / spec.cell_m - 0.5, 0.0, spec.nx - 1.0)
    v = np.clip((xy[:, 1] - spec.y0_m) / spec.cell_m - 0.5, 0.0, spec.ny - 1.0)
    i = np.minimum(np.floor(u).astype(np.int64), max(spec.nx - 2, 0))
    j = np.minimum(np.floor(v).astype(np.int64), max(spec.ny - 2, 0))
    fu, fv = u - i, v - j
    i1, j1 = np.minimum(i + 1, spec.nx - 1), np.minimum(j + 1, spec.ny - 1)
    return np.asarray((1 - fu) * (1 - fv) * f[i, j] + fu * (1 - fv) * f[i1, j]
                      + (1 - fu) * fv * f[i, j1] + fu * fv * f[i1, j1])


def propagate_numpy(pos: np.ndarray, psi: float, speed: float, om: np.ndarray, cl: np.ndarray,
                    ac: np.ndarray, dt: float, v_lo: float, v_hi: float, max_ds: float
                    ) -> np.ndarray:
    """The kinodynamic arc integration as it was in numpy (the peer): (C, P, dim)."""
    dim = len(pos)
    n = max(2, int(np.ceil(dt * v_hi / max_ds)))
    tau = np.linspace(0.0, dt, n + 1)
    v = np.clip(speed + ac[:, None] * tau[None], v_lo, v_hi)
    ps = psi + om[:, None] * tau[None]
    gam = np.arcsin(np.clip(cl[:, None] / v, -1.0, 1.0))
    vh = v * np.cos(gam)
    vel = np.stack([vh * np.cos(ps), vh * np.sin(ps), -v * np.sin(gam)], axis=-1)[..., :dim]
    inc = 0.5 * (vel[:, 1:] + vel[:, :-1]) * (dt / n)
    return np.concatenate([np.broadcast_to(pos, (len(om), 1, dim)),
                           pos + np.cumsum(inc, axis=1)], axis=1)


def clusters_loop(points: np.ndarray, ok: np.ndarray, ranges: np.ndarray, dalpha: float,
                  gap_min: float, gap_beams: float = 3.0) -> list[np.ndarray]:
    """The split of a scan into clusters as it was, a Python loop over beam pairs (peer)."""
    import itertools

    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return []
    out, cur = [], [int(idx[0])]
    for a, b in itertools.pairwise(idx):
        gap = max(gap_min, gap_beams * float(ranges[b]) * dalpha)
        if b - a <= 2 and float(np.linalg.norm(points[b] - points[a])) <= gap:
            cur.append(int(b))
        else:
            out.append(np.array(cur, dtype=np.int64))
            cur = [int(b)]
    out.append(np.array(cur, dtype=np.int64))
    return out


def per_call(fn: Any, n: int) -> float:
    """CPU seconds per call of fn(), best of 5 repeats of n calls."""
    best = np.inf
    for _ in range(5):
        t = time.process_time()
        for _ in range(n):
            fn()
        best = min(best, (time.process_time() - t) / n)
    return float(best)


def kernels() -> list[str]:
    """Rows of the kernels table (see module docstring)."""
    from mavpost.planning.base import VehicleLimits
    from mavpost.planning.grid import GridSpec, GridWorld
    from mavpost.planning.kino import propagate
    from mavpost.planning.tracking import split_clusters

    rng = np.random.default_rng(0)
    spec = GridSpec(0.0, 0.0, 2.0, 400, 400)
    w = GridWorld.from_blocked(rng.random((400, 400)) > 0.995, spec, 3)
    rows = ["| piece | call | numpy / loop (peer) [µs] | now [µs] | ratio |",
            "|---|---|---|---|---|"]
    for n_pts, what in ((20, "an edge of 20 points"), (336, "a kinodynamic batch, 336 points")):
        xy = rng.uniform(0.0, 800.0, (n_pts, 3))
        np.testing.assert_allclose(w.clearance(xy), interp_numpy(w.dist_m, spec, xy) - 1.0,
                                   atol=1e-9)
        a = per_call(lambda xy=xy: interp_numpy(w.dist_m, spec, xy) - 1.0, 2000)
        b = per_call(lambda xy=xy: w.clearance(xy), 2000)
        rows.append(f"| sensed-map clearance | {what} | {a * 1e6:.1f} | {b * 1e6:.1f} | "
                    f"{a / b:.1f}× |")
    lim = VehicleLimits()
    u = np.column_stack([rng.uniform(-0.3, 0.3, 7), rng.uniform(-3, 3, 7), rng.uniform(-1, 1, 7)])
    x0 = np.array([0.0, 0.0, -100.0])
    ref = propagate_numpy(x0, 0.3, 25.0, u[:, 0], u[:, 1], u[:, 2], 4.0, 20.0, 30.0, 2.5)
    np.testing.assert_allclose(propagate(x0, 0.3, 25.0, u[:, 0], u[:, 1], u[:, 2], 4.0, lim,
                                         2.5).pos, ref, atol=1e-9)
    a = per_call(lambda: propagate_numpy(x0, 0.3, 25.0, u[:, 0], u[:, 1], u[:, 2], 4.0, 20.0,
                                         30.0, 2.5), 2000)
    b = per_call(lambda: propagate(x0, 0.3, 25.0, u[:, 0], u[:, 1], u[:, 2], 4.0, lim, 2.5),
                 2000)
    rows.append(f"| kinodynamic arcs | 7 controls × 49 points | {a * 1e6:.1f} | "
                f"{b * 1e6:.1f} | {a / b:.1f}× |")
    ang = np.deg2rad(np.linspace(-45, 45, 91))
    r = np.where(rng.random(91) < 0.3, np.nan, 300.0 + 5.0 * rng.standard_normal(91))
    r[20:40] = 120.0
    ok = np.isfinite(r)
    pts = np.stack([np.where(ok, r, 0) * np.cos(ang), np.where(ok, r, 0) * np.sin(ang)], axis=1)
    da = float(ang[1] - ang[0])
    assert [c.tolist() for c in split_clusters(pts, ok, np.where(ok, r, 0), da, 6.0)] == \
        [c.tolist() for c in clusters_loop(pts, ok, np.where(ok, r, 0), da, 6.0)]
    a = per_call(lambda: clusters_loop(pts, ok, np.where(ok, r, 0), da, 6.0), 1000)
    b = per_call(lambda: split_clusters(pts, ok, np.where(ok, r, 0), da, 6.0), 1000)
    rows.append(f"| scan clusters | 91 beams | {a * 1e6:.1f} | {b * 1e6:.1f} | "
                f"{a / b:.1f}× |")
    return rows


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
    ap.add_argument("--kernels", action="store_true")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
    if a.kernels:
        rows = kernels()
        text = "\n".join([START, "## Planning replay speed (bench_plan_replay_speed.py)", "",
                           f"`python benchmarks/bench_plan_replay_speed.py --kernels --write` "
                           f"— {machine()}; CPU time per call, best of 5, the peer in the same "
                           "process:", "", *rows, END])
        print(text)
        if a.write:
            write_section(START, END, text)
        return 0
    res = run(a.repeat)
    print(json.dumps(res, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
