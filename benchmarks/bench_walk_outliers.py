"""GNSS-only filter against epoch-wise SPP on the sample flight with 50 m outliers.

The bundled sample flight's first ``--minutes`` (IMU withheld), with +50 m added to the
pseudoranges of a random third of the satellites of every epoch (seeded), processed by
epoch-wise SPP (with its fault detection and exclusion) and by the GNSS-only filter
(``--filter gnss``).  Horizontal position and velocity errors against the flight's
truth at the epochs on its 10 Hz grid; an epoch without a position counts as missing.
The companion of ``benchmarks/bench_walk.py`` (real walk, no outliers added).

Usage (from the repository root)::

    python benchmarks/bench_walk_outliers.py [--write] [--minutes 3] [--seed 7]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, write_section  # noqa: E402
from mavpost.formats.registry import open_log  # noqa: E402
from mavpost.fusion.config import load_config  # noqa: E402
from mavpost.fusion.gnss_input import model_config  # noqa: E402
from mavpost.fusion.gnss_only import run_gnss_filter  # noqa: E402
from mavpost.geo.frames import ecef_from_lla  # noqa: E402
from mavpost.gnss.pipeline import GnssConfig, gnss_solution  # noqa: E402
from mavpost.gnss.spp import SppConfig  # noqa: E402
from mavpost.sample_data import sample_data_dir  # noqa: E402
from tests.flights import horizontal_errors  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    d = sample_data_dir()
    log = open_log([d / "flight.mcap", d / "flight.obs", d / "flight.nav"])
    t0 = float(log.imu["t_gps_s"].iloc[0])
    obs = log.gnss_obs[log.gnss_obs["t_gps_s"] < t0 + 60 * args.minutes]
    obs = obs.reset_index(drop=True).copy()
    rng = np.random.default_rng(args.seed)
    bad = np.zeros(len(obs), dtype=bool)
    for _, rows in obs.groupby("t_gps_s").indices.items():
        sats = obs["sat"].to_numpy()[rows]
        u = np.unique(sats)
        bad[rows[np.isin(sats, rng.choice(u, size=u.size // 3, replace=False))]] = True
    obs.loc[bad, "pr_m"] += 50.0
    cut = log.replace(imu=None, gnss_obs=obs, gnss_epochs=None, laser=None, reference=None)
    with np.load(d / "truth.npz") as z:
        truth = {k: z[k] for k in z.files if k.startswith("traj_")}
    cfg = load_config("gnss", log.meta.sensor_specs)
    rows = []
    for name in ("spp", "gnss"):
        tic = time.perf_counter()
        if name == "spp":
            tab = gnss_solution(cut, GnssConfig(spp=SppConfig(model=model_config(cfg)))).table
        else:
            tab = run_gnss_filter(cut, cfg).solution.table
        sec = time.perf_counter() - tic
        r = np.asarray(ecef_from_lla(tab["lat_rad"], tab["lon_rad"], tab["h_m"])).reshape(-1, 3)
        ep, ev = horizontal_errors(tab["t_gps_s"].to_numpy(), r,
                                   tab[["vn_mps", "ve_mps", "vd_mps"]].to_numpy(), truth)
        grid = np.isin(np.round(tab["t_gps_s"].to_numpy(), 3), np.round(truth["traj_t_gps_s"], 3))
        n_grid = int(grid.sum())
        ok = np.isfinite(ep)
        row = (name, int(ok.sum()), n_grid, float(np.sqrt(np.mean(ep[ok] ** 2))),
               float(np.percentile(ep[ok], 95)), float(ep[ok].max()),
               float(np.mean(ep[ok] > 10.0)), float(np.sqrt(np.nanmean(ev ** 2))), sec)
        rows.append(row)
        print(f"{name}: positions {row[1]}/{row[2]}  RMS {row[3]:.2f} m  95% {row[4]:.2f}  "
              f"max {row[5]:.1f}  >10 m {100 * row[6]:.1f} %  vel RMS {row[7]:.3f} m/s  "
              f"({sec:.1f} s)", flush=True)
    label = {"spp": "SPP, epoch-wise (with fault exclusion)", "gnss": "gnss filter"}
    lines = [
        "<!-- walk-outliers:start -->",
        "## GNSS-only filter vs SPP with 50 m outliers on a third of the satellites "
        "(`benchmarks/bench_walk_outliers.py`)",
        "",
        f"Machine: {machine()}.  ",
        f"Command: `python benchmarks/bench_walk_outliers.py --write --minutes "
        f"{args.minutes:g} --seed {args.seed}`.  The sample flight's first "
        f"{args.minutes:g} min, IMU withheld, +50 m on the pseudoranges of a random third "
        f"of the satellites of every epoch ({int(bad.sum())} of {len(obs)} ranges).  "
        "Horizontal errors against the truth at the epochs on its 10 Hz grid; "
        "an epoch without a position counts as missing.",
        "",
        "| estimator | epochs with a position | pos RMS m | pos 95 % m | pos max m | "
        "share > 10 m | vel RMS m/s | run s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, n_ok, n_grid, rms, p95, mx, share, vrms, sec in rows:
        lines.append(f"| {label[name]} | {n_ok} / {n_grid} | {rms:.2f} | {p95:.2f} | "
                     f"{mx:.1f} | {100 * share:.1f} % | {vrms:.3f} | {sec:.1f} |")
    lines.append("<!-- walk-outliers:end -->")
    if args.write:
        write_section("<!-- walk-outliers:start -->", "<!-- walk-outliers:end -->",
                      "\n".join(lines))


if __name__ == "__main__":
    main()
