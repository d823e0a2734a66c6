"""The boresight estimated against the demo's estimators, and why it is not the simulated one.

1. The demo's ``compare.json`` (``mavpost demo``: tdcp17, tdcp20 and the smoother against
   ``sample_data/reference.csv``, boresight estimated): each estimate minus the simulated
   0.1 / −0.1 / 0.3° (``truth.json``, read here, never by processing).
2. ``--ideal-imu``: the same flight (same seed, every other random draw identical)
   simulated with the IMU's axis misalignment set to 0, and once more with the scale
   factors also 0; tdcp17 on each (tuned from the sample flight's datasheet figures, as
   on the real one), compared with that flight's reference; and each filter against its
   truth with a boresight estimated (= the filter's constant body-frame attitude error).
   This is what shows that the remaining difference is the MEMS IMU's own axis
   misalignment (its sensing axes against its case), which a filter's attitude follows.

Run from the repository root: ``python benchmarks/bench_boresight.py [--demo-dir D]
[--ideal-imu] [--write]`` (the ideal-IMU part simulates two flights: minutes).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import machine, write_section

from mavpost.demo import run_demo
from mavpost.evaluate.align import AlignConfig, align
from mavpost.evaluate.reference import read_reference
from mavpost.formats.registry import open_log
from mavpost.fusion.config import load_config
from mavpost.fusion.filter import run_filter
from mavpost.geo.rotations import euler_from_quat
from mavpost.log import NAV_SOLUTION, NavSolution
from mavpost.sample_data import sample_data_dir

START, END = "<!-- boresight:start -->", "<!-- boresight:end -->"


def _truth(d: Path) -> NavSolution:
    z = np.load(d / "truth.npz")
    r, p, y = euler_from_quat(z["traj_q_nb"])
    v = z["traj_v_eb_n"]
    return NavSolution(NAV_SOLUTION.make({
        "t_gps_s": z["traj_t_gps_s"], "lat_rad": z["traj_lat_rad"],
        "lon_rad": z["traj_lon_rad"], "h_m": z["traj_h_m"], "vn_mps": v[:, 0],
        "ve_mps": v[:, 1], "vd_mps": v[:, 2], "roll_rad": r, "pitch_rad": p,
        "yaw_rad": y}), "truth", {"point": "body"})


def simulated_boresight() -> list[float]:
    meta = json.loads((sample_data_dir() / "truth.json").read_text())
    return [float(x) for x in meta["config"]["reference"]["boresight_deg"]]


def demo_boresights(demo_dir: Path | None) -> tuple[dict[str, Any], float | None]:
    """Estimated boresight (deg) per estimator from a demo's compare.json (run the demo
    when no folder is given) and the demo's wall time (None when not run here)."""
    wall = None
    if demo_dir is None:
        tmp = Path(tempfile.mkdtemp(prefix="mavpost-demo-"))
        t0 = time.perf_counter()
        run_demo(tmp)
        wall = time.perf_counter() - t0
        demo_dir = tmp
    doc = json.loads((demo_dir / "compare.json").read_text())
    return ({s["name"]: s["boresight"] for s in doc["solutions"] if "boresight" in s}, wall)


def ideal_imu_flight(out: Path, zero: tuple[str, ...]) -> dict[str, Any]:
    """Simulate the sample flight with the IMU figures ``zero`` set to 0, run tdcp17 on it
    with the sample flight's datasheet figures, and estimate the boresight against the
    flight's reference and against its truth."""
    from mavpost.sim.config import load_config as load_sim_config
    from mavpost.sim.flight import simulate_flight

    src = (sample_data_dir() / "config.toml").read_text()
    lines = [(ln.split("=")[0].strip() + " = 0.0") if ln.split("=")[0].strip() in zero
             else ln for ln in src.splitlines()]
    cfg_path = out / "config_ideal.toml"
    cfg_path.write_text("\n".join(lines) + "\n")
    simulate_flight(load_sim_config(cfg_path), 1, out, progress=False)
    specs = open_log([sample_data_dir() / "flight.mcap"]).meta.sensor_specs
    log = open_log([out / "flight.obs", out / "flight.nav", out / "flight.mcap"])
    sol = run_filter(log, load_config("tdcp17", specs, toml_path=None)).solution
    ref = read_reference(out / "reference.csv")
    vs_ref = align(sol, ref, AlignConfig(boresight="estimate")).boresight
    vs_truth = align(sol, _truth(out), AlignConfig(boresight="estimate")).boresight
    return {"zero": list(zero),
            "vs_reference_deg": [float(np.degrees(x)) for x in vs_ref.euler_rad],
            "vs_truth_deg": [float(np.degrees(x)) for x in vs_truth.euler_rad]}


def _row(name: str, est: list[float], sim: list[float]) -> str:
    err = np.subtract(est, sim)
    return (f"| {name} | " + " / ".join(f"{x:.3f}" for x in est) + " | "
            + " / ".join(f"{x:+.3f}" for x in err) + f" | {np.max(np.abs(err)):.3f} |")


def section(sim: list[float], demo: dict[str, Any], wall: float | None,
            ideal: list[dict[str, Any]]) -> str:
    lines = [
        START,
        "## Boresight against the demo's estimators (`benchmarks/bench_boresight.py`)",
        "",
        f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_boresight.py --ideal-imu --write`; the "
        "reference's boresight is estimated with each epoch weighted by the attitude 1σ. "
        f"Simulated boresight: {' / '.join(f'{x:.1f}' for x in sim)}°.",
        "",
        "| estimator | estimated roll / pitch / yaw [°] | minus simulated [°] | largest [°] |",
        "|---|---|---|---|",
    ]
    lines += [_row(n, b["roll_pitch_yaw_deg"], sim) for n, b in demo.items()]
    if wall is not None:
        lines += ["", f"(demo run here: {wall:.0f} s wall)"]
    if ideal:
        lines += [
            "",
            "The same flight simulated with an ideal IMU triad (same seed, every other "
            "random draw identical), tdcp17:",
            "",
            "| IMU figures set to 0 | against the reference [°] | minus simulated [°] | "
            "largest [°] | filter's own constant attitude error (against the truth) [°] |",
            "|---|---|---|---|---|",
        ]
        for r in ideal:
            row = _row(", ".join(r["zero"]), r["vs_reference_deg"], sim)
            lines.append(row + " " + " / ".join(f"{x:+.3f}" for x in r["vs_truth_deg"])
                         + " |")
    lines += [
        "",
        "The estimate is the reference's boresight composed with the estimator's constant "
        "attitude error in the body frame. On the sample flight that error is mostly the "
        "MEMS IMU's axis misalignment (datasheet 0.1° per axis; the sample's accelerometer x "
        "axis leans 0.09° towards z, so the levelled pitch follows the sensing axes, not the "
        "case); the rotation part of a triad's misalignment is not observable from its own "
        "data, and the 17/20-state filters and the smoother do not model the rest. With it "
        "set to 0 the estimate comes within 0.05°.",
        END,
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo-dir", type=Path, default=None,
                    help="a folder `mavpost demo` wrote (default: run the demo)")
    ap.add_argument("--ideal-imu", action="store_true",
                    help="also simulate the flight with an ideal IMU triad (minutes)")
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    args = ap.parse_args()
    demo, wall = demo_boresights(args.demo_dir)
    ideal = []
    if args.ideal_imu:
        for zero in (("gyro_misalignment_deg", "acc_misalignment_deg"),
                     ("gyro_misalignment_deg", "acc_misalignment_deg",
                      "gyro_scale_factor_pct", "acc_scale_factor_pct")):
            with tempfile.TemporaryDirectory() as d:
                ideal.append(ideal_imu_flight(Path(d), zero))
    text = section(simulated_boresight(), demo, wall, ideal)
    print(text)
    if args.write:
        write_section(START, END, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
