"""Consistency of the loose (``--filter loose``) and GNSS-only (``--filter gnss``) filters
over simulated flights: NEES against the truth and NIS of their updates.

The flights, the seeds and the statistics are those of
``benchmarks/bench_filter_consistency.py`` (the tightly-coupled filter's benchmark:
the 5.5-minute profile, files written and read back, datasheet figures of the log).
The loose filter is aided by mavpost's SPP and carrier-phase interval velocities (the
simulated log has raw GNSS only); its NEES covers attitude, velocity and position of the
IMU point from the time its heading is known.  The GNSS-only filter (IMU withheld)
describes the antenna: the truth is carried to the antenna through the lever arm
(r_a = r + C_nb l, v_a = v + C_nb (ω × l)); velocity and position only, from 10 s after
its start (its first fix has a 100 m σ).  NIS per kind: ``pos``/``vel`` (loose),
``pr``/``tdcp`` (gnss).

    python benchmarks/bench_loose_consistency.py [--seeds 4] [--jobs 2] [--write]

Each seed in its own process; the machine is shared, the times are indicative only.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, write_section  # noqa: E402
from benchmarks.bench_filter_consistency import (  # noqa: E402
    NEES_BAND,
    NIS_BAND,
    PROFILE_WORDS,
    _merge,
    _pct,
    _sim_config,
    _stats_nees,
    _stats_nis,
)

KINDS = {"loose": ("pos", "vel"), "gnss": ("pr", "tdcp")}
BLOCKS = {"loose": ("att", "vel", "pos"), "gnss": ("vel", "pos")}


def _antenna_truth(z: dict[str, np.ndarray], lever_b: np.ndarray) -> dict[str, np.ndarray]:
    """The truth arrays carried from the IMU to the antenna (module docstring)."""
    from mavpost.geo.frames import C_ne, ecef_from_lla, lla_from_ecef
    from mavpost.geo.rotations import C_from_quat

    C_nb = np.asarray(C_from_quat(z["traj_q_nb"]))
    l_n = np.einsum("nij,j->ni", C_nb, lever_b)
    v_l = np.einsum("nij,nj->ni", C_nb, np.cross(z["traj_omega_ib_b"], lever_b))
    lat, lon, h = z["traj_lat_rad"], z["traj_lon_rad"], z["traj_h_m"]
    r = np.asarray(ecef_from_lla(lat, lon, h)).reshape(-1, 3)
    r_a = r + np.einsum("nji,nj->ni", C_ne(lat, lon), l_n)
    la, lo, ha = (np.asarray(a) for a in lla_from_ecef(r_a))
    out = dict(z)
    out.update(traj_lat_rad=la, traj_lon_rad=lo, traj_h_m=ha,
               traj_v_eb_n=z["traj_v_eb_n"] + v_l)
    return out


def one_seed(seed: int) -> dict[str, Any]:
    """Simulate one flight, run loose and gnss, return NEES/NIS counts."""
    from mavpost.formats.registry import open_log
    from mavpost.fusion.config import load_config
    from mavpost.fusion.gnss_only import run_gnss_filter
    from mavpost.fusion.loose import run_loose
    from mavpost.sim.flight import simulate_flight
    from tests.flights import truth_errors

    out: dict[str, Any] = {"seed": seed}
    with tempfile.TemporaryDirectory(prefix=f"looseconsistency{seed}_") as tmp:
        t = time.perf_counter()
        p = simulate_flight(_sim_config(False), seed, Path(tmp) / "f", progress=False)
        out["t_sim_s"] = time.perf_counter() - t
        log = open_log([p.mcap, p.obs, p.nav])
        z = dict(np.load(p.truth_npz))
    out["duration_s"] = float(z["traj_t_gps_s"][-1] - z["traj_t_gps_s"][0])
    lever = np.asarray(log.meta.lever_arm_ba_b_m or (0.0, 0.0, 0.0), dtype=np.float64)
    for v in ("loose", "gnss"):
        t = time.perf_counter()
        cfg = load_config(v, log.meta.sensor_specs)
        if v == "loose":
            res = run_loose(log, cfg, aiding="spp")
            t_from = float(res.config["t_heading_valid_gps_s"]) - float(z["traj_t_gps_s"][0])
            zz = z
        else:
            res = run_gnss_filter(log.replace(imu=None), cfg)
            t_from = float(res.solution.table["t_gps_s"].iloc[0]) + 10.0 \
                - float(z["traj_t_gps_s"][0])
            zz = _antenna_truth(z, lever)
        t_run = time.perf_counter() - t
        tab = res.solution.table
        e = truth_errors(tab, zz, max(t_from, 0.0))
        s = {"att": (np.radians(e["att_deg"]), np.radians(e["att_sigma_deg"])),
             "vel": (e["vel"], e["vel_sigma"]), "pos": (e["pos"], e["pos_sigma"])}
        rec: dict[str, Any] = {"t_run_s": t_run}
        for b in BLOCKS[v]:
            rec[b] = _stats_nees(*s[b])
        for kind in KINDS[v]:
            rec["nis_" + kind] = _stats_nis(res.measurements, kind)
        out[v] = rec
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--first-seed", type=int, default=101)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    recs: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        for r in ex.map(one_seed, seeds):
            recs.append(r)
            print(f"seed {r['seed']}: " + "; ".join(
                f"{v} NEES in band " + " ".join(
                    f"{b} {_pct(r[v][b]['in'], r[v][b]['n'])}" for b in BLOCKS[v])
                + ", NIS " + " ".join(
                    f"{k} {_pct(r[v]['nis_' + k]['in'], r[v]['nis_' + k]['n'])}"
                    for k in KINDS[v]) for v in KINDS), flush=True)
    wall = time.perf_counter() - t0
    dur = float(np.mean([r["duration_s"] for r in recs]))
    nees_lines = ["| filter | block | epochs | inside 95 % band | below | above | mean NEES "
                  "(3) | std(e/σ) per axis |", "|---|---|---|---|---|---|---|---|"]
    nis_lines = ["| filter | measurement | updates | inside 95 % band | below | above | "
                 "mean NIS (1) |", "|---|---|---|---|---|---|---|"]
    for v in KINDS:
        for b in BLOCKS[v]:
            a = _merge(recs, v, b)
            n = a["n"]
            mean_z = a["z"] / n
            sd = np.sqrt(a["z2"] / n - mean_z ** 2)
            nees_lines.append(f"| {v} | {b} | {n} | {_pct(a['in'], n)} | {_pct(a['lo'], n)} | "
                              f"{_pct(a['hi'], n)} | {a['sum'] / n:.2f} | "
                              + " / ".join(f"{x:.2f}" for x in sd) + " |")
        for kind in KINDS[v]:
            a = _merge(recs, v, "nis_" + kind)
            n = a["n"]
            if n:
                nis_lines.append(f"| {v} | {kind} | {n} | {_pct(a['in'], n)} | "
                                 f"{_pct(a['lo'], n)} | {_pct(a['hi'], n)} | "
                                 f"{a['sum'] / n:.3f} |")
    run_s = {v: float(np.mean([r[v]["t_run_s"] for r in recs])) for v in KINDS}
    text = "\n".join([
        "<!-- loose-consistency:start -->",
        "## Loose and GNSS-only filter consistency over simulated flights "
        "(`benchmarks/bench_loose_consistency.py`)", "",
        f"Machine: {machine()}.  ",
        f"Command: `python benchmarks/bench_loose_consistency.py --seeds {args.seeds} "
        f"--first-seed {args.first_seed} --jobs {args.jobs} --write`.  {len(recs)} flights, "
        f"seeds {seeds[0]}–{seeds[-1]}, {dur:.0f} s each ({PROFILE_WORDS[False]}); "
        "datasheet figures of the log; loose aided by mavpost's SPP + carrier-phase "
        "interval velocities (IMU point, from its heading), gnss with the IMU withheld "
        "(antenna point, from 10 s after its start).  NEES from the diagonal 1σ "
        f"(χ²(3) band {NEES_BAND[0]:.3f}–{NEES_BAND[1]:.2f}); NIS per scalar update "
        f"(χ²(1) band {NIS_BAND[0]:.5f}–{NIS_BAND[1]:.2f}).  Mean per flight on a shared "
        "machine: " + ", ".join(f"{v} {t:.1f} s" for v, t in run_s.items())
        + f" ({wall / 60:.1f} min wall in all).",
        "", *nees_lines, "", *nis_lines, "<!-- loose-consistency:end -->"])
    print(text)
    if args.write:
        write_section("<!-- loose-consistency:start -->", "<!-- loose-consistency:end -->",
                      text)


if __name__ == "__main__":
    main()
