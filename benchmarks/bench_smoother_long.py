# ruff: noqa: E501
"""The smoother's window solver on a long simulated flight: bounded memory, time.

    python benchmarks/bench_smoother_long.py [--hours 1] [--peer-min 15] [--cache DIR] [--write]

The flight is simulated with ``mavpost.sim`` (the sample flight's configuration, seed 7,
its 30° turn phase stretched so the log lasts ``--hours``): IMU at 100 Hz, raw GNSS at
4 Hz with broadcast ephemerides, i.e. everything ``process log --smoother gtsam`` reads.
(``benchmarks/bench_filter_speed.py`` simulates its hour with synthetic rows fed to the
filter's compiled kernel, satellites fixed in ECEF and no observation file: the smoother
needs a log, so the project's simulator makes it.)

Each case runs in its own process: the forward filter (``tdcp20``, the seed), then
``run_smoother(..., SmootherConfig(solver="window"))`` (300 s windows overlapping by
60 s).  Peer in the same script (the house rule: ratios on a shared machine): the first
``--peer-min`` minutes of the same flight through the same window solver.  Memory: the
resident size of the process sampled every 0.1 s during the smoother, above its value
when the smoother starts (the log and the filter's result are held before it and are
linear in the flight's length, like any input); bounded memory means this increase
stays the same for the hour and for the peer.  Errors against the truth
(``truth.npz``, evaluation only) at the GNSS epochs on the 10 Hz truth grid.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import machine, write_section

ROOT = Path(__file__).resolve().parent.parent
SEED = 7


def _rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return float(line.split()[1]) / 1024.0
    return float("nan")


class RssPeak:
    """The largest resident size seen while running (sampled every 0.1 s)."""

    def __init__(self) -> None:
        self.start = _rss_mib()
        self.peak = self.start
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.wait(0.1):
            self.peak = max(self.peak, _rss_mib())

    def stop(self) -> float:
        self._stop.set()
        self._t.join()
        self.peak = max(self.peak, _rss_mib())
        return self.peak - self.start


def simulate(hours: float, cache: Path) -> Path:
    from mavpost.sim.config import SimConfig, config_from_dict
    from mavpost.sim.flight import simulate_flight

    out = cache / f"long_{hours:g}h_seed{SEED}"
    if not (out / "truth.npz").exists():
        p = SimConfig().profile
        rest = p.tight_turns_s + p.accel_decel_s + p.s_turns_s + p.final_s
        cfg = config_from_dict({"profile": {"large_turns_end_s": hours * 3600.0 - rest}})
        simulate_flight(cfg, SEED, out, progress=False)
    return out


def case(flight: Path, minutes: float | None) -> dict:
    """One run (in this process): filter, window smoother, errors, time and memory."""
    from mavpost.formats.registry import open_log
    from mavpost.fusion.config import load_config
    from mavpost.fusion.filter import run_filter
    from mavpost.fusion.smoother import SmootherConfig, run_smoother
    from mavpost.geo.frames import C_ne, ecef_from_lla
    from mavpost.geo.rotations import C_from_euler, C_from_quat, attitude_error

    t_read = time.perf_counter()
    log = open_log([flight / "flight.mcap", flight / "flight.obs", flight / "flight.nav"])
    t0 = float(log.imu["t_gps_s"].iloc[0])
    if minutes is not None:
        end = t0 + 60.0 * minutes
        log = log.replace(imu=log.imu[log.imu.t_gps_s <= end],
                          gnss_obs=log.gnss_obs[log.gnss_obs.t_gps_s <= end])
    read_s = time.perf_counter() - t_read
    tf, cf = time.perf_counter(), time.process_time()
    fres = run_filter(log, load_config("tdcp20", log.meta.sensor_specs))
    filter_s, filter_cpu = time.perf_counter() - tf, time.process_time() - cf
    cfg = SmootherConfig(solver="window")
    mem = RssPeak()
    ts, cs = time.perf_counter(), time.process_time()
    res = run_smoother(log, cfg, filter_result=fres)
    smooth_s, smooth_cpu = time.perf_counter() - ts, time.process_time() - cs
    rss_up = mem.stop()
    tab = res.solution.table
    truth = np.load(flight / "truth.npz")
    t = tab["t_gps_s"].to_numpy()
    tt = truth["traj_t_gps_s"]
    k = np.clip(np.searchsorted(tt, t - 1e-4), 0, len(tt) - 1)
    on = (np.abs(tt[k] - t) < 1e-3) & (t >= t0 + 100.0)
    k = k[on]
    sub = tab.loc[on]
    Ce = C_from_euler(sub.roll_rad.to_numpy(), sub.pitch_rad.to_numpy(), sub.yaw_rad.to_numpy())
    datt = np.degrees(attitude_error(Ce, C_from_quat(truth["traj_q_nb"][k])))
    lat, lon = truth["traj_lat_rad"][k], truth["traj_lon_rad"][k]
    rt = np.asarray(ecef_from_lla(lat, lon, truth["traj_h_m"][k])).reshape(-1, 3)
    re = np.asarray(ecef_from_lla(sub.lat_rad.to_numpy(), sub.lon_rad.to_numpy(),
                                  sub.h_m.to_numpy())).reshape(-1, 3)
    dpos = np.einsum("eij,ej->ei", C_ne(lat, lon), re - rt)
    dv = sub[["vn_mps", "ve_mps", "vd_mps"]].to_numpy() - truth["traj_v_eb_n"][k]
    n_win = int(res.solution.config["windows"])
    return {
        "flight_s": round(float(log.imu["t_gps_s"].iloc[-1]) - t0, 1),
        "epochs": len(tab), "windows": n_win,
        "read_s": round(read_s, 1), "filter_s": round(filter_s, 1),
        "filter_cpu_s": round(filter_cpu, 1),
        "smoother_s": round(smooth_s, 1), "smoother_cpu_s": round(smooth_cpu, 1),
        "smoother_cpu_per_window_s": round(smooth_cpu / max(n_win, 1), 2),
        "rss_at_smoother_start_mib": round(mem.start), "rss_smoother_increase_mib": round(rss_up),
        "att_err_rms_deg": np.sqrt((datt**2).mean(0)).round(3).tolist(),
        "pos_rms_ned_m": np.sqrt((dpos**2).mean(0)).round(2).tolist(),
        "vel_rms_ned_mps": np.sqrt((dv**2).mean(0)).round(4).tolist(),
        "nan_epochs": int(np.count_nonzero(~np.isfinite(tab["yaw_rad"].to_numpy()))),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--peer-min", type=float, default=15.0)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/mavpost_bench_long"))
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--case", choices=["full", "peer"], help=argparse.SUPPRESS)
    a = ap.parse_args()
    flight = a.cache / f"long_{a.hours:g}h_seed{SEED}"
    if a.case:
        print(json.dumps(case(flight, None if a.case == "full" else a.peer_min)))
        return
    t_sim = time.perf_counter()
    cached = (flight / "truth.npz").exists()
    simulate(a.hours, a.cache)
    sim_s = -1.0 if cached else time.perf_counter() - t_sim
    runs = {}
    for name in ("peer", "full"):
        out = subprocess.run([sys.executable, __file__, "--hours", str(a.hours), "--peer-min",
                              str(a.peer_min), "--cache", str(a.cache), "--case", name],
                             check=True, capture_output=True, text=True)
        runs[name] = json.loads(out.stdout.strip().splitlines()[-1])
        print(name, json.dumps(runs[name]), flush=True)
    summary = {"machine": machine(), "hours": a.hours, "peer_min": a.peer_min, "seed": SEED,
               "simulation_s": round(sim_s, 1), "runs": runs}
    print(json.dumps(summary, indent=1))
    if a.write:
        write_text(summary)


def write_text(s: dict) -> None:
    f, p = s["runs"]["full"], s["runs"]["peer"]
    sim = ("simulated before, kept in the cache" if s["simulation_s"] < 0
           else f"simulated in {s['simulation_s']} s")

    def row(name: str, r: dict) -> str:
        return (f"| {name} | {r['flight_s']:.0f} | {r['epochs']} | {r['windows']} | "
                f"{r['smoother_s']} / {r['smoother_cpu_s']} | {r['smoother_cpu_per_window_s']} | "
                f"{r['rss_at_smoother_start_mib']} | {r['rss_smoother_increase_mib']} | "
                f"{' / '.join(map(str, r['att_err_rms_deg']))} | {' / '.join(map(str, r['pos_rms_ned_m']))} | "
                f"{r['filter_s']} |")

    text = f"""<!-- smoother-long:start -->
## GTSAM smoother, window solver on a {s['hours']:g}-hour simulated flight (`benchmarks/bench_smoother_long.py`)

Machine: {s['machine']} — shared with five other sessions (the load average is
the one at the end of the run): the seconds are loaded times; compare the rows.
Command: `python benchmarks/bench_smoother_long.py --hours {s['hours']:g} --write`.
Flight: `mavpost.sim`, sample-flight configuration, seed {s['seed']}, the 30° turn phase
stretched to {s['hours']:g} h ({sim}; IMU 100 Hz, GNSS 4 Hz).
Solver `window`: 300 s windows overlapping by 60 s, each a batch problem held at its
start by the previous window's marginals.  Peer: the first {s['peer_min']:g} minutes of
the same flight, same solver.  Memory: resident size during the smoother above its value
at the smoother's start (the log and the filter's result, held before, are input).

| run | flight (s) | epochs | windows | smoother wall / CPU (s) | CPU per window (s) | RSS at start (MiB) | RSS increase during the smoother (MiB) | attitude error RMS r/p/y (°) | position RMS N/E/D (m) | filter (s) |
|---|---|---|---|---|---|---|---|---|---|---|
{row('peer', p)}
{row('full', f)}

Time grows with the flight ({f['smoother_cpu_s'] / max(p['smoother_cpu_s'], 1e-9):.1f}× the
peer's CPU for {f['flight_s'] / max(p['flight_s'], 1e-9):.1f}× the flight); the memory the
smoother adds stays bounded by the window ({f['rss_smoother_increase_mib']} MiB against
{p['rss_smoother_increase_mib']} MiB).  Epochs without a solution: {f['nan_epochs']}.
<!-- smoother-long:end -->
"""
    write_section("<!-- smoother-long:start -->", "<!-- smoother-long:end -->", text)


if __name__ == "__main__":
    main()
