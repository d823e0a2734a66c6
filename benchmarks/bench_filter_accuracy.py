"""Accuracy of the forward GNSS/INS filter variants on the bundled sample flight.

Runs tdcp20, tdcp17, doppler20 and doppler17, and tdcp20/tdcp17 with the RTS smoother
(``+rts``), on the sample flight and compares each
solution with the truth file (truth is read here only, never by the filter), from
100 s (after take-off) to the end: attitude error 1σ (standard deviation) and RMS per
axis, the share of |roll error| < 0.5°, velocity and position RMS per NED axis, and the
filter's run time.  ``--write`` puts the table into benchmarks/RESULTS.md.

    python benchmarks/bench_filter_accuracy.py [--write] [--variants tdcp20,tdcp17]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks._common import machine, write_section
from mavpost.formats.registry import open_log
from mavpost.fusion.config import load_config
from mavpost.fusion.filter import run_filter
from mavpost.fusion.rts import rts_smooth
from mavpost.sample_data import sample_data_dir
from tests.flights import truth_errors


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--variants",
                    default="tdcp20,tdcp17,doppler20,doppler17,tdcp20+rts,tdcp17+rts")
    args = ap.parse_args()
    d = sample_data_dir()
    t = time.perf_counter()
    log = open_log([d / "flight.mcap", d / "flight.obs", d / "flight.nav"])
    t_read = time.perf_counter() - t
    z = dict(np.load(d / "truth.npz"))
    lines = ["| variant | roll 1σ / RMS ° | pitch 1σ / RMS ° | yaw 1σ / RMS ° "
             "| share of roll error < 0.5° | vel RMS N / E / D m/s | pos RMS N / E / D m "
             "| filter s |",
             "|---|---|---|---|---|---|---|---|"]
    for v in args.variants.split(","):
        t = time.perf_counter()
        base, _, smoother = v.partition("+")
        res = run_filter(log, load_config(base, log.meta.sensor_specs),
                         store_rts=smoother == "rts")
        if smoother == "rts":
            res = rts_smooth(res)
        dt = time.perf_counter() - t
        e = truth_errors(res.solution.table, z, 100.0)
        a = e["att_deg"]
        sd, rms = np.nanstd(a, axis=0), np.sqrt(np.nanmean(a ** 2, axis=0))
        vr = np.sqrt(np.mean(e["vel"] ** 2, axis=0))
        pr = np.sqrt(np.mean(e["pos"] ** 2, axis=0))
        share = float(np.mean(np.abs(a[:, 0]) < 0.5))
        lines.append(f"| {v} | {sd[0]:.2f} / {rms[0]:.2f} | {sd[1]:.2f} / {rms[1]:.2f} | "
                     f"{sd[2]:.2f} / {rms[2]:.2f} | {100 * share:.0f} % | "
                     f"{vr[0]:.3f} / {vr[1]:.3f} / {vr[2]:.3f} | "
                     f"{pr[0]:.2f} / {pr[1]:.2f} / {pr[2]:.2f} | {dt:.1f} |")
        print(lines[-1], flush=True)
    text = "\n".join([
        "<!-- fusion-filter:start -->",
        "## Forward GNSS/INS filter on the sample flight (`benchmarks/bench_filter_accuracy.py`)",
        "", f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_filter_accuracy.py --write` (from the repository "
        f"root).  Reading the log: {t_read:.1f} s.  Errors against `sample_data/truth.npz` "
        "(10 Hz truth) from 100 s after the log start to the end (the load average of the run "
        "is on the machine line).", "", *lines, "<!-- fusion-filter:end -->"])
    print(text)
    if args.write:
        write_section("<!-- fusion-filter:start -->", "<!-- fusion-filter:end -->", text)


if __name__ == "__main__":
    main()
