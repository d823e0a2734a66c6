"""Benchmark: broadcast satellite states and single-point positioning, accuracy and time.

1. GPS satellite position/velocity/clock from the NYA1 navigation file against RTKLIB's
   1,536 ``satpos`` rows (evaluation at the given time, no light time, no Sagnac, clock
   with the relativistic term and without TGD, nearest-toe selection).
2. SPP over the full NYA1 day (2880 epochs; GPS L1 C/A, Klobuchar, Saastamoinen, mask
   10°): 3-D RMS against the IGS SINEX coordinate, epoch-by-epoch difference to RTKLIB
   ``rnx2rtkp`` (its .pos file), with RTKLIB's tropospheric mapping (1/sin el) and with
   mavpost's default (Niell).  Time of read + SPP (+ velocity), best of N in this
   process and once in a fresh process (imports, numba cache and all).
3. ESBC (EPN, 2020-06-25, header coordinate, ~dm truth), GPS and G+E+C, and the RTKLIB
   GEONET station 3040 (1 h, RINEX 2).

Timing: ``time.perf_counter``; the fresh-process run is a subprocess.

Usage::

    python benchmarks/bench_gnss_spp.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from _common import machine

from mavpost.formats.registry import open_log
from mavpost.formats.rinex import read_nav
from mavpost.formats.rtklib_pos import read_pos
from mavpost.geo.frames import ned_from_ecef
from mavpost.geo.time import from_week_tow
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.ephemeris import sat_pos_vel_clk, select_ephemeris
from mavpost.gnss.pipeline import GnssConfig, gnss_solution
from mavpost.gnss.spp import SppConfig, SppFlag, SppResult, spp_log
from mavpost.log import FlightLog

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
NYA1 = DATA / "igs_nya1_2024124"
NYA1_OBS = NYA1 / "NYA100NOR_S_20241240000_01D_30S_MO.crx.gz"
NYA1_NAV = NYA1 / "NYA100NOR_S_20241240000_01D_GN.rnx.gz"
NYA1_SINEX = np.array([1202433.7713, 252632.3291, 6237772.6456])
ESBC = DATA / "epn_esbc_2020177"
ESBC_HDR = np.array([3582105.2910, 532589.7313, 5232754.8054])
GEONET = DATA / "rtklib_geonet_0759_3040"
TRUTH_3040 = np.array([-3978241.958, 3382840.234, 3649900.853])

RTKLIB_LIKE = SppConfig(model=GnssModelConfig(tropo_mapping="sin"))
"""RTKLIB rnx2rtkp single mode models: Saastamoinen with 1/sin(el) mapping (the default)."""
NIELL = SppConfig(model=GnssModelConfig(tropo_mapping="niell"))
"""The same with the Niell mapping functions instead."""

_FRESH = r"""
import json, sys, time
t0 = time.perf_counter()
from mavpost.formats.registry import open_log
from mavpost.gnss.spp import SppConfig, spp_log
t1 = time.perf_counter()
log = open_log(sys.argv[1:3])
t2 = time.perf_counter()
res = spp_log(log, SppConfig())
t3 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "read_s": t2 - t1, "spp_s": t3 - t2}))
"""


def satpos_vs_rtklib() -> dict[str, float]:
    eph = read_nav(NYA1_NAV).ephemeris
    assert eph is not None
    ref = pd.read_csv(NYA1 / "rtklib_reference" / "nya1_gps_satpos_rtklib.csv")
    t = from_week_tow(ref["week"].to_numpy(), ref["tow_s"].to_numpy())
    sat = np.array([f"G{p:02d}" for p in ref["prn"]])
    t0 = time.perf_counter()
    rows = select_ephemeris(eph, sat, t)
    s = sat_pos_vel_clk(eph, rows, t)
    dt = time.perf_counter() - t0
    dp = np.linalg.norm(s.r_e_m - ref[["x_m", "y_m", "z_m"]].to_numpy(), axis=1)
    dv = np.linalg.norm(s.v_e_mps - ref[["vx_mps", "vy_mps", "vz_mps"]].to_numpy(), axis=1)
    dc = np.abs(s.clk_s - ref["clk_s"].to_numpy())
    dd = np.abs(s.clk_drift_sps - ref["clkdrift_sps"].to_numpy())
    return {"rows": len(ref), "missing": int((rows < 0).sum()), "max_pos_m": float(dp.max()),
            "max_vel_mps": float(dv.max()), "max_clk_ns": float(dc.max() * 1e9),
            "max_drift_sps": float(dd.max()), "time_ms": dt * 1e3}


def stats(res: SppResult, truth: np.ndarray) -> dict[str, float]:
    ok = res.ok
    ned = ned_from_ecef(res.r_e_m[ok], truth)
    return {"epochs": len(res), "solutions": int(ok.sum()),
            "rms3d_m": float(np.sqrt(np.mean(np.sum(ned**2, axis=1)))),
            "rms_h_m": float(np.sqrt(np.mean(np.sum(ned[:, :2] ** 2, axis=1)))),
            "rms_v_m": float(np.sqrt(np.mean(ned[:, 2] ** 2))),
            "mean_n": float(ned[:, 0].mean()), "mean_e": float(ned[:, 1].mean()),
            "mean_u": float(-ned[:, 2].mean()),
            "median_nsat": float(np.median(res.n_sat[ok])),
            "raim_epochs": int(((res.flags & SppFlag.EXCLUDED) > 0).sum())}


def rtklib_pos() -> np.ndarray:
    """(N, 3) ECEF positions of RTKLIB's SPP of the day, m."""
    return read_pos(NYA1 / "rtklib_reference" / "nya1_spp_gps_rtklib.pos").r_eb_e()


def timed(fn, repeat: int):  # type: ignore[no-untyped-def]
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def nya1(repeat: int) -> dict[str, object]:
    paths = [NYA1_OBS, NYA1_NAV]
    log, t_read = timed(lambda: open_log(paths), repeat)
    assert isinstance(log, FlightLog)
    res, t_spp = timed(lambda: spp_log(log, RTKLIB_LIKE), repeat)
    res_niell, t_spp_niell = timed(lambda: spp_log(log, NIELL), repeat)
    sol_tdcp, t_tdcp = timed(lambda: gnss_solution(log, GnssConfig(spp=RTKLIB_LIKE)), repeat)
    sol_dop, t_dop = timed(lambda: gnss_solution(
        log, GnssConfig(spp=RTKLIB_LIKE, velocity="doppler")), repeat)
    rt = rtklib_pos()
    d = np.linalg.norm(res.r_e_m - rt, axis=1)
    e_rt = ned_from_ecef(rt, NYA1_SINEX)
    fresh = subprocess.run([sys.executable, "-c", _FRESH, str(NYA1_OBS), str(NYA1_NAV)],
                           check=True, capture_output=True, text=True, cwd=ROOT)
    vel = {}
    for name, sol in (("tdcp", sol_tdcp), ("doppler", sol_dop)):
        v = sol.table[["vn_mps", "ve_mps", "vd_mps"]].to_numpy()
        vel[name] = {"n": int(np.isfinite(v).all(axis=1).sum()),
                     "rms_h_mps": float(np.sqrt(np.nanmean(np.sum(v[:, :2] ** 2, axis=1)))),
                     "rms_v_mps": float(np.sqrt(np.nanmean(v[:, 2] ** 2)))}
    return {
        "rtklib_like": stats(res, NYA1_SINEX), "niell": stats(res_niell, NYA1_SINEX),
        "rtklib_own_rms3d_m": float(np.sqrt(np.mean(np.sum(e_rt**2, axis=1)))),
        "vs_rtklib_m": {"median": float(np.median(d)), "p95": float(np.percentile(d, 95)),
                        "max": float(d.max())},
        "time_s": {"read": t_read, "spp": t_spp, "spp_niell": t_spp_niell,
                   "spp_tdcp_pipeline": t_tdcp, "spp_doppler_pipeline": t_dop,
                   "read_plus_spp": t_read + t_spp,
                   "read_plus_spp_tdcp": t_read + t_tdcp,
                   "fresh_process": json.loads(fresh.stdout.strip().splitlines()[-1])},
        "velocity_static": vel,
    }


def others() -> dict[str, object]:
    out: dict[str, object] = {}
    log = open_log([ESBC / "ESBC00DNK_R_20201770000_01D_30S_MO.crx.gz",
                    ESBC / "ESBC00DNK_R_20201770000_01D_MN.rnx.gz"])
    for sy in (("G",), ("E",), ("C",), ("G", "E", "C")):
        for name, cfg in (
                ("rtklib_like", SppConfig(model=GnssModelConfig(systems=sy, tropo_mapping="sin"))),
                ("niell", SppConfig(model=GnssModelConfig(systems=sy, tropo_mapping="niell")))):
            res = spp_log(log, cfg)
            out[f"esbc_{''.join(sy)}_{name}"] = stats(res, ESBC_HDR)
            if sy == ("C",) and name == "niell":  # the BeiDou GEO C05 on real data
                r = res.residuals[res.residuals["used"]]
                rms = r.groupby("sat")["resid_m"].apply(lambda v: float(np.sqrt(np.mean(v**2))))
                geo = r[r["sat"] == "C05"]
                out["esbc_C05_geo"] = {"epochs_used": len(geo),
                                       "mean_el_deg": float(np.rad2deg(geo["el_rad"].mean())),
                                       "resid_rms_m": float(rms.get("C05", np.nan)),
                                       "other_sats_resid_rms_m": [float(rms.drop("C05").min()),
                                                                  float(rms.drop("C05").max())]}
    log = open_log([GEONET / "30400920.05o", GEONET / "30400920.05n"])
    out["3040_G_rtklib_like"] = stats(spp_log(log, RTKLIB_LIKE), TRUTH_3040)
    out["3040_G_niell"] = stats(spp_log(log, NIELL), TRUTH_3040)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    result = {"machine": machine(), "satpos_vs_rtklib": satpos_vs_rtklib(),
              "nya1": nya1(args.repeat), "others": others()}
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
