"""The boresight estimated against the demo's estimators, and the frame it is relative to.

A comparison sees the reference's attitude against the *solution's* attitude frame.  The
estimators integrate their attitude from the gyros, so that frame is the gyro triad's
sensing frame s (the rotation factor of the polar decomposition of the gyro sensitivity
matrix M_g = C_sb P, :func:`mavpost.sim.imu_model.sensing_frame`), not the IMU case: the
rotation part of a triad's misalignment cannot be observed from the triad's own data.  So
the estimate is the simulated boresight seen from s, ``C_sr = C_sb C_br``, composed with
each estimator's own constant attitude error.

1. The demo's ``compare.json`` (``mavpost demo``: tdcp17, tdcp20 and the smoother against
   ``sample_data/reference.csv``, boresight estimated): each estimate minus the simulated
   0.1 / −0.1 / 0.3° and minus C_sb C_br (from ``truth.json`` imu_constants, read here,
   never by processing).
2. ``--attribution``: each estimator's constant attitude error against the truth (the
   boresight estimated against truth.npz) on the sample flight's own IMU data, and on the
   same data with the accelerometer, the gyro or both triads corrected with the truth's
   M⁻¹ (checking only): what each triad's misalignment puts into the attitude, with every
   other error and noise sample unchanged.  Also checks that the estimate against the
   reference equals that error composed with the simulated boresight.

Run from the repository root: ``python benchmarks/bench_boresight.py [--demo-dir D]
[--attribution [--attribution-json F]] [--write]`` (the attribution runs each estimator
four times: minutes).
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

from mavpost.demo import ESTIMATORS, load_sample_flight, run_demo
from mavpost.evaluate.align import AlignConfig, align
from mavpost.geo.rotations import C_from_euler, euler_from_C, euler_from_quat
from mavpost.log import NAV_SOLUTION, NavSolution
from mavpost.sample_data import sample_data_dir
from mavpost.sim.imu_model import sensing_frame

START, END = "<!-- boresight:start -->", "<!-- boresight:end -->"
NAMES = ("tdcp17", "tdcp20", "smoother")
VARIANTS = ("as logged", "accelerometers corrected", "gyros corrected", "both corrected")


def truth_solution(d: Path) -> NavSolution:
    """The simulation's truth trajectory (truth.npz of folder ``d``) as a solution."""
    z = np.load(d / "truth.npz")
    r, p, y = euler_from_quat(z["traj_q_nb"])
    v = z["traj_v_eb_n"]
    return NavSolution(NAV_SOLUTION.make({
        "t_gps_s": z["traj_t_gps_s"], "lat_rad": z["traj_lat_rad"],
        "lon_rad": z["traj_lon_rad"], "h_m": z["traj_h_m"], "vn_mps": v[:, 0],
        "ve_mps": v[:, 1], "vd_mps": v[:, 2], "roll_rad": r, "pitch_rad": p,
        "yaw_rad": y}), "truth", {"point": "body"})


def truth_frames() -> dict[str, Any]:
    """From the sample flight's truth.json: the simulated boresight C_br, the gyro and
    accelerometer sensitivity matrices and sensing frames, and the boresight seen from
    the gyro sensing frame (degrees)."""
    meta = json.loads((sample_data_dir() / "truth.json").read_text())
    ic = meta["imu_constants"]
    bs = [float(x) for x in meta["config"]["reference"]["boresight_deg"]]
    C_br = np.asarray(C_from_euler(*np.radians(bs)))
    M_g, M_a = np.asarray(ic["gyro_M"]), np.asarray(ic["acc_M"])
    C_sb_g, C_sb_a = sensing_frame(M_g), sensing_frame(M_a)

    def deg(C: np.ndarray) -> list[float]:
        return [float(np.degrees(x)) for x in euler_from_C(C)]

    return {"simulated": bs, "M_g": M_g, "M_a": M_a,
            "gyro_frame_deg": deg(C_sb_g), "acc_frame_deg": deg(C_sb_a),
            "seen_from_gyro_frame": deg(C_sb_g @ C_br),
            "acc_x_lean_to_z_deg": float(np.degrees(M_a[0, 2]))}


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


def attribution(frames: dict[str, Any], names: tuple[str, ...]) -> dict[str, Any]:
    """Each estimator's constant attitude error against the truth (deg), per IMU variant
    (:data:`VARIANTS`), and the largest difference between its estimate against the
    reference and that error composed with the simulated boresight (as logged)."""
    from mavpost.evaluate.reference import read_reference

    d = sample_data_dir()
    truth, ref = truth_solution(d), read_reference(d / "reference.csv")
    C_br = np.asarray(C_from_euler(*np.radians(frames["simulated"])))
    log0 = load_sample_flight()
    gyro = [f"gyro_{a}_rps" for a in "xyz"]
    acc = [f"acc_{a}_mps2" for a in "xyz"]
    inv_g, inv_a = np.linalg.inv(frames["M_g"]), np.linalg.inv(frames["M_a"])
    out: dict[str, Any] = {"error_deg": {}, "seconds": {}, "composition_deg": {}}
    for var in VARIANTS:
        imu = log0.imu.copy()
        if var in ("accelerometers corrected", "both corrected"):
            imu[acc] = imu[acc].to_numpy() @ inv_a.T
        if var in ("gyros corrected", "both corrected"):
            imu[gyro] = imu[gyro].to_numpy() @ inv_g.T
        log = log0.replace(imu=imu)
        done: dict[str, Any] = {}
        for est in ESTIMATORS:
            if est.name not in names:
                continue
            t0 = time.perf_counter()
            run = est.run(log, done)
            done[est.name] = run
            out["seconds"][f"{var}/{est.name}"] = time.perf_counter() - t0
            vs_truth = align(run.solution, truth, AlignConfig(boresight="estimate")).boresight
            out["error_deg"][f"{var}/{est.name}"] = [float(np.degrees(x))
                                                     for x in vs_truth.euler_rad]
            if var == "as logged":
                vs_ref = align(run.solution, ref, AlignConfig(boresight="estimate")).boresight
                comp = np.degrees(euler_from_C(vs_truth.C_br @ C_br))
                out["composition_deg"][est.name] = float(np.max(np.abs(
                    np.degrees(vs_ref.euler_rad) - comp)))
            print(var, est.name, np.round(out["error_deg"][f"{var}/{est.name}"], 4),
                  flush=True)
    return out


def _fmt(v: Any) -> str:
    return " / ".join(f"{x:+.3f}" for x in v)


def calibrated_acc(frames: dict[str, Any], attr: dict[str, Any], name: str) -> list[float]:
    """With the accelerometers corrected: the estimator's constant attitude error against
    the truth minus the gyro sensing frame (deg) — what it would recover against
    C_sb C_br with a calibrated accelerometer triad."""
    C_x = np.asarray(C_from_euler(*np.radians(attr["error_deg"][
        f"accelerometers corrected/{name}"])))
    C_s = np.asarray(C_from_euler(*np.radians(frames["gyro_frame_deg"])))
    C_br = np.asarray(C_from_euler(*np.radians(frames["simulated"])))
    return list(np.degrees(euler_from_C(C_x @ C_br)) - np.degrees(euler_from_C(C_s @ C_br)))


def _span(v: list[float]) -> str:
    lo, hi = min(v), max(v)
    return f"{lo:+.3f}" if abs(hi - lo) < 5e-4 else f"{lo:+.3f} to {hi:+.3f}"


def reading(frames: dict[str, Any], demo: dict[str, Any], attr: dict[str, Any] | None) -> str:
    """What the numbers say, with the numbers in it."""
    seen = frames["seen_from_gyro_frame"]
    off = {n: np.abs(np.subtract(b["roll_pitch_yaw_deg"], seen)) for n, b in demo.items()}
    ok = {ax: [n for n, d in off.items() if d[k] < 0.05]
          for k, ax in enumerate(("roll", "pitch", "yaw"))}
    text = ("Reading: the estimators integrate their attitude from the gyros, so it follows "
            "the gyro triad's sensing frame, not the case; the rotation part of a triad's "
            "misalignment is not observable from its own data, so C_sb C_br is what any "
            "comparison can recover.  Against it the estimates are within 0.05° in roll for "
            f"{', '.join(ok['roll']) or 'none'}, in pitch for {', '.join(ok['pitch']) or 'none'}"
            f", in yaw for {', '.join(ok['yaw']) or 'none'}.")
    if attr is None:
        return text
    err = attr["error_deg"]
    names = [n for n in NAMES if f"as logged/{n}" in err]

    def put_in(var: str, k: int) -> list[float]:
        return [err[f"as logged/{n}"][k] - err[f"{var}/{n}"][k] for n in names]

    ideal_yaw = {n: err[f"both corrected/{n}"][2] for n in names}
    return text + (
        "  Correcting the gyros moves roll by "
        f"{_span(put_in('gyros corrected', 0))}° (the gyro frame's roll against the case: "
        f"{frames['gyro_frame_deg'][0]:.3f}°); correcting the accelerometers moves it by "
        f"{_span(put_in('accelerometers corrected', 0))}°.  What is left is each "
        "estimator's own constant error: (a) in pitch, a share of the accelerometer x "
        f"axis's lean towards z ({frames['acc_x_lean_to_z_deg']:.3f}°; correcting the "
        f"accelerometers moves pitch by {_span(put_in('accelerometers corrected', 1))}°), "
        "which the filters and the smoother do not model: with the vertical specific force "
        "near 1 g it looks like a pitch tilt plus an x bias, and each estimator splits it "
        "its own way; (b) in yaw, with both triads corrected: "
        + ", ".join(f"{n} {v:+.3f}°" for n, v in ideal_yaw.items())
        + " (tdcp17 has no gyro drift states for the warm-up drift; tdcp20 has them).  "
        "With the accelerometers corrected (a calibrated triad) the estimates against "
        "C_sb C_br are within 0.05° on every axis for "
        + (", ".join(n for n in names
                     if np.max(np.abs(calibrated_acc(frames, attr, n))) < 0.05) or "none")
        + ": recovering the boresight to < 0.05° in pitch from an uncalibrated MEMS IMU "
        "needs estimators with accelerometer misalignment states.")


def section(frames: dict[str, Any], demo: dict[str, Any], wall: float | None,
            attr: dict[str, Any] | None) -> str:
    sim, seen = frames["simulated"], frames["seen_from_gyro_frame"]
    lines = [
        START,
        "## Boresight against the demo's estimators (`benchmarks/bench_boresight.py`)",
        "",
        f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_boresight.py --attribution --write` (here with "
        "`--demo-dir` of a `mavpost demo` run of this branch); the reference's boresight is "
        "estimated with each epoch weighted by the attitude 1σ.",
        "",
        f"Simulated boresight C_br: {' / '.join(f'{x:.3f}' for x in sim)}°.  The sample "
        "IMU's gyro sensing frame against its case (rotation factor of M_g, from truth.json "
        f"imu_constants): {_fmt(frames['gyro_frame_deg'])}°; its accelerometer sensing "
        f"frame: {_fmt(frames['acc_frame_deg'])}°; the accelerometer x axis leans "
        f"{frames['acc_x_lean_to_z_deg']:+.3f}° towards z (M_a[x, z]).  The boresight seen "
        f"from the gyro sensing frame, C_sb C_br: {' / '.join(f'{x:.3f}' for x in seen)}°.",
        "",
        "| estimator | estimated roll / pitch / yaw [°] | minus simulated [°] | "
        "minus C_sb C_br (gyro frame) [°] | largest [°] |",
        "|---|---|---|---|---|",
    ]
    for n, b in demo.items():
        est = b["roll_pitch_yaw_deg"]
        d = np.subtract(est, seen)
        lines.append(f"| {n} | {' / '.join(f'{x:.3f}' for x in est)} | "
                     f"{_fmt(np.subtract(est, sim))} | {_fmt(d)} | {np.max(np.abs(d)):.3f} |")
    if wall is not None:
        lines += ["", f"(demo run here: {wall:.0f} s wall)"]
    if attr is not None:
        names = [n for n in NAMES if f"as logged/{n}" in attr["error_deg"]]
        lines += [
            "",
            "Each estimator's constant attitude error against the truth (roll / pitch / "
            "yaw [°], the boresight estimated against truth.npz) on the sample flight's own "
            "IMU data, and on the same samples with a triad corrected by the truth's M⁻¹ "
            "(every other error and noise sample unchanged):",
            "",
            "| IMU data | " + " | ".join(names) + " |",
            "|---|" + "---|" * len(names),
        ]
        for var in VARIANTS:
            lines.append(f"| {var} | " + " | ".join(_fmt(attr["error_deg"][f"{var}/{n}"])
                                                   for n in names) + " |")
        err = attr["error_deg"]

        def share(n: str, var: str) -> list[float]:
            return list(np.subtract(err[f"as logged/{n}"], err[f"{var}/{n}"]))

        lines += [
            "| what the gyros' misalignment puts in (as logged − gyros corrected) | "
            + " | ".join(_fmt(share(n, "gyros corrected")) for n in names) + " |",
            "| what the accelerometers' misalignment puts in (as logged − accelerometers "
            "corrected) | " + " | ".join(_fmt(share(n, "accelerometers corrected"))
                                        for n in names) + " |",
            "| accelerometers corrected, minus the gyro sensing frame | "
            + " | ".join(_fmt(calibrated_acc(frames, attr, n)) for n in names) + " |",
            "",
            "Estimate against the reference minus (error against the truth composed with "
            "the simulated boresight), largest axis: "
            + ", ".join(f"{n} {attr['composition_deg'][n]:.4f}°" for n in names)
            + " — the comparison recovers exactly the boresight composed with the "
            "solution's own constant attitude error.  Seconds per run: "
            + ", ".join(f"{k} {v:.0f}" for k, v in attr["seconds"].items()) + ".",
        ]
    lines += ["", reading(frames, demo, attr)]
    lines += [
        END,
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo-dir", type=Path, default=None,
                    help="a folder `mavpost demo` wrote (default: run the demo)")
    ap.add_argument("--attribution", action="store_true",
                    help="also run the estimators on the IMU data with each triad "
                    "corrected by the truth (minutes)")
    ap.add_argument("--estimators", default=",".join(NAMES),
                    help="estimators of the attribution (comma-separated)")
    ap.add_argument("--attribution-json", type=Path, default=None,
                    help="keep the attribution's numbers in this JSON file: read when it "
                    "exists (no runs), else written")
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    args = ap.parse_args()
    frames = truth_frames()
    demo, wall = demo_boresights(args.demo_dir)
    attr = None
    cache = args.attribution_json
    if cache is not None and cache.is_file():
        attr = json.loads(cache.read_text())
    elif args.attribution:
        attr = attribution(frames, tuple(args.estimators.split(",")))
        if cache is not None:
            cache.write_text(json.dumps(attr, indent=1))
    text = section(frames, demo, wall, attr)
    print(text)
    if args.write:
        write_section(START, END, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
