# ruff: noqa: E501
"""Accuracy, consistency and cost of the gtsam smoother against the forward filter on the
sample flight (truth from sample_data/truth.npz, used for evaluation only).

    python benchmarks/bench_smoother.py [--write] [--window S]

Prints JSON; ``--write`` puts the section into benchmarks/RESULTS.md.  Attitude error
"1σ" is the standard deviation of the error over the airborne epochs (as the paper's
Table 1); NEES is of the 3-D attitude error with the smoother's marginal covariance,
inside the two-sided 95 % χ²(3) band.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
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
from mavpost.geo.rotations import C_from_euler, C_from_quat, attitude_error, euler_from_C

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "sample_data"


def errors(tab, truth, airborne_from: float) -> dict:
    """Errors of a solution table against the truth at common times (10 Hz truth)."""
    t = tab["t_gps_s"].to_numpy()
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, len(tt) - 1)
    ok = (np.abs(tt[k] - t) < 1e-3) & (t >= airborne_from)
    ok &= np.isfinite(tab["yaw_rad"].to_numpy())
    k = k[ok]
    sub = tab.loc[ok]
    Ct = C_from_quat(truth["traj_q_nb"][k])
    Ce = C_from_euler(sub.roll_rad.to_numpy(), sub.pitch_rad.to_numpy(), sub.yaw_rad.to_numpy())
    de = np.degrees(np.angle(np.exp(1j * (np.stack(euler_from_C(Ce), 1)
                                          - np.stack(euler_from_C(Ct), 1)))))
    lat, lon = truth["traj_lat_rad"][k], truth["traj_lon_rad"][k]
    rt = np.asarray(ecef_from_lla(lat, lon, truth["traj_h_m"][k])).reshape(-1, 3)
    re = np.asarray(ecef_from_lla(sub.lat_rad.to_numpy(), sub.lon_rad.to_numpy(),
                                  sub.h_m.to_numpy())).reshape(-1, 3)
    dn = np.einsum("eij,ej->ei", C_ne(lat, lon), re - rt)
    dv = sub[["vn_mps", "ve_mps", "vd_mps"]].to_numpy() - truth["traj_v_eb_n"][k]
    out = {
        "epochs": int(ok.sum()),
        "att_err_std_deg": np.std(de, axis=0).round(3).tolist(),
        "att_err_rms_deg": np.sqrt((de**2).mean(0)).round(3).tolist(),
        "roll_abs_lt_0p5_pct": round(float(100 * np.mean(np.abs(de[:, 0]) < 0.5)), 1),
        "pos_rms_ned_m": np.sqrt((dn**2).mean(0)).round(3).tolist(),
        "vel_rms_ned_mps": np.sqrt((dv**2).mean(0)).round(4).tolist(),
    }
    if "roll_sigma_rad" in sub and np.isfinite(sub["roll_sigma_rad"]).any():
        out["att_sigma_median_deg"] = np.degrees(np.nanmedian(
            sub[["roll_sigma_rad", "pitch_sigma_rad", "yaw_sigma_rad"]].to_numpy(), 0)).round(3).tolist()
    return out, ok, k


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--window", type=float, default=0.0, help="smooth only the first S s")
    ap.add_argument("--from-json", help="write the section from this script's saved output")
    ap.add_argument("--solver", default="batch", choices=["batch", "window"])
    a = ap.parse_args()
    if a.from_json:
        write_text(json.loads(Path(a.from_json).read_text()))
        return
    truth = np.load(SAMPLE / "truth.npz")
    log = open_log([SAMPLE / "flight.mcap", SAMPLE / "flight.obs", SAMPLE / "flight.nav"])
    t0 = float(log.imu["t_gps_s"].iloc[0])
    if a.window:
        log = log.replace(imu=log.imu[log.imu.t_gps_s <= t0 + a.window],
                          gnss_obs=log.gnss_obs[log.gnss_obs.t_gps_s <= t0 + a.window])
    airborne = t0 + 100.0
    tf = time.perf_counter()
    cpu_f0 = time.process_time()
    fres = run_filter(log, load_config("tdcp20", log.meta.sensor_specs))
    t_filter = time.perf_counter() - tf
    cpu_filter = time.process_time() - cpu_f0
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    ts = time.perf_counter()
    cpu0 = time.process_time()
    sres = run_smoother(log, SmootherConfig(solver=a.solver), filter_result=fres)
    t_smooth = time.perf_counter() - ts
    cpu_smooth = time.process_time() - cpu0
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    e_s, ok, k = errors(sres.solution.table, truth, airborne)
    fsub = fres.solution.table.iloc[fres.epochs["imu_index"].to_numpy()].reset_index(drop=True)
    e_f, _, _ = errors(fsub, truth, airborne)
    # attitude NEES with the marginal covariance (attitude error in n)
    tab = sres.solution.table.loc[ok]
    Ct = C_from_quat(truth["traj_q_nb"][k])
    Ce = C_from_euler(tab.roll_rad.to_numpy(), tab.pitch_rad.to_numpy(), tab.yaw_rad.to_numpy())
    dpsi = attitude_error(Ce, Ct)
    marg = sres.marginal
    nees_frac = float("nan")
    if marg is not None:
        rot = Ce
        cov = rot @ marg.pose[ok][:, :3, :3] @ np.swapaxes(rot, 1, 2)
        nees = np.einsum("ei,eij,ej->e", dpsi, np.linalg.inv(cov), dpsi)
        lo, hi = chi2.ppf(0.025, 3), chi2.ppf(0.975, 3)
        nees_frac = float(np.mean((nees >= lo) & (nees <= hi)))
        e_s["att_nees_in_95_band_pct"] = round(100 * nees_frac, 1)
        e_s["att_nees_mean"] = round(float(np.mean(nees)), 2)
    meas = sres.measurements["status"].value_counts().to_dict()
    out = {"machine": machine(), "filter_tdcp20": e_f, "smoother": e_s,
           "filter_time_s": round(t_filter, 1), "smoother_time_s": round(t_smooth, 1),
           "smoother_cpu_s": round(cpu_smooth, 1), "filter_cpu_s": round(cpu_filter, 1), "solver": a.solver,
           "smoother_timings_s": {kk: round(v, 2) for kk, v in sres.timings.items()},
           "iterations": sres.stats.iterations, "factorisation": sres.stats.factorisation,
           "peak_rss_mib_before_smoother": round(rss0), "peak_rss_mib_after": round(rss1),
           "epochs": len(sres.solution.table), "measurements": meas}
    print(json.dumps(out, indent=1))
    if a.write:
        write_text(out)


def write_text(out: dict) -> None:
    """The RESULTS.md section of one run's output."""
    e_s, e_f, meas = out["smoother"], out["filter_tdcp20"], out["measurements"]
    text = f"""<!-- smoother:start -->
## GTSAM smoother vs the forward filter, sample flight (`benchmarks/bench_smoother.py`)

Machine: {out['machine']} — shared with up to 7 other sessions during the run, so
times are loaded times.
Command: `python benchmarks/bench_smoother.py --write` (from the repository root).
Truth: `sample_data/truth.npz` (evaluation only); airborne epochs (from 100 s), at the
GNSS epochs that fall on the 10 Hz truth grid ({e_s['epochs']} epochs).

| | roll / pitch / yaw error 1σ (°) | share of epochs with roll error < 0.5° | position RMS N/E/D (m) | velocity RMS N/E/D (m/s) |
|---|---|---|---|---|
| filter `tdcp20` (after each epoch's update) | {' / '.join(map(str, e_f['att_err_std_deg']))} | {e_f['roll_abs_lt_0p5_pct']} % | {' / '.join(map(str, e_f['pos_rms_ned_m']))} | {' / '.join(map(str, e_f['vel_rms_ned_mps']))} |
| smoother `--smoother gtsam` | {' / '.join(map(str, e_s['att_err_std_deg']))} | {e_s['roll_abs_lt_0p5_pct']} % | {' / '.join(map(str, e_s['pos_rms_ned_m']))} | {' / '.join(map(str, e_s['vel_rms_ned_mps']))} |

Smoother attitude 1σ (median of its marginals): {' / '.join(map(str, e_s.get('att_sigma_median_deg', [])))} °;
attitude NEES inside the 95 % χ²(3) band on {e_s.get('att_nees_in_95_band_pct')} % of
the epochs (mean NEES {e_s.get('att_nees_mean')}; one seed — the flight of the sample data).
Measurements at the solution: {meas}.

Time: filter {out['filter_time_s']} s; smoother {out['smoother_time_s']} s wall,
{out.get('smoother_cpu_s')} s CPU of this process (solver `{out.get('solver')}`;
{out['iterations']} Levenberg-Marquardt iterations, {out['factorisation']};
stages {out['smoother_timings_s']}); peak RSS {out['peak_rss_mib_after']} MiB
({out['peak_rss_mib_before_smoother']} MiB before the smoother).
<!-- smoother:end -->
"""
    write_section("<!-- smoother:start -->", "<!-- smoother:end -->", text)


if __name__ == "__main__":
    main()
