"""Benchmark: one per-epoch call of each GNSS measurement model (µs per satellite).

The filter and the smoother call the models of :mod:`mavpost.gnss.models` once per epoch
(pseudorange, Doppler) or interval (TDCP).  This script builds the corrected table of the
NYA1 day (GPS + Galileo, 30 s) once, then times, over every epoch:

* the Python wrappers (``pseudorange_model`` …: slicing the epoch's rows + kernel + H/R
  assembly) — what a Python filter loop pays;
* the numba kernels alone on the same rows (what a compiled loop pays per call), and a
  compiled loop over all epochs calling the kernel (no Python in between).

Timing: ``time.perf_counter``, best of ``--repeat`` passes over all epochs.

Usage::

    python benchmarks/bench_gnss_models.py [--repeat 3] [--write]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from _common import machine, write_section
from numba import njit

from mavpost.formats.registry import open_log
from mavpost.gnss import models
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.pipeline import gnss_measurements

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
NYA1 = DATA / "igs_nya1_2024124"
FILES = [NYA1 / "NYA100NOR_S_20241240000_01D_30S_MO.crx.gz",
         NYA1 / "NYA100NOR_S_20241240000_01D_GN.rnx.gz",
         NYA1 / "NYA100NOR_S_20241240000_01D_EN.rnx.gz"]


@njit(cache=True)
def _all_epochs(start: np.ndarray, idx: np.ndarray, r_s: np.ndarray, dts: np.ndarray,
                delay: np.ndarray, r_a: np.ndarray) -> float:
    """A compiled loop: one pseudorange-kernel call per epoch (as a numba filter would)."""
    acc = 0.0
    for e in range(start.size - 1):
        i = idx[start[e]:start[e + 1]]
        n = i.size
        if n == 0:
            continue
        ra = np.empty((n, 3))
        for k in range(n):
            ra[k] = r_a
        z, _ = models.pseudorange_kernel(ra, np.zeros(n), r_s[i], dts[i], delay[i])
        acc += z[0]
    return acc


def best(fn, repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    args = ap.parse_args()
    log = open_log(FILES)
    tab = gnss_measurements(log, GnssModelConfig(systems=("G", "E")))
    r = np.nanmedian(tab.r_rx_e_m, axis=0)
    clk = np.zeros(2)
    epochs = [e for e in range(tab.n_epochs) if tab.pr_start[e + 1] > tab.pr_start[e]]
    n_pr = int(tab.pr_idx.size)
    n_dop = int(tab.dop_idx.size)
    assert tab.iv is not None
    n_iv = int(tab.iv.z_m.size)
    # warm-up (compile / load the kernels)
    models.pseudorange_model(r, clk, tab.pseudorange_rows(epochs[0]))
    models.doppler_model(r, np.zeros(3), 0.0, tab.doppler_rows(epochs[0]))
    models.tdcp_model(r, r, 0.0, tab.tdcp_rows(epochs[1]))

    def pr() -> None:
        for e in epochs:
            models.pseudorange_model(r, clk, tab.pseudorange_rows(e))

    def dop() -> None:
        for e in epochs:
            models.doppler_model(r, np.zeros(3), 0.0, tab.doppler_rows(e))

    def tdcp() -> None:
        for e in epochs:
            models.tdcp_model(r, r, 0.0, tab.tdcp_rows(e))

    rows = [tab.pseudorange_rows(e) for e in epochs]
    ra = [np.tile(r, (x.pr_m.size, 1)) for x in rows]

    def kern() -> None:
        for x, a in zip(rows, ra, strict=True):
            models.pseudorange_kernel(a, np.zeros(x.pr_m.size), x.r_s_e_m, x.dts_m, x.delay_m)

    delay = tab.iono_m + tab.tropo_m
    r_s = np.ascontiguousarray(np.nan_to_num(tab.r_s_e_m))
    dts = np.nan_to_num(tab.dts_code_m)

    def loop() -> None:
        _all_epochs(tab.pr_start, tab.pr_idx, r_s, dts, delay, r)

    loop()
    res = {
        "pseudorange_model": best(pr, args.repeat) / n_pr * 1e6,
        "doppler_model": best(dop, args.repeat) / n_dop * 1e6,
        "tdcp_model": best(tdcp, args.repeat) / n_iv * 1e6,
        "pseudorange_kernel (from Python)": best(kern, args.repeat) / n_pr * 1e6,
        "pseudorange_kernel (compiled loop)": best(loop, args.repeat) / n_pr * 1e6,
    }
    per_call = {k: v * n_pr / len(epochs) for k, v in res.items()}
    lines = [
        "<!-- gnss-models:start -->",
        "## GNSS per-epoch measurement models (`benchmarks/bench_gnss_models.py`)",
        "",
        f"Machine: {machine()}.  ",
        f"Command: `python benchmarks/bench_gnss_models.py --repeat {args.repeat} --write` "
        "(timings under load from other sessions on the shared cores).",
        "",
        f"NYA1 2024-05-03, G+E, {len(epochs)} epochs, {n_pr / len(epochs):.1f} pseudoranges "
        f"per epoch ({n_pr} rows, {n_dop} Doppler, {n_iv} TDCP), best of {args.repeat}:",
        "",
        "| call | µs per satellite | µs per epoch call |",
        "|---|---|---|",
    ]
    for k, v in res.items():
        lines.append(f"| `{k}` | {v:.2f} | {per_call[k]:.1f} |")
    lines += ["", "The wrappers include slicing the epoch's rows out of the table and building "
              "H and R; a compiled filter loop calls the kernels on the precomputed slices "
              "(`pr_start`/`pr_idx`) without Python in between.", "<!-- gnss-models:end -->"]
    text = "\n".join(lines)
    print(text)
    if args.write:
        write_section("<!-- gnss-models:start -->", "<!-- gnss-models:end -->", text)


if __name__ == "__main__":
    main()
