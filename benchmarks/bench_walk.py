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


def reference_mean_velocity(ref: pd.DataFrame) -> np.ndarray:
    """(K, 3) NED mean velocity of the RTK track over [t_{k−1}, t_{k+1}] from its own
    positions (central difference; NaN at the ends and across gaps).  The track's velocity
    columns are the receiver's filtered velocity, 0.15 s behind its positions on this walk:
    a walker's step accelerations (2–3 m/s²) make that 0.15 m/s RMS by itself."""
    t = ref["t_gps_s"].to_numpy()
    r = np.asarray(ecef_from_lla(ref["lat_rad"].to_numpy(), ref["lon_rad"].to_numpy(),
                                 ref["h_m"].to_numpy())).reshape(-1, 3)
    C = C_ne(float(ref["lat_rad"].iloc[0]), float(ref["lon_rad"].iloc[0]))
    p = (r - r[0]) @ C.T
    v = np.full_like(p, np.nan)
    dt = t[2:] - t[:-2]
    ok = dt < 0.6
    v[1:-1][ok] = (p[2:] - p[:-2])[ok] / dt[ok, None]
    return v


def window_mean_velocity(sol: pd.DataFrame, t_mid: np.ndarray, half_s: float,
                         already_mean: bool) -> np.ndarray:
    """(K, 2) horizontal mean velocity of a solution over [t − half, t + half]: the
    trapezoid mean of its rows inside (IMU-rate filters), or its row at t when its
    velocity is already that mean (``already_mean``: mavpost's SPP, whose carrier-phase
    epoch velocity is the central difference over the two adjacent intervals)."""
    t = sol["t_gps_s"].to_numpy()
    v = sol[["vn_mps", "ve_mps"]].to_numpy()
    out = np.full((t_mid.size, 2), np.nan)
    for k, tm in enumerate(t_mid):
        if already_mean:
            j = int(np.argmin(np.abs(t - tm)))
            if abs(t[j] - tm) < 0.02:
                out[k] = v[j]
            continue
        sel = (t >= tm - half_s - 0.01) & (t <= tm + half_s + 0.01)
        if sel.sum() >= 3 and np.all(np.isfinite(v[sel])) \
                and t[sel][-1] - t[sel][0] > 1.5 * half_s:
            out[k] = np.trapezoid(v[sel], t[sel], axis=0) / (t[sel][-1] - t[sel][0])
    return out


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
    v_ref_mean = reference_mean_velocity(ref.table)[ref.table["rtklib_q"].to_numpy() == 1]
    v_cols = fixed[["vn_mps", "ve_mps"]].to_numpy()
    d_floor = np.hypot(*(v_cols - v_ref_mean[:, :2]).T)
    floor = float(np.sqrt(np.nanmean(d_floor ** 2)))
    tt = ref.table["t_gps_s"].to_numpy()
    vm_all = reference_mean_velocity(ref.table)
    lags = np.arange(-0.4, 0.41, 0.05)
    vn, ve = ref.table["vn_mps"].to_numpy(), ref.table["ve_mps"].to_numpy()
    mis = [np.nanmean((np.interp(tt + lg, tt, vn) - vm_all[:, 0]) ** 2
                      + (np.interp(tt + lg, tt, ve) - vm_all[:, 1]) ** 2) for lg in lags]
    lag = float(lags[int(np.argmin(mis))])
    print(f"reference velocity columns vs its own position differences: {floor:.3f} m/s RMS; "
          f"best match {lag:+.2f} s later", flush=True)
    rows = []
    for name in args.estimators.split(","):
        tab, sec = run(name, log, gnss_log)
        e = errors_vs_rtk(tab, fixed)
        vm = window_mean_velocity(tab, fixed["t_gps_s"].to_numpy(), 0.25, name.startswith("spp"))
        dvm = np.hypot(*(vm - v_ref_mean[:, :2]).T)
        okm = np.isfinite(dvm)
        e["vmean_rms"] = float(np.sqrt(np.mean(dvm[okm] ** 2))) if okm.any() else np.nan
        e["vmean_n"] = float(okm.sum())
        rows.append((name, e, sec))
        print(f"{name:8s} epochs {e['with_pos']:.0f}/{e['epochs']:.0f}  hpos RMS "
              f"{e['pos_rms']:.2f} m  95% {e['pos_p95']:.2f}  max {e['pos_max']:.2f}  hvel RMS "
              f"{e['vel_rms']:.3f} m/s  95% {e['vel_p95']:.3f}  mean-velocity RMS "
              f"{e['vmean_rms']:.3f} ({e['vmean_n']:.0f})  ({sec:.1f} s)", flush=True)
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
        "*vel* is against the `.pos` velocity columns, the receiver's own filtered velocity: "
        f"against the mean velocity of its own positions they differ by {floor:.3f} m/s RMS "
        f"at these epochs (best agreement with the columns {lag:+.2f} s later: they lag), "
        "so no estimator can score below about that.  *mean vel* compares like with like: "
        "the solution's mean velocity over ±0.25 s (the trapezoid of its rows; SPP's "
        "carrier-phase epoch velocity is already that mean) against the RTK positions' "
        "central difference over the same window.  "
        "Run times under the shared load of the day.",
        "",
        "| estimator | epochs with a position | pos RMS m | pos 95 % m | pos max m | "
        "vel RMS m/s | vel 95 % m/s | mean vel RMS m/s (epochs) | run s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e, sec in rows:
        lines.append(f"| {label.get(name, name)} | {e['with_pos']:.0f} / {e['epochs']:.0f} | "
                     f"{e['pos_rms']:.2f} | {e['pos_p95']:.2f} | {e['pos_max']:.2f} | "
                     f"{e['vel_rms']:.3f} | {e['vel_p95']:.3f} | "
                     f"{e['vmean_rms']:.3f} ({e['vmean_n']:.0f}) | {sec:.0f} |")
    lines.append("<!-- walk:end -->")
    if args.write:
        write_section("<!-- walk:start -->", "<!-- walk:end -->", "\n".join(lines))


if __name__ == "__main__":
    main()
