"""Speed of the filter's compiled inertial loop (strapdown + 20-state covariance).

Runs :func:`mavpost.fusion.errormodel.propagate` over one simulated hour of 100 Hz IMU
samples (360 000, a level flight at 25 m/s with a slow turn) with the 27×27 covariance
of the 20-state filter plus its clone, and the bare compiled strapdown over the same
samples as the peer in the same process (the house rule: ratios, not absolute times, on
a shared machine).  Reports samples per second, the ratio and the memory of the output
arrays.  The per-epoch GNSS updates run in Python and are not in this figure (see the
accuracy benchmark's run times).

    python benchmarks/bench_filter_speed.py [--write]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from benchmarks._common import machine, write_section
from mavpost.fusion import errormodel as em
from mavpost.fusion.states import StateLayout
from mavpost.ins import strapdown as sd


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--hours", type=float, default=1.0)
    args = ap.parse_args()
    n = int(args.hours * 3600 * 100)
    t = 1.4e9 + 0.01 * np.arange(1, n + 1)
    w = np.zeros((n, 3))
    w[:, 2] = math.radians(3.0)
    f = np.zeros((n, 3))
    f[:, 2] = -9.81
    f[:, 1] = 25.0 * math.radians(3.0)
    lay = StateLayout(20)
    rows, cols = em.sparsity(lay)
    qd = np.full(lay.n, 1e-6)
    x0 = sd.NavState.from_euler(1.4e9, math.radians(52.3), math.radians(10.5), 100.0,
                                [25.0, 0.0, 0.0], 0.0, 0.0, 0.0).to_array()
    out_nav = np.empty((n, sd.NX))
    out_sig = np.empty((n, lay.n))
    out_sens = np.empty((n, 11))

    def run_filter_loop() -> float:
        P = np.eye(lay.n_aug) * 1e-2
        x, sens = x0.copy(), np.zeros(11)
        t0 = time.perf_counter()
        em.propagate(x, sens, P, t, w, f, 0, n, 1.4e9, rows, cols, lay.n, qd, True,
                     np.array([1e-5, 1e-5]), out_nav, out_sig, out_sens, np.eye(lay.n), False, 0.25)
        return time.perf_counter() - t0

    def run_strapdown() -> float:
        t0 = time.perf_counter()
        sd._mechanise_kernel(t, w, f, 1.4e9, x0)
        return time.perf_counter() - t0

    em.propagate(x0.copy(), np.zeros(11), np.eye(lay.n_aug), t[:10], w[:10], f[:10], 0, 10,
                 1.4e9, rows, cols, lay.n, qd, True, np.zeros(2), out_nav, out_sig, out_sens,
                 np.eye(lay.n), False, 0.25)
    sd._mechanise_kernel(t[:10], w[:10], f[:10], 1.4e9, x0)  # compile
    tf = min(run_filter_loop() for _ in range(2))
    ts = min(run_strapdown() for _ in range(2))
    mem_mb = (out_nav.nbytes + out_sig.nbytes + out_sens.nbytes) / 1e6
    text = "\n".join([
        "<!-- fusion-speed:start -->",
        "## Filter inertial loop speed (`benchmarks/bench_filter_speed.py`)", "",
        f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_filter_speed.py --write`.", "",
        f"{n} IMU samples (one hour at 100 Hz), 20 states + 7 clone states:", "",
        "| loop | time s | samples/s |", "|---|---|---|",
        f"| strapdown + F + Φ P Φᵀ + Q (propagate) | {tf:.2f} | {n / tf:,.0f} |",
        f"| strapdown alone (peer) | {ts:.2f} | {n / ts:,.0f} |", "",
        f"Covariance cost: {tf / ts:.1f}× the bare strapdown.  Output arrays (state, 1σ, "
        f"sensor states per sample): {mem_mb:.0f} MB.  The GNSS updates (4 Hz) run per "
        "epoch in Python and are measured by the accuracy benchmark's run times.",
        "<!-- fusion-speed:end -->"])
    print(text)
    if args.write:
        write_section("<!-- fusion-speed:start -->", "<!-- fusion-speed:end -->", text)


if __name__ == "__main__":
    main()
