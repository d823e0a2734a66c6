"""``--filter loose`` on the real autopilot and robot logs of the shared data, against
each log's onboard estimator (PX4 EKF2, ArduPilot EKF, the ROS IMU's own orientation).

Attitude differences solution − onboard estimator at the solution's samples (the
onboard attitude interpolated), with the filter profile ``examples/mems_icm20948.toml``
(the logs carry no IMU datasheet figures).  Roll and pitch: mean and 1σ; yaw: 1σ and
RMS where the loose filter has found a heading, the filter's median yaw 1σ and the share of
samples whose yaw difference exceeds 3× that sample's 1σ (the onboard yaw is not a truth,
but a difference of tens of degrees against a σ of a few is the filter's overconfidence).

Usage (from the repository root; the shared data folder must exist)::

    python benchmarks/bench_loose_logs.py [--write]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, write_section  # noqa: E402
from mavpost.formats.registry import open_log  # noqa: E402
from mavpost.fusion.config import load_config  # noqa: E402
from mavpost.fusion.loose import run_loose  # noqa: E402
from mavpost.geo.rotations import angle_wrap  # noqa: E402

DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
PROFILE = ROOT / "examples" / "mems_icm20948.toml"
LOGS = ("px4_ulog_pyulog/sample_log_small.ulg",
        "px4_ulog_pyulog/sample_logging_tagged_and_default_params.ulg",
        "ardupilot_erle_flights/arducopter_218.BIN",
        "ardupilot_erle_flights/arduplane_05_12_2014_E.BIN",
        "ros1_husky_robot_localization/test1.bag")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    cfg = load_config("loose", None, PROFILE)
    lines = [
        "<!-- loose-logs:start -->",
        "## Loosely-coupled filter on real logs vs the onboard estimator "
        "(`benchmarks/bench_loose_logs.py`)",
        "",
        f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_loose_logs.py --write`; profile "
        "`examples/mems_icm20948.toml`; aiding: the receiver solution in each log.  "
        "Differences solution − onboard estimator (PX4 EKF2 `vehicle_attitude`, ArduPilot "
        "EKF `ATT`, the ROS IMU's orientation), degrees, over the whole solution; yaw where "
        "the heading was found.  Run time under the shared load of the day.",
        "",
        "| log | s | alignment | heading from s | roll mean / 1σ | pitch mean / 1σ | "
        "yaw 1σ / RMS | filter yaw σ median | yaw > 3σ | run s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for rel in LOGS:
        log = open_log([DATA / rel])
        tic = time.perf_counter()
        res = run_loose(log, cfg)
        sec = time.perf_counter() - tic
        tab = res.solution.table
        assert log.reference is not None
        ref = log.reference.table
        t = tab["t_gps_s"].to_numpy()
        d = {}
        for ax in ("roll_rad", "pitch_rad", "yaw_rad"):
            r = np.interp(t, ref["t_gps_s"].to_numpy(), np.unwrap(ref[ax].to_numpy()))
            d[ax] = np.degrees(angle_wrap(tab[ax].to_numpy() - r))
        th = res.config["t_heading_valid_gps_s"] - t[0]
        yaw = d["yaw_rad"][np.isfinite(d["yaw_rad"])]
        ys = (f"{np.std(yaw):.1f} / {np.sqrt(np.mean(yaw ** 2)):.1f}" if yaw.size else "—")
        ysig = np.degrees(tab["yaw_sigma_rad"].to_numpy())
        okc = np.isfinite(d["yaw_rad"]) & np.isfinite(ysig)
        yc = (f"{np.median(ysig[okc]):.1f} | "
              f"{100 * np.mean(np.abs(d['yaw_rad'][okc]) > 3 * ysig[okc]):.0f} %"
              if okc.any() else "— | —")
        row = (f"| {Path(rel).name} | {t[-1] - t[0]:.0f} | {res.config['alignment']} | "
               f"{th:.0f} | {np.mean(d['roll_rad']):.2f} / {np.std(d['roll_rad']):.2f} | "
               f"{np.mean(d['pitch_rad']):.2f} / {np.std(d['pitch_rad']):.2f} | {ys} | {yc} | "
               f"{sec:.1f} |").replace("| nan |", "| — |")
        print(row, flush=True)
        lines.append(row)
    lines.append("<!-- loose-logs:end -->")
    if args.write:
        write_section("<!-- loose-logs:start -->", "<!-- loose-logs:end -->", "\n".join(lines))


if __name__ == "__main__":
    main()
