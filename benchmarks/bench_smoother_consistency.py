# ruff: noqa: E501
"""Is the smoother's 1σ honest?  NEES of attitude, velocity and position over simulated
flights with different seeds (truth used for evaluation only).

    python benchmarks/bench_smoother_consistency.py [--seeds 1 2 3 4 5] [--profile short|full]
        [--cache DIR] [--write] [--save-npz FILE]

Each seed's flight is simulated with ``mavpost.sim`` (``mavpost simulate flight --seed N``;
``--profile short`` uses the 5.5-minute profile of
``sample_data/variant_clock_jump_slips.toml`` — every phase of the sample flight — without
its forced clock jump and slips; ``full`` the sample flight's 14 minutes), processed by the
forward filter (``tdcp20``, the seed) and the smoother (defaults), and compared with the
truth at every GNSS epoch on the 10 Hz truth grid.  NEES of each 3-vector with the
smoother's marginal covariance; the two-sided 95 % χ²(3) band is [0.216, 9.35], so an
honest 1σ puts ~95 % of epochs inside (goal ≥ 90 %).  Also printed: the standard deviation
of each axis' error divided by its 1σ (1 when honest).
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
from scipy.stats import chi2

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import machine, write_section
from mavpost.formats.registry import open_log
from mavpost.fusion.config import load_config
from mavpost.fusion.filter import run_filter
from mavpost.fusion.smoother import SmootherConfig, run_smoother
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.geo.rotations import C_from_euler, C_from_quat, attitude_error
from mavpost.sim.config import SimConfig, config_from_dict
from mavpost.sim.flight import simulate_flight

ROOT = Path(__file__).resolve().parent.parent
VARIANT = ROOT / "sample_data" / "variant_clock_jump_slips.toml"
LO, HI = chi2.ppf(0.025, 3), chi2.ppf(0.975, 3)


def sim_config(profile: str) -> SimConfig:
    """The sample flight's configuration, or its 5.5-minute profile (no forced events)."""
    if profile == "full":
        return SimConfig()
    doc = tomllib.loads(VARIANT.read_text())
    return config_from_dict({"profile": doc["profile"], "world": doc["world"]})


def flight(seed: int, profile: str, cache: Path) -> Path:
    out = cache / f"{profile}_seed{seed}"
    if not (out / "truth.npz").exists():
        out.mkdir(parents=True, exist_ok=True)
        simulate_flight(sim_config(profile), seed, out, progress=False)
    return out


def evaluate(res, truth) -> dict:
    """Errors and NEES of a smoother result at the truth epochs."""
    tab = res.solution.table
    t = tab["t_gps_s"].to_numpy()
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, len(tt) - 1)
    ok = np.abs(tt[k] - t) < 1e-3
    k = k[ok]
    sub = tab.loc[ok]
    m = res.marginal
    Ce = C_from_euler(sub.roll_rad.to_numpy(), sub.pitch_rad.to_numpy(), sub.yaw_rad.to_numpy())
    Ct = C_from_quat(truth["traj_q_nb"][k])
    d_att = -attitude_error(Ce, Ct)                       # estimate minus truth, n frame
    lat, lon = truth["traj_lat_rad"][k], truth["traj_lon_rad"][k]
    rt = np.asarray(ecef_from_lla(lat, lon, truth["traj_h_m"][k])).reshape(-1, 3)
    re = np.asarray(ecef_from_lla(sub.lat_rad.to_numpy(), sub.lon_rad.to_numpy(),
                                  sub.h_m.to_numpy())).reshape(-1, 3)
    d_pos = np.einsum("eij,ej->ei", C_ne(lat, lon), re - rt)
    d_vel = sub[["vn_mps", "ve_mps", "vd_mps"]].to_numpy() - truth["traj_v_eb_n"][k]
    C_nw = res.frame.C_nw(re)
    covs = {
        "att": Ce @ m.pose[ok][:, :3, :3] @ np.swapaxes(Ce, 1, 2),
        "pos": Ce @ m.pose[ok][:, 3:, 3:] @ np.swapaxes(Ce, 1, 2),
        "vel": C_nw @ m.vel[ok] @ np.swapaxes(C_nw, 1, 2),
    }
    errs = {"att": d_att, "pos": d_pos, "vel": d_vel}
    out: dict = {"epochs": int(ok.sum())}
    per: dict = {}
    for name in ("att", "vel", "pos"):
        e, c = errs[name], covs[name]
        nees = np.einsum("ei,eij,ej->e", e, np.linalg.inv(c), e)
        inside = (nees >= LO) & (nees <= HI)
        sd = np.sqrt(np.diagonal(c, axis1=1, axis2=2))
        scale = 180 / np.pi if name == "att" else 1.0
        out[name] = {
            "in_band_pct": round(100 * float(inside.mean()), 1),
            "above_pct": round(100 * float((nees > HI).mean()), 1),
            "nees_mean": round(float(nees.mean()), 2),
            "err_over_sigma_std": np.std(e / sd, axis=0).round(2).tolist(),
            "rms": (np.sqrt((e**2).mean(0)) * scale).round(4).tolist(),
            "sigma_median": (np.median(sd, axis=0) * scale).round(4).tolist(),
        }
        per[name] = nees
        per[name + "_err"] = e
        per[name + "_sd"] = sd
    per["t"] = t[ok] - t[0]
    return out, per


def filter_position_rms(fres, truth) -> list[float]:
    """Position RMS N/E/D (m) of the forward filter (after each epoch's update) at the
    GNSS epochs on the truth grid, as the smoother's is taken."""
    tab = fres.solution.table.iloc[fres.epochs["imu_index"].to_numpy()].reset_index(drop=True)
    t = tab["t_gps_s"].to_numpy()
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, len(tt) - 1)
    ok = (np.abs(tt[k] - t) < 1e-3) & np.isfinite(tab["lat_rad"].to_numpy())
    k, sub = k[ok], tab.loc[ok]
    lat, lon = truth["traj_lat_rad"][k], truth["traj_lon_rad"][k]
    rt = np.asarray(ecef_from_lla(lat, lon, truth["traj_h_m"][k])).reshape(-1, 3)
    re = np.asarray(ecef_from_lla(sub.lat_rad.to_numpy(), sub.lon_rad.to_numpy(),
                                  sub.h_m.to_numpy())).reshape(-1, 3)
    d = np.einsum("eij,ej->ei", C_ne(lat, lon), re - rt)
    return np.sqrt((d**2).mean(0)).round(4).tolist()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--profile", choices=["short", "full"], default="short")
    ap.add_argument("--cache", type=Path, default=None,
                    help="folder to keep the simulated flights in (default: a temporary one)")
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--save-npz", type=Path, default=None)
    ap.add_argument("--from-json", type=Path, default=None,
                    help="write the section from this script's saved output (stdout)")
    ap.add_argument("--baseline-json", type=Path, default=None,
                    help="with --from-json: another run's output, shown as 'before'")
    a = ap.parse_args()
    if a.from_json:
        base = _last_json(a.baseline_json) if a.baseline_json else None
        write_text(_last_json(a.from_json), base)
        return
    tmp = tempfile.TemporaryDirectory()
    cache = a.cache or Path(tmp.name)
    runs, per_all = {}, {}
    t_all = time.perf_counter()
    for seed in a.seeds:
        d = flight(seed, a.profile, cache)
        log = open_log([d / "flight.mcap", d / "flight.obs", d / "flight.nav"])
        truth = np.load(d / "truth.npz")
        kept = d / "filter_tdcp20.pkl"   # the seed, kept beside a cached flight
        if a.cache is not None and kept.exists():
            fres = pickle.loads(kept.read_bytes())
        else:
            fres = run_filter(log, load_config("tdcp20", log.meta.sensor_specs))
            if a.cache is not None:
                kept.write_bytes(pickle.dumps(fres))
        c0 = time.process_time()
        res = run_smoother(log, SmootherConfig(), filter_result=fres)
        out, per = evaluate(res, truth)
        out["smoother_cpu_s"] = round(time.process_time() - c0, 1)
        out["filter_pos_rms"] = filter_position_rms(fres, truth)
        runs[seed] = out
        per_all.update({f"{seed}_{k}": v for k, v in per.items()})
        print(json.dumps({seed: out}), flush=True)
    pooled = {}
    for name in ("att", "vel", "pos"):
        n = np.concatenate([per_all[f"{s}_{name}"] for s in a.seeds])
        pooled[name] = {"in_band_pct": round(100 * float(((n >= LO) & (n <= HI)).mean()), 1),
                        "nees_mean": round(float(n.mean()), 2),
                        "worst_seed_in_band_pct": min(runs[s][name]["in_band_pct"] for s in a.seeds)}
    summary = {"machine": machine(), "profile": a.profile, "seeds": a.seeds, "runs": runs,
               "pooled": pooled, "wall_s": round(time.perf_counter() - t_all, 1)}
    print(json.dumps(summary, indent=1))
    if a.save_npz:
        np.savez(a.save_npz, **per_all)
    if a.write:
        write_text(summary)


def _last_json(path: Path) -> dict:
    """The summary (the last, indented JSON document) of a saved run; a run that was cut
    short: its per-seed lines, pooled here."""
    text = path.read_text()
    if "\n{\n" in text:
        return dict(json.loads(text[text.rindex("\n{\n") + 1:]))
    runs = {}
    for line in text.splitlines():
        if line.startswith('{"'):
            runs.update(json.loads(line))
    return {"runs": runs}


def write_text(s: dict, base: dict | None = None) -> None:
    rows = []
    for seed, r in s["runs"].items():
        rows.append(f"| {seed} | {r['epochs']} | " + " | ".join(
            f"{r[n]['in_band_pct']} % ({r[n]['nees_mean']})" for n in ("att", "vel", "pos"))
            + " | " + " / ".join(map(str, r["att"]["rms"])) + " | "
            + " / ".join(map(str, r["pos"]["rms"])) + " | "
            + " / ".join(map(str, r.get("filter_pos_rms", []))) + " |")
    p = s["pooled"]
    dur = "5.5-minute profile of `sample_data/variant_clock_jump_slips.toml` without its forced events" \
        if s["profile"] == "short" else "the sample flight's 14-minute profile"
    text = f"""<!-- smoother-consistency:start -->
## GTSAM smoother: is its 1σ honest? NEES over seeds (`benchmarks/bench_smoother_consistency.py`)

Machine: {s['machine']} (shared; times are loaded times).
Command: `python benchmarks/bench_smoother_consistency.py --profile {s['profile']} --seeds {' '.join(map(str, s['seeds']))} --write`.
Flights: `mavpost simulate flight --seed N` with the {dur}; every GNSS epoch on the
10 Hz truth grid, static phase included.  NEES of each 3-vector with the smoother's
marginal covariance; share of epochs inside the two-sided 95 % χ²(3) band [0.216, 9.35]
(mean NEES in brackets, 3 when honest).

| seed | epochs | attitude | velocity | position | attitude error RMS r/p/y (°) | position RMS N/E/D (m) | filter `tdcp20` position RMS N/E/D (m) |
|---|---|---|---|---|---|---|---|
{chr(10).join(rows)}

Pooled over the seeds: attitude {p['att']['in_band_pct']} % (mean {p['att']['nees_mean']}),
velocity {p['vel']['in_band_pct']} % (mean {p['vel']['nees_mean']}), position
{p['pos']['in_band_pct']} % (mean {p['pos']['nees_mean']}); worst seed: attitude
{p['att']['worst_seed_in_band_pct']} %, velocity {p['vel']['worst_seed_in_band_pct']} %,
position {p['pos']['worst_seed_in_band_pct']} %.  Wall time of the whole run {s['wall_s']} s.
{_before(base)}
<!-- smoother-consistency:end -->
"""
    write_section("<!-- smoother-consistency:start -->", "<!-- smoother-consistency:end -->", text)


def _before(base: dict | None) -> str:
    if not base:
        return ""
    parts = []
    for seed, r in base["runs"].items():
        parts.append(f"seed {seed}: " + " / ".join(
            f"{r[n]['in_band_pct']} %" for n in ("att", "vel", "pos")))
    return ("\nBefore (the smoother of the previous day, same flights and script; "
            "attitude / velocity / position in band): " + "; ".join(parts) + ".\n")


if __name__ == "__main__":
    main()
