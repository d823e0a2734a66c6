"""The walk data set (gnss_imu_walk_0827): horizontal errors against its RTK-fixed epochs.

The handheld walk's raw UBX and IMU CSV are processed by mavpost's estimators — the
tightly-coupled filter (tdcp20), the loosely-coupled filter aided by mavpost's own SPP
(the receiver's NAV-PVT is the RTK solution the reference comes from, so aiding with it
would compare it with itself), the GNSS-only filter when built (IMU withheld) and
epoch-wise SPP — and compared with the receiver's real-time RTK solution
(``gnss_1730_sf.pos``) at its fixed (Q=1) epochs: horizontal position and velocity
error, RMS and 95th percentile, and how many of those epochs have a solution.

Usage (from the repository root; the shared data folder must exist)::

    python benchmarks/bench_walk.py [--write] [--estimators spp,spp_gec,loose,tdcp20,gnss]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, write_section  # noqa: E402
from mavpost.formats.imu_csv import load_mapping  # noqa: E402
from mavpost.formats.registry import open_log  # noqa: E402
from mavpost.geo.frames import C_ne, ecef_from_lla  # noqa: E402

DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
WALK = DATA / "gnss_imu_walk_0827"
PROFILE = ROOT / "examples" / "mems_icm20948.toml"
MAPPING = ROOT / "examples" / "walk_0827_imu.toml"


def errors_vs_rtk(sol: pd.DataFrame, fixed: pd.DataFrame) -> dict[str, float]:
    """Horizontal errors of a solution at the RTK-fixed epochs (solution row within
    20 ms of the epoch; an epoch without a position there counts as missing)."""
    t = sol["t_gps_s"].to_numpy()
    tr = fixed["t_gps_s"].to_numpy()
    j = np.clip(np.searchsorted(t, tr), 1, t.size - 1)
    j = np.where(np.abs(t[j - 1] - tr) < np.abs(t[j] - tr), j - 1, j)
    near = np.abs(t[j] - tr) < 0.02
    r_s = np.asarray(ecef_from_lla(sol["lat_rad"].to_numpy()[j], sol["lon_rad"].to_numpy()[j],
                                   sol["h_m"].to_numpy()[j])).reshape(-1, 3)
    r_r = np.asarray(ecef_from_lla(fixed["lat_rad"].to_numpy(), fixed["lon_rad"].to_numpy(),
                                   fixed["h_m"].to_numpy())).reshape(-1, 3)
    C = C_ne(float(fixed["lat_rad"].iloc[0]), float(fixed["lon_rad"].iloc[0]))
    d = (r_s - r_r) @ C.T
    dv = (sol[["vn_mps", "ve_mps"]].to_numpy()[j]
          - fixed[["vn_mps", "ve_mps"]].to_numpy())
    hp = np.where(near, np.hypot(d[:, 0], d[:, 1]), np.nan)
    hv = np.where(near, np.hypot(dv[:, 0], dv[:, 1]), np.nan)
    ok_p, ok_v = np.isfinite(hp), np.isfinite(hv)
    return {"epochs": float(tr.size), "with_pos": float(ok_p.sum()),
            "with_vel": float(ok_v.sum()),
            "pos_rms": float(np.sqrt(np.mean(hp[ok_p] ** 2))) if ok_p.any() else np.nan,
            "pos_p95": float(np.percentile(hp[ok_p], 95)) if ok_p.any() else np.nan,
            "pos_max": float(np.max(hp[ok_p])) if ok_p.any() else np.nan,
            "vel_rms": float(np.sqrt(np.mean(hv[ok_v] ** 2))) if ok_v.any() else np.nan,
            "vel_p95": float(np.percentile(hv[ok_v], 95)) if ok_v.any() else np.nan}


def run(name: str, log: Any, gnss_log: Any) -> tuple[pd.DataFrame, float]:
    """(solution table, seconds) of one estimator."""
    from mavpost.fusion.config import load_config

    t0 = time.perf_counter()
    if name in ("spp", "spp_gec"):
        from mavpost.gnss.config import GnssModelConfig, parse_systems
        from mavpost.gnss.pipeline import GnssConfig, gnss_solution
        from mavpost.gnss.spp import SppConfig

        model = GnssModelConfig(systems=parse_systems("G" if name == "spp" else "GEC"))
        tab = gnss_solution(gnss_log, GnssConfig(spp=SppConfig(model=model))).table
    elif name == "loose":
        from mavpost.fusion.loose import run_loose

        tab = run_loose(log, load_config("loose", None, PROFILE), aiding="spp").solution.table
    elif name == "gnss":
        from mavpost.fusion.gnss_only import run_gnss_filter

        tab = run_gnss_filter(gnss_log, load_config("gnss", None, PROFILE)).solution.table
    else:
        from mavpost.fusion.filter import run_filter

        tab = run_filter(log, load_config(name, None, PROFILE)).solution.table
    return tab, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--estimators", default="spp,spp_gec,loose,tdcp20")
    args = ap.parse_args()
    options = {"imu_csv": {"mapping": load_mapping(MAPPING)}}
    log = open_log([WALK / "gnss_1730.ubx", WALK / "imu_1730.csv"], options)
    gnss_log = log.replace(imu=None, receiver_pvt=None)  # the IMU (and NAV-PVT) withheld
    ref = open_log([WALK / "gnss_1730_sf.pos"]).reference
    assert ref is not None
    fixed = ref.table[ref.table["rtklib_q"] == 1].reset_index(drop=True)
    rows = []
    for name in args.estimators.split(","):
        tab, sec = run(name, log, gnss_log)
        e = errors_vs_rtk(tab, fixed)
        rows.append((name, e, sec))
        print(f"{name:8s} epochs {e['with_pos']:.0f}/{e['epochs']:.0f}  hpos RMS "
              f"{e['pos_rms']:.2f} m  95% {e['pos_p95']:.2f}  max {e['pos_max']:.2f}  hvel RMS "
              f"{e['vel_rms']:.3f} m/s  95% {e['vel_p95']:.3f}  ({sec:.1f} s)", flush=True)
    label = {"spp": "SPP, GPS (epoch-wise)", "spp_gec": "SPP, GPS+Galileo+BeiDou",
             "loose": "loose (SPP-aided, IMU)", "tdcp20": "tdcp20 (tightly coupled, IMU)",
             "gnss": "gnss filter (no IMU)"}
    lines = [
        "<!-- walk:start -->",
        "## Walk data set against its RTK-fixed epochs (`benchmarks/bench_walk.py`)",
        "",
        f"Machine: {machine()}.  ",
        f"Command: `python benchmarks/bench_walk.py --write --estimators {args.estimators}`. "
        "Data: gnss_imu_walk_0827 (raw UBX + IMU CSV, IMU mapping "
        "`examples/walk_0827_imu.toml`, filter profile `examples/mems_icm20948.toml`); "
        f"reference: the receiver's real-time RTK `.pos`, its {len(fixed)} fixed (Q=1) epochs.  "
        "Horizontal errors; an epoch counts when the solution has a row within 20 ms.  "
        "Run times under the shared load of the day.",
        "",
        "| estimator | epochs with a position | pos RMS m | pos 95 % m | pos max m | "
        "vel RMS m/s | vel 95 % m/s | run s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, e, sec in rows:
        lines.append(f"| {label.get(name, name)} | {e['with_pos']:.0f} / {e['epochs']:.0f} | "
                     f"{e['pos_rms']:.2f} | {e['pos_p95']:.2f} | {e['pos_max']:.2f} | "
                     f"{e['vel_rms']:.3f} | {e['vel_p95']:.3f} | {sec:.0f} |")
    lines.append("<!-- walk:end -->")
    if args.write:
        write_section("<!-- walk:start -->", "<!-- walk:end -->", "\n".join(lines))


if __name__ == "__main__":
    main()
