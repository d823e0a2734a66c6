"""Benchmark: GNSS velocity from TDCP and Doppler, cycle slips, on real data.

* Static stations (true velocity 0) over whole days at 30 s, GPS L1 C/A phase:
  IGS NYA1 2024-05-03 (Trimble NETR9), EPN ESBC 2020-06-25 (Septentrio PolaRx5), and
  the GEONET 3040 hour (2005, no Doppler).  RMS per axis N, E, U; slips flagged (by
  test) and how many of those had the receiver's LLI set; TDCP residual exclusions.
* The handheld walk (u-blox, 4 Hz, ephemeris decoded from the log's own SFRBX; G+E):
  TDCP and Doppler velocity against the receiver's RTK track (``gnss_1730_sf.pos``):
  its velocity columns, and the velocity implied by its position differences over the
  same interval (what TDCP measures).

Run from the repository root:

    python benchmarks/bench_gnss_velocity.py            # print the results section
    python benchmarks/bench_gnss_velocity.py --write    # and replace it in RESULTS.md

Data come from the shared data folder (``MAVPOST_SHARED_DATA`` or ../shared/data).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import machine, write_section

from mavpost.formats import ubx
from mavpost.formats.rinex_nav import read_nav
from mavpost.formats.rinex_obs import read_obs
from mavpost.formats.rtklib_pos import read_pos
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.slips import SlipReason, detect_slips
from mavpost.gnss.spp import SppConfig, spp
from mavpost.gnss.tdcp import VelocityConfig, velocity_doppler, velocity_tdcp
from mavpost.log import LLI_LOSS_OF_LOCK

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
START, END = "<!-- gnss-velocity:start -->", "<!-- gnss-velocity:end -->"

STATIONS = {
    "NYA1 2024-05-03": (
        "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_30S_MO.crx.gz",
        "igs_nya1_2024124/NYA100NOR_S_20241240000_01D_GN.rnx.gz",
        (1202433.7713, 252632.3291, 6237772.6456)),  # IGS SINEX (2010; ~0.5 m)
    "ESBC 2020-06-25": (
        "epn_esbc_2020177/ESBC00DNK_R_20201770000_01D_30S_MO.crx.gz",
        "epn_esbc_2020177/ESBC00DNK_R_20201770000_01D_MN.rnx.gz",
        None),  # header APPROX (dm)
    "3040 2005-04-02 (1 h)": (
        "rtklib_geonet_0759_3040/30400920.05o",
        "rtklib_geonet_0759_3040/30400920.05n",
        (-3978241.958, 3382840.234, 3649900.853)),
}


def _timed(f: Any, *a: Any, **k: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = f(*a, **k)
    return out, time.perf_counter() - t0


def _rms(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.nanmean(v**2, axis=0))


def _neu(v_ned: np.ndarray) -> np.ndarray:
    return v_ned * np.array([1.0, 1.0, -1.0])


def static_station(name: str, obs_rel: str, nav_rel: str,
                   r_true: tuple[float, float, float] | None) -> dict[str, Any]:
    lg, t_read = _timed(read_obs, DATA / obs_rel)
    nav = read_nav(DATA / nav_rel)
    obs = lg.gnss_obs
    assert obs is not None and nav.ephemeris is not None
    obs = obs[obs["sat"].str[0] == "G"].reset_index(drop=True)
    r0 = np.asarray(r_true if r_true is not None else lg.meta.approx_r_e_m, dtype=float)
    slips, t_slip = _timed(detect_slips, obs)
    res, t_tdcp = _timed(velocity_tdcp, obs, nav.ephemeris, r0, iono=nav.iono, slips=slips)
    has_dop = bool(np.isfinite(obs["dop_hz"]).any())
    dop = None
    t_dop = float("nan")
    if has_dop:
        dop, t_dop = _timed(velocity_doppler, obs, nav.ephemeris, r0)
    lli = (obs["lli"].to_numpy() & LLI_LOSS_OF_LOCK) != 0
    l1 = (obs["signal"] == "1C").to_numpy()
    excl = res.residuals[res.residuals["excluded"]]
    v = _neu(res.v_n_mps[res.ok])
    out: dict[str, Any] = {
        "name": name, "epochs": int(obs["t_gps_s"].nunique()), "intervals": len(res),
        "ok": int(res.ok.sum()), "rms": _rms(v), "mean": np.mean(v, axis=0),
        "p99": np.percentile(np.abs(v), 99, axis=0), "n_used": float(np.mean(res.n_used)),
        "sigma0": float(np.nanmedian(res.sigma0)),
        "t_read": t_read, "t_slip": t_slip, "t_tdcp": t_tdcp, "t_dop": t_dop,
        "tested": int(slips.tested.sum()), "tested_l1": int((slips.tested & l1).sum()),
        "flagged": int(slips.slip.sum()), "flagged_lli": int((slips.slip & lli).sum()),
        "flagged_l1": int((slips.slip & l1).sum()),
        "flagged_l1_lli": int((slips.slip & l1 & lli).sum()),
        "by_reason": {r.name: int(((slips.reasons & r) != 0).sum()) for r in SlipReason
                      if r is not SlipReason.TDCP_RESIDUAL},
        "tdcp_excluded": len(excl),
        "tdcp_excluded_lli": int(lli[excl["row"].to_numpy()].sum()),
        "clock_jumps": len(slips.clock_jumps),
        "tdcp_clock_jumps": int((res.clock_jump_ms != 0).sum()),
    }
    if dop is not None:
        out["dop_rms"] = _rms(_neu(dop.v_n_mps[dop.ok]))
        out["dop_ok"] = int(dop.ok.sum())
    return out


def _pos_track(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The RTKLIB track: times, ECEF positions, quality Q and velocity north/east/up."""
    sol = read_pos(path)
    tab = sol.table
    r = sol.r_eb_e()
    v_neu = np.column_stack([tab["vn_mps"], tab["ve_mps"], -tab["vd_mps"]])
    return tab["t_gps_s"].to_numpy(), r, tab["rtklib_q"].to_numpy(), v_neu


def walk() -> dict[str, Any]:
    lg, t_read = _timed(ubx.read, DATA / "gnss_imu_walk_0827/gnss_1730.ubx")
    obs, eph = lg.gnss_obs, lg.ephemeris
    assert obs is not None and eph is not None
    model = GnssModelConfig(systems=("G", "E"), iono="none")
    scfg = SppConfig(model=model)
    first = spp(obs, eph, lg.iono, scfg)
    sp = spp(obs, eph, lg.iono, scfg, r0_e_m=np.nanmedian(first.r_e_m[first.ok], axis=0))
    cfg = VelocityConfig(model=model)
    slips = detect_slips(obs)
    res, t_tdcp = _timed(velocity_tdcp, obs, eph, sp.r_e_m, cfg, t_pos_gps_s=sp.t_gps_s,
                         rcv_clk_s=sp.clk_s[:, 0], slips=slips)
    dop = velocity_doppler(obs, eph, sp.r_e_m, cfg, t_pos_gps_s=sp.t_gps_s,
                           rcv_clk_s=sp.clk_s[:, 0])
    t, r, q, v_neu = _pos_track(DATA / "gnss_imu_walk_0827/gnss_1730_sf.pos")

    def at(tq: np.ndarray, x: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(tq, t, x[:, j]) for j in range(x.shape[1])], axis=1)

    v_pos = _neu(np.einsum("kij,kj->ki", res.C_ne, (at(res.t1_gps_s, r) - at(res.t0_gps_s, r))
                           / (res.t1_gps_s - res.t0_gps_s)[:, None]))
    v_col = at(res.t_gps_s, v_neu)
    fixed = np.interp(res.t_gps_s, t, q) < 1.01
    v = _neu(res.v_n_mps)
    ok = res.ok
    lli = (obs["lli"].to_numpy() & LLI_LOSS_OF_LOCK) != 0
    return {
        "epochs": int(obs["t_gps_s"].nunique()), "intervals": len(res), "ok": int(ok.sum()),
        "fixed": int((ok & fixed).sum()), "n_used": float(np.mean(res.n_used[ok])),
        "sats_eph": int(eph["sat"].nunique()),
        "rms_poscol_all": _rms(v[ok] - v_col[ok]), "rms_posdiff_all": _rms(v[ok] - v_pos[ok]),
        "rms_posdiff_fixed": _rms(v[ok & fixed] - v_pos[ok & fixed]),
        "rms_poscol_fixed": _rms(v[ok & fixed] - v_col[ok & fixed]),
        "ref_col_vs_posdiff": _rms(v_col - v_pos),
        "dop_rms_col": _rms(_neu(dop.v_n_mps[dop.ok]) - at(dop.t_gps_s, v_neu)[dop.ok]),
        "speed_med": float(np.median(np.linalg.norm(v_col[:, :2], axis=1))),
        "t_read": t_read, "t_tdcp": t_tdcp, "spp_ok": int(sp.ok.sum()),
        "flagged": int(slips.slip.sum()), "flagged_lli": int((slips.slip & lli).sum()),
        "tested": int(slips.tested.sum()),
        "tdcp_excluded": int(res.residuals["excluded"].sum()),
    }


def _mm(v: np.ndarray) -> str:
    return " / ".join(f"{1e3 * x:.2f}" for x in v)


def _cm(v: np.ndarray) -> str:
    return " / ".join(f"{1e2 * x:.1f}" for x in v)


def section(stations: list[dict[str, Any]], w: dict[str, Any]) -> str:
    lines = [
        START,
        "## GNSS velocity: TDCP, Doppler, cycle slips (`benchmarks/bench_gnss_velocity.py`)",
        "",
        f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_gnss_velocity.py --write` (from the repository root).",
        "",
        "### Static stations, GPS L1 C/A phase, 30 s intervals (true velocity 0)",
        "",
        "| station | intervals ok | TDCP RMS N / E / U mm/s | TDCP mean N / E / U mm/s "
        "| TDCP 99 % N / E / U mm/s | Doppler RMS N / E / U mm/s | sats used | σ₀ |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in stations:
        d = _mm(s["dop_rms"]) if "dop_rms" in s else "no Doppler"
        lines.append(f"| {s['name']} | {s['ok']} / {s['intervals']} | {_mm(s['rms'])} | "
                     f"{_mm(s['mean'])} | {_mm(s['p99'])} | {d} | {s['n_used']:.1f} | "
                     f"{s['sigma0']:.2f} |")
    lines += [
        "",
        "Slips (all GPS phase signals of the file; a flag = phase not continuous with the "
        "previous epoch): rows tested, rows flagged by the observation tests (of which with "
        "the receiver's LLI set), by test; and the TDCP residual test's exclusions on L1.",
        "",
        "| station | tested | flagged (LLI set) | L1 C/A flagged (LLI set) | LLI / Doppler / "
        "geometry-free | TDCP exclusions (LLI set) | clock jumps (obs / TDCP) |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in stations:
        r = s["by_reason"]
        lines.append(
            f"| {s['name']} | {s['tested']} | {s['flagged']} ({s['flagged_lli']}) | "
            f"{s['flagged_l1']} ({s['flagged_l1_lli']}) of {s['tested_l1']} | {r['LLI']} / "
            f"{r['DOPPLER']} / {r['GEOMETRY_FREE']} | {s['tdcp_excluded']} "
            f"({s['tdcp_excluded_lli']}) | {s['clock_jumps']} / {s['tdcp_clock_jumps']} |")
    lines += [
        "",
        "Timings (s): "
        + "; ".join(f"{s['name']}: read {s['t_read']:.2f}, slips {s['t_slip']:.2f}, "
                    f"TDCP {s['t_tdcp']:.2f}, Doppler {s['t_dop']:.2f}" for s in stations)
        + ".",
        "",
        "### Handheld walk (u-blox, 4 Hz, 134 s, G+E, ephemeris decoded from its own SFRBX)",
        "",
        f"{w['epochs']} epochs, {w['ok']} / {w['intervals']} TDCP intervals ok ({w['fixed']} "
        f"while the RTK reference is fixed), {w['n_used']:.1f} satellites used, "
        f"{w['sats_eph']} satellites with decoded ephemeris; median speed "
        f"{w['speed_med']:.2f} m/s.  SPP positions (G+E, no ionosphere: no GPS page 18 in "
        f"134 s) feed the geometry.  Slips: {w['flagged']} of {w['tested']} rows flagged "
        f"({w['flagged_lli']} with LLI), {w['tdcp_excluded']} TDCP exclusions.",
        "",
        "| TDCP against | RMS N / E / U cm/s |",
        "|---|---|",
        f"| RTK position differences over the interval, fixed epochs | "
        f"{_cm(w['rms_posdiff_fixed'])} |",
        f"| RTK position differences, all epochs | {_cm(w['rms_posdiff_all'])} |",
        f"| RTK velocity columns (vn, ve, vu) at the midpoint, fixed | "
        f"{_cm(w['rms_poscol_fixed'])} |",
        f"| RTK velocity columns, all | {_cm(w['rms_poscol_all'])} |",
        f"| *(reference velocity columns vs its own position differences)* | "
        f"{_cm(w['ref_col_vs_posdiff'])} |",
        f"| Doppler velocity vs RTK velocity columns | {_cm(w['dop_rms_col'])} |",
        "",
        "The reference is the receiver's own real-time RTK (positions printed to 1e-7°, "
        "≈ 1 cm, i.e. ≈ 4 cm/s over 0.25 s); its velocity columns are instantaneous while "
        "TDCP gives the mean over the interval, and walking steps change the velocity within "
        "0.25 s — the last-but-one row shows how far the two reference quantities differ. "
        f"Walk timings: read {w['t_read']:.2f} s, TDCP {w['t_tdcp']:.3f} s.",
        END,
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="replace the section in RESULTS.md")
    args = ap.parse_args()
    stations = [static_station(n, *v) for n, v in STATIONS.items()]
    text = section(stations, walk())
    print(text)
    if args.write:
        write_section(START, END, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
