"""The figures of sample_data/README.md, measured on the bundled sample flight.

    python benchmarks/sample_flight_figures.py [--search]

Prints the tracked-satellite table per phase, the slips, mavpost's SPP error against
the truth, TDCP minus the true range change, the C/N0 model, the broadcast orbit/clock
error, the wind-up and the temperature sensor, and writes them into RESULTS.md
(section "sample-flight-data").  ``--search`` also reruns the start-time search over
the day (needs the shared data; a few minutes) and reports its shares.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from _common import machine, write_section

from mavpost.formats.mcap import read_mcap
from mavpost.formats.registry import open_log
from mavpost.geo.frames import ned_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.ephemeris import F_L1_HZ
from mavpost.gnss.spp import spp_log
from mavpost.sim.config import SimConfig
from mavpost.sim.trajectory import Trajectory

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"
LAMBDA = C_MPS / F_L1_HZ
PHASES = {"static": "static", "takeoff_climb": "take-off, climb", "large_turns": "30° turns",
          "tight_turns": "60° turns", "accel_decel": "level, accelerating",
          "s_turns": "S-turns ±45°", "final_straight": "final straight"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--search", action="store_true", help="rerun the start-time search")
    args = ap.parse_args()
    t_start = time.perf_counter()
    with np.load(SAMPLE / "truth.npz") as z:
        tr = {k: z[k] for k in z.files}
    tj = json.loads((SAMPLE / "truth.json").read_text())
    traj = Trajectory(*(tr[f"traj_{k}"] for k in (
        "t_gps_s", "lat_rad", "lon_rad", "h_m", "v_eb_n", "q_nb", "omega_ib_b", "f_ib_b",
        "phase")))
    log = open_log([SAMPLE / "flight.obs", SAMPLE / "flight.nav"])
    obs = log.gnss_obs
    assert obs is not None
    out: list[str] = []

    # satellites tracked per phase
    tags, t_true = tr["clock_t_tag_s"], tr["clock_t_true_s"]
    n = obs.groupby("t_gps_s").size().reindex(tags, fill_value=0).to_numpy()
    names = np.asarray(tj["phase_names"])[traj.at(t_true).phase]
    out.append("| phase | mean | min | max | < 4 tracked |\n|---|---|---|---|---|")
    for key, label in PHASES.items():
        m = names == key
        out.append(f"| {label} | {n[m].mean():.1f} | {n[m].min()} | {n[m].max()} | "
                   f"{100 * (n[m] < 4).mean():.0f} % |")
    vis = tr["gnss_visible"].sum(axis=1)
    tight = names == "tight_turns"
    out.append(f"\n60° turns: fewer than four *visible* (geometry alone) "
               f"{100 * (vis[tight] < 4).mean():.1f} %, tracked "
               f"{100 * (n[tight] < 4).mean():.1f} %.")

    # slips
    g = tj["gnss"]
    kind, lli, sat_s, t_s = (tr["gnss_slip_kind"], tr["gnss_slip_lli"], tr["gnss_slip_sat"],
                             tr["gnss_slip_t_gps_s"])
    slips = kind != "acquisition"
    ph_slip = np.asarray(tj["phase_names"])[traj.at(t_s).phase]
    out.append(f"\nSlips: {g['n_slips']} ({g['n_slips_poisson']} Poisson, "
               f"{g['n_slips_reacquisition']} re-acquisitions, "
               f"{int((slips & (ph_slip == 'tight_turns')).sum())} of them in the 60° turns); "
               f"LLI on {int(lli[slips].sum())} ({100 * lli[slips].mean():.1f} %): "
               f"{int(lli[kind == 'poisson'].sum())} of {int((kind == 'poisson').sum())} "
               f"Poisson, {int(lli[kind == 'reacquisition'].sum())} of "
               f"{int((kind == 'reacquisition').sum())} re-acquisitions; "
               f"{int((~lli[slips]).sum())} unflagged.  First acquisitions after the start: "
               + ", ".join(f"{s} at {t - tags[0] + 0.25:.2f} s" for s, t in
                           zip(sat_s[~slips], t_s[~slips], strict=True)) + ".")

    # mavpost SPP against the truth antenna
    res = spp_log(log)
    ok = res.ok
    k = np.searchsorted(tags, res.t_gps_s[ok] - 1e-6)
    r_true, _ = traj.at(t_true[k]).lever_arm_ecef(SimConfig().gnss.lever_arm_ba_b_m)
    err_n = np.array([ned_from_ecef(a, b) for a, b in zip(res.r_e_m[ok], r_true, strict=True)])
    e3 = np.linalg.norm(err_n, axis=1)
    five = res.n_sat[ok] >= 5
    static = (res.t_gps_s[ok] - tags[0]) < 60.0
    out.append(f"\nmavpost SPP (spp_log defaults) against the true antenna: {int(ok.sum())} of "
               f"{tags.size} epochs solved; ≥ 5 satellites ({int(five.sum())} epochs): median "
               f"3-D {np.median(e3[five]):.1f} m, horizontal "
               f"{np.median(np.hypot(err_n[five, 0], err_n[five, 1])):.1f} m, 95 % "
               f"{np.percentile(e3[five], 95):.1f} m; all solved: median {np.median(e3):.1f} m, "
               f"95 % {np.percentile(e3, 95):.1f} m; static minute: mean error "
               f"{np.linalg.norm(err_n[static].mean(axis=0)):.1f} m "
               f"(N/E/D {', '.join(f'{v:.1f}' for v in err_n[static].mean(axis=0))}).")

    # TDCP minus the true range change, after the clock (median over satellites)
    df = pd.DataFrame({"sat": obs["sat"], "t": obs["t_gps_s"],
                       "L": obs["cp_cyc"].to_numpy() * LAMBDA, "rho": tr["gnss_obs_range_m"],
                       "dts": tr["gnss_obs_sat_clk_s"], "amb": tr["gnss_obs_amb_cyc"],
                       "w": tr["gnss_obs_windup_cyc"] * LAMBDA}).sort_values(["sat", "t"])
    gs = df.groupby("sat")
    okd = gs["t"].diff().between(0.2, 0.3) & (gs["amb"].diff() == 0)
    r_raw = (gs["L"].diff() - gs["rho"].diff() + C_MPS * gs["dts"].diff())[okd]
    r_w = r_raw - gs["w"].diff()[okd]
    tt = df["t"][okd]
    rms_w = (r_w - r_w.groupby(tt).transform("median")).std()
    rms_raw = (r_raw - r_raw.groupby(tt).transform("median")).std()
    out.append(f"\nTDCP minus the true range change, after the clock (median over the "
               f"satellites): {1e3 * rms_w:.1f} mm rms with the wind-up removed, "
               f"{1e3 * rms_raw:.1f} mm without.")

    # wind-up
    w = tr["gnss_obs_windup_cyc"]
    psi = np.unwrap(traj.euler()[2])
    out.append(f"Wind-up: heading change over the flight {np.degrees(psi[-1] - psi[0]):.0f}° "
               f"({(psi[-1] - psi[0]) / (2 * np.pi):.2f} turns); wind-up range "
               f"{np.nanmin(w):.2f} to {np.nanmax(w):.2f} cycles.")

    # C/N0
    e_idx = np.searchsorted(tags, obs["t_gps_s"].to_numpy() - 1e-6)
    col = {s: j for j, s in enumerate(tr["gnss_sats"])}
    c_idx = np.array([col[s] for s in obs["sat"]])
    el_a = tr["gnss_el_antenna_rad"][e_idx, c_idx].astype(float)
    r = obs["cn0_dbhz"].to_numpy() - (47.0 - 12.0 * (1.0 - np.sin(el_a)))
    x = pd.DataFrame({"k": e_idx, "s": obs["sat"], "r": r - r.mean()}).pivot(
        index="k", columns="s", values="r").reindex(np.arange(tags.size)).to_numpy()
    c0 = np.nanmean(x * x)
    taus = [-lag / np.log(np.nanmean(x[int(4 * lag):] * x[:-int(4 * lag)]) / c0 * 4.25 / 4.0)
            for lag in (1.0, 2.0, 4.0)]
    sin_hat = np.clip(1.0 - (47.0 - obs["cn0_dbhz"].to_numpy()) / 12.0, -1.0, 1.0)
    el_err = np.degrees(np.arcsin(sin_hat) - el_a)
    out.append(f"C/N0 minus the gain pattern: {r.std():.2f} dB rms (expected √(2² + 0.5²) = "
               f"2.06), correlation time from lags 1/2/4 s: "
               f"{', '.join(f'{v:.1f}' for v in taus)} s (spec 5 s); antenna elevation "
               f"from C/N0 off by {np.sqrt(np.mean(el_err**2)):.1f}° rms.")

    # orbit and clock error
    e_or = tr["gnss_obs_sisre_range_m"]
    rac, clk = tr["gnss_orbit_rac_m"], tr["gnss_orbit_clk_m"]
    sisre = np.sqrt((0.98 * rac[..., 0] - clk) ** 2 + (rac[..., 1] ** 2 + rac[..., 2] ** 2) / 49)
    per = pd.Series(e_or).groupby(obs["sat"].to_numpy()).mean()
    out.append(f"Broadcast-minus-true range error in the observations: "
               f"{np.sqrt(np.mean(e_or**2)):.2f} m rms (per satellite means "
               f"{per.min():+.2f} to {per.max():+.2f} m); SISRE of "
               f"the 32 simulated satellites {np.sqrt(np.mean(sisre**2)):.2f} m rms.")

    # temperature
    mlog, _ = read_mcap(SAMPLE / "flight.mcap")
    assert mlog.imu is not None
    temp = mlog.imu["temp_degc"].to_numpy()
    ki = np.searchsorted(mlog.imu["t_gps_s"].to_numpy(), tr["imu_t_gps_s"] - 1e-6)
    et = temp[ki] - tr["imu_temp_degc"]
    out.append(f"Temperature: logged minus true {et.std():.3f} °C rms (expected "
               f"√(0.1² + 0.0625²/12) = 0.102), from {tr['imu_temp_degc'][0]:.1f} to "
               f"{tr['imu_temp_degc'][-1]:.1f} °C.")

    if args.search:
        out.append(_search())
    text = "\n".join(out)
    print(text)
    section = ("<!-- sample-flight-data:start -->\n## Sample flight: the figures of "
               "sample_data/README.md\n\n"
               f"Machine: {machine()}.  Command: `python benchmarks/sample_flight_figures.py"
               f"{' --search' if args.search else ''}` ({time.perf_counter() - t_start:.0f} s "
               "wall, under load from other sessions).\n\n" + text
               + "\n<!-- sample-flight-data:end -->")
    write_section("<!-- sample-flight-data:start -->", "<!-- sample-flight-data:end -->",
                  section)


def _search() -> str:
    from mavpost.formats.rinex import read_nav
    from mavpost.geo.time import datetime_from_gps, gps_seconds
    from mavpost.sim.flight import resolve_nav_path
    from mavpost.sim.start_time import choose_start_time, search_start_times

    cfg = SimConfig()
    eph = read_nav(resolve_nav_path(cfg.gnss.nav_path)).ephemeris
    day = gps_seconds(2024, 5, 3)
    tab = search_start_times(eph, cfg.profile, cfg.gnss, day, day + 23 * 3600 + 46 * 60)
    drop = tab["vis_below4_tight"] > 0
    both = drop & (tab["min_trk_outside"] >= 4)
    best = choose_start_time(tab, (day + 3.75 * 3600, day + 18.75 * 3600),
                             cfg.profile.duration_s)
    row = tab.iloc[int(np.argmin(np.abs(tab["start_gps_s"] - cfg.profile.start_gps_s)))]
    trk = tab["trk_below4_tight"]
    return (f"\nStart-time search ({len(tab)} starts, 1-min steps): the geometry drops below "
            f"four in the 60° turns for {100 * drop.mean():.1f} % of the starts, "
            f"{100 * both.mean():.1f} % with four tracked elsewhere; the rule's daylight "
            f"choice is {datetime_from_gps(best).strftime('%H:%M:%S')}; at the flight's "
            f"{row['start_gpst']}: {100 * row['vis_below4_tight']:.1f} % of the tight turns "
            f"with < 4 visible, {100 * row['trk_below4_tight']:.1f} % with < 4 tracked, "
            f"at least {int(row['min_trk_outside'])} tracked elsewhere.  Tracked < 4 in the "
            f"tight turns over all starts: median {100 * trk.median():.0f} %, "
            f"{100 * trk.min():.0f}–{100 * trk.max():.0f} %.")


if __name__ == "__main__":
    sys.exit(main())
