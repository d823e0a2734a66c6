"""Throughput of the filter's compiled core on a simulated one-hour flight.

One hour of 100 Hz IMU samples (360 000; level flight at 25 m/s in a slow turn) with
GNSS updates at 4 Hz (14 400 epochs, 8 satellites: 8 pseudoranges and 8 TDCP rows per
epoch) through exactly what :func:`mavpost.fusion.filter.run_filter` runs per epoch:
:func:`mavpost.fusion.errormodel.propagate` (strapdown at every sample, 20 + 7 state
covariance once per 0.25 s interval) then :func:`mavpost.fusion.filter.epoch_kernel`
(rows, χ² gate, sequential Joseph updates, closed-loop reset, clone), in the compiled
epoch loop :func:`mavpost.fusion.filter.run_aided_epochs` called in chunks of 200 epochs,
as run_filter does once the heading is known.  The GNSS rows are synthetic (satellites fixed in
ECEF, measurements from the bare strapdown trajectory, so every row passes the gate).
Peer in the same process: the bare compiled strapdown over the same samples (the house
rule: ratios, not absolute times, on a shared machine).  Memory: the per-sample output
arrays and the process's peak resident size.

What this leaves out (measured by the accuracy benchmark's run times and RESULTS.md's
profile of ``process log``): the GNSS preprocessing before the filter (SPP, TDCP
velocity, corrected table) and the solution table at the end.

    python benchmarks/bench_filter_speed.py [--write] [--hours 1] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import time

import numpy as np

from benchmarks._common import machine, write_section
from mavpost.fusion import errormodel as em
from mavpost.fusion import rangebias as rb
from mavpost.fusion.filter import CLONE_IDX, NCLONE_F, run_aided_epochs
from mavpost.fusion.states import StateLayout
from mavpost.geo.frames import ecef_from_lla
from mavpost.gnss.models import range_kernel
from mavpost.ins import strapdown as sd

N_SAT = 8


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each loop (best kept)")
    args = ap.parse_args()
    n = int(args.hours * 3600 * 100)
    t = 1.4e9 + 0.01 * np.arange(1, n + 1)
    w = np.zeros((n, 3))
    w[:, 2] = math.radians(3.0)
    f = np.zeros((n, 3))
    f[:, 2] = -9.81
    f[:, 1] = 25.0 * math.radians(3.0)
    lay = StateLayout(20)
    k_slots = N_SAT + 1
    nb = rb.n_bias(k_slots)
    nst, ob = lay.n, lay.n_aug
    m = ob + nb  # filter states, clone, range-bias states (mavpost.fusion.rangebias)
    rows, cols = em.sparsity(lay)
    qd = np.full(nst, 1e-6)
    x0 = sd.NavState.from_euler(1.4e9, math.radians(52.3), math.radians(10.5), 100.0,
                                [25.0, 0.0, 0.0], 0.0, 0.0, 0.0).to_array()
    out_nav = np.empty((n, sd.NX))
    out_var = np.empty((n, nst))
    out_sens = np.empty((n, 11))
    # GNSS epochs every 25 samples; rows from the bare strapdown trajectory
    ref = sd._mechanise_kernel(t, w, f, 1.4e9, x0)
    ep_i = np.arange(24, n, 25)
    E = ep_i.size
    r_ant = np.asarray(ecef_from_lla(ref[ep_i + 1, 0], ref[ep_i + 1, 1], ref[ep_i + 1, 2]))
    rng = np.random.default_rng(1)
    u = rng.normal(size=(N_SAT, 3))
    u[:, 2] = np.abs(u[:, 2]) + 0.5
    r_s = r_ant[0] + 2.2e7 * u / np.linalg.norm(u, axis=1)[:, None]
    rs_all = np.ascontiguousarray(np.tile(r_s, (E, 1)))
    rho = range_kernel(rs_all, np.repeat(r_ant, N_SAT, axis=0))[0]
    M = E * N_SAT
    z_pr = rho.copy()
    z_td = np.r_[np.zeros(N_SAT), rho[N_SAT:] - rho[:-N_SAT]]
    starts = np.arange(0, M + 1, N_SAT, dtype=np.int64)
    sat = np.tile(np.arange(N_SAT, dtype=np.int64), E)
    zeros_m, ones_m = np.zeros(M), np.ones(M)
    sig_pr, sig_td = np.full(M, 3.0), np.full(M, 0.004)
    empty_i = np.zeros(E + 1, dtype=np.int64)
    noise = np.array([10.83, 1.0, 1.0, 1.0])
    lever = np.zeros(3)
    cap = 3 * M + 16
    bpar = np.array([1800.0, 7200.0, 30.0, 0.25, 1.0])
    pr_iono, pr_slow2 = np.full(M, 3.0), np.full(M, 1.0)
    # the carrier-phase wind-up of every TDCP row: λ and satellite dipole axes
    wu = np.zeros((M, 13))
    wu[:, 0] = 0.19
    wu[:, 1], wu[:, 5], wu[:, 7], wu[:, 11] = 1.0, 1.0, 1.0, 1.0

    def run_core() -> tuple[float, float, int]:
        P = np.eye(m) * 1e-2
        P[nst:ob, :] = P[CLONE_IDX, :]
        P[:, nst:ob] = P[:, CLONE_IDX]
        x, sens = x0.copy(), np.zeros(11)
        dx, uu, clone, w_b = np.zeros(m), np.zeros(m), np.zeros(NCLONE_F), np.zeros(3)
        rec_i = np.zeros((cap, 5), dtype=np.int64)
        rec_f = np.zeros((cap, 3))
        rec_t = np.zeros(cap)
        st = np.zeros((1, m, m))
        phi = np.eye(nst)
        ep = [np.zeros(E), np.zeros(E, dtype=np.int64), np.zeros(E, dtype=np.int64),
              np.zeros(E, dtype=np.int64)]
        ist = np.array([0, 0, 0, -10], dtype=np.int64)
        tst = np.array([1.4e9])
        bias = (ob, k_slots, sat, np.zeros(M, dtype=np.int64), pr_iono, pr_slow2, bpar,
                np.r_[0.25, np.zeros(nb - 1)], np.zeros(nb), np.full(k_slots, -1),
                np.full(k_slots, -1), np.array([math.nan]), np.ones((1, nb)), wu)
        t0, c0 = time.perf_counter(), time.process_time()
        for e in range(0, E, 200):  # chunks, as run_filter (its progress bar)
            run_aided_epochs(
                e, min(e + 200, E), t[ep_i], np.zeros(E, dtype=np.bool_), ist, tst, 0, nst,
                True, x, sens, P, dx, uu, lever, w_b, clone, noise, t, w, f, rows, cols, qd,
                np.zeros(2), out_nav, out_var, out_sens, np.ones(n, dtype=np.int8), phi,
                False, starts, sat, np.zeros(M, dtype=np.int64), ones_m, starts,
                np.arange(M, dtype=np.int64), sat, z_pr, rs_all, zeros_m, zeros_m, sig_pr,
                starts, sat, z_td, rs_all, rs_all, zeros_m, zeros_m, sig_td,
                empty_i, sat[:0], zeros_m[:0], rs_all[:0], rs_all[:0], zeros_m[:0],
                zeros_m[:0], rec_i, rec_f, rec_t, st, st, st[:, 0], st[:, :nst, :nst],
                *ep, *bias)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        return dt, dc, int(rec_i[:int(ist[1]), 2].sum())

    def run_strapdown() -> tuple[float, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        sd._mechanise_kernel(t, w, f, 1.4e9, x0)
        return time.perf_counter() - t0, time.process_time() - c0

    # compile (cached on disk after the first run)
    run_strapdown()
    load0 = os.getloadavg()[0]
    core = [run_core() for _ in range(args.repeat)]
    bare = [run_strapdown() for _ in range(args.repeat)]
    tf, cf, used = min(core)
    ts, cs = min(bare)
    cf, cs = min(c[1] for c in core), min(b[1] for b in bare)
    load = f"{load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end"
    mem_mb = (out_nav.nbytes + out_var.nbytes + out_sens.nbytes) / 1e6
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    text = "\n".join([
        "<!-- fusion-speed:start -->",
        "## Filter core throughput (`benchmarks/bench_filter_speed.py`)", "",
        f"Machine: {machine()}; load average {load} (shared with the other "
        "engineers' jobs: the ratio and the CPU seconds are the figures to trust).  ",
        "Command: `python benchmarks/bench_filter_speed.py --write`.", "",
        f"{n} IMU samples (one hour at 100 Hz), 20 states + 7 clone states + {nb} range-bias "
        f"states ({k_slots} satellite slots), GNSS at 4 Hz "
        f"({E} epochs × {N_SAT} pseudoranges + {N_SAT} TDCP, {used} rows used), best of "
        f"{args.repeat} (wall and CPU seconds of the process, each the best):",
        "", "| loop | wall s | CPU s | IMU samples/s (wall) | IMU samples/s (CPU) |",
        "|---|---|---|---|---|",
        f"| filter core: strapdown + covariance per interval + compiled epoch loop "
        f"| {tf:.2f} | {cf:.2f} | {n / tf:,.0f} | {n / cf:,.0f} |",
        f"| strapdown alone (peer) | {ts:.2f} | {cs:.2f} | {n / ts:,.0f} | {n / cs:,.0f} |",
        "",
        f"Filter core / bare strapdown: {tf / ts:.2f}× the wall time, {cf / cs:.2f}× the CPU "
        "time.  Output arrays (state, "
        f"variances, sensor states per sample): {mem_mb:.0f} MB; peak resident size of the "
        f"benchmark process {peak_mb:.0f} MB.",
        "<!-- fusion-speed:end -->"])
    print(text)
    if args.write:
        write_section("<!-- fusion-speed:start -->", "<!-- fusion-speed:end -->", text)


if __name__ == "__main__":
    main()
