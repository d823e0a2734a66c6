"""The gtsam smoother through a GNSS outage: 40–220 s of the sample flight, GNSS withheld
for 30 s from 140 s (the first large turns), GNSS-only seed; attitude error against the
truth inside the outage and over the window.

    python benchmarks/bench_smoother_robust.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import machine
from mavpost.formats.registry import open_log
from mavpost.fusion.smoother import SmootherConfig, run_smoother
from mavpost.geo.rotations import C_from_euler, C_from_quat, attitude_error

SAMPLE = Path(__file__).resolve().parent.parent / "sample_data"


def main() -> None:
    log = open_log([SAMPLE / "flight.mcap", SAMPLE / "flight.obs", SAMPLE / "flight.nav"])
    t0 = float(log.imu["t_gps_s"].iloc[0])
    cpu = time.process_time()
    res = run_smoother(log, SmootherConfig(seed="gnss"), t_start_gps_s=t0 + 40.0,
                       t_end_gps_s=t0 + 220.0, outages=[(140.0, 30.0)])
    cpu = time.process_time() - cpu
    tab = res.solution.table
    t = tab["t_gps_s"].to_numpy()
    truth = np.load(SAMPLE / "truth.npz")
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, len(tt) - 1)
    ok = np.abs(tt[k] - t) < 1e-3
    C = C_from_euler(tab.roll_rad.to_numpy(), tab.pitch_rad.to_numpy(), tab.yaw_rad.to_numpy())
    d = np.degrees(attitude_error(C[ok], C_from_quat(truth["traj_q_nb"][k[ok]])))
    inside = (t[ok] >= t0 + 140.0) & (t[ok] < t0 + 170.0)
    print(json.dumps({
        "machine": machine(), "cpu_s": round(cpu, 1), "max_epoch_gap_s": float(np.diff(t).max()),
        "epochs_in_outage": int(((t >= t0 + 140.0) & (t < t0 + 170.0)).sum()),
        "att_rms_deg_window": np.sqrt((d**2).mean(0)).round(3).tolist(),
        "att_rms_deg_outage": np.sqrt((d[inside]**2).mean(0)).round(3).tolist(),
        "att_max_deg_outage": np.abs(d[inside]).max(0).round(3).tolist(),
    }, indent=1))


if __name__ == "__main__":
    main()
