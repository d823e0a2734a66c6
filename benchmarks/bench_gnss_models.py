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
from mavpost.geo.frames import C_ne
from mavpost.geo.rotations import C_from_rotvec
from mavpost.gnss import models, windup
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


@njit(cache=True)
def _tdcp_epochs(start: np.ndarray, rs0: np.ndarray, rs1: np.ndarray, ddts: np.ndarray,
                 ddel: np.ndarray, r_a: np.ndarray) -> float:
    """A compiled loop: one TDCP-kernel call per interval (the peer of the wind-up)."""
    acc = 0.0
    for e in range(start.size - 1):
        a, b = start[e], start[e + 1]
        n = b - a
        if n == 0:
            continue
        ra = np.empty((n, 3))
        for k in range(n):
            ra[k] = r_a
        z, _, _ = models.tdcp_kernel(ra, ra, np.zeros(n), rs0[a:b], rs1[a:b], ddts[a:b],
                                     ddel[a:b])
        acc += z[0]
    return acc


@njit(cache=True)
def _windup_epochs(start: np.ndarray, rs0: np.ndarray, xs0: np.ndarray, ys0: np.ndarray,
                   rs1: np.ndarray, xs1: np.ndarray, ys1: np.ndarray, r_a: np.ndarray,
                   C_ne: np.ndarray, C_nb: np.ndarray) -> float:
    """A compiled loop: the wind-up change of each interval, the attitude turning."""
    acc = 0.0
    c0 = windup.antenna_axes_e(C_ne, C_nb, windup.C_BA_UP)
    for e in range(start.size - 1):
        a, b = start[e], start[e + 1]
        if b == a:
            continue
        c1 = windup.antenna_axes_e(C_ne, C_nb if e % 2 else C_nb.T, windup.C_BA_UP)
        d = windup.windup_change_kernel(r_a, c0, r_a, c1, rs0[a:b], xs0[a:b], ys0[a:b],
                                        rs1[a:b], xs1[a:b], ys1[a:b])
        acc += d[0]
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

    iv = tab.iv
    lat, lon = np.arctan2(r[2], np.hypot(r[0], r[1])), np.arctan2(r[1], r[0])
    c_ne = np.asarray(C_ne(lat, lon)).reshape(3, 3)
    c_nb = np.asarray(C_from_rotvec(np.array([0.5, 0.1, 0.3]))).reshape(3, 3)

    def tdcp_loop() -> None:
        _tdcp_epochs(tab.iv_start, iv.r_s0_e_m, iv.r_s1_e_m, iv.ddts_m, iv.ddelay_m, r)

    def windup_loop() -> None:
        _windup_epochs(tab.iv_start, iv.r_s0_e_m, iv.x_s0_e, iv.y_s0_e, iv.r_s1_e_m,
                       iv.x_s1_e, iv.y_s1_e, r, c_ne, c_nb)

    loop()
    tdcp_loop()
    windup_loop()
    res = {
        "pseudorange_model": best(pr, args.repeat) / n_pr * 1e6,
        "doppler_model": best(dop, args.repeat) / n_dop * 1e6,
        "tdcp_model": best(tdcp, args.repeat) / n_iv * 1e6,
        "pseudorange_kernel (from Python)": best(kern, args.repeat) / n_pr * 1e6,
        "pseudorange_kernel (compiled loop)": best(loop, args.repeat) / n_pr * 1e6,
        "tdcp_kernel (compiled loop)": best(tdcp_loop, args.repeat) / n_iv * 1e6,
        "windup_change_kernel (compiled loop)": best(windup_loop, args.repeat) / n_iv * 1e6,
    }
    n_rows = {k: n_iv if k.startswith(("tdcp", "windup")) else n_dop if k.startswith("dop")
              else n_pr for k in res}
    per_call = {k: v * n_rows[k] / len(epochs) for k, v in res.items()}
    ratio = res["windup_change_kernel (compiled loop)"] / res["tdcp_kernel (compiled loop)"]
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
              "(`pr_start`/`pr_idx`) without Python in between.  The wind-up change "
              "(two attitudes per interval, the satellites' axes from the table) costs "
              f"{ratio:.2f}"
              " × the TDCP kernel on the same rows.", "<!-- gnss-models:end -->"]
    text = "\n".join(lines)
    print(text)
    if args.write:
        write_section("<!-- gnss-models:start -->", "<!-- gnss-models:end -->", text)


if __name__ == "__main__":
    main()
