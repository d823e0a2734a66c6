"""Benchmark: how large is the broadcast ionosphere model's error, measured with L1/L2?

The measurement model gives the residual ionosphere as a share ``iono_frac`` of each
row's Klobuchar delay, one scale error common to the satellites of an epoch
(:class:`mavpost.gnss.config.GnssModelConfig`).  Dual-frequency stations measure the
slant delay itself, so that share can be measured instead of assumed:

* the L1 slant delay from the geometry-free phase (Φ₁λ₁ − Φ₂λ₂)/(γ − 1), levelled per
  continuous arc to the geometry-free code (P₂ − P₁)/(γ − 1) − c·TGD (GPS C1C/C2W;
  γ = (f₁/f₂)²); arcs break at gaps and at jumps of the geometry-free phase > 0.3 m;
* ε = Klobuchar − measured per row, with each satellite's mean over the day removed
  (the C1C − C1W code bias and other constant per-satellite biases; the receiver's
  bias is common to an epoch and drops out with the clock);
* per SPP epoch (the SPP's own rows and weights) the position error ε alone causes,
  K ε with K = N⁻¹ Hᵀ W, against the projection K a of a common scale error a = I_klob:
  the share that gives the same vertical error is std(K ε)_D / rms(K a)_D;
* the split of that error between a part common to an epoch's satellites and a part
  of each satellite's own (``iono_common_share`` s): the model's position σ of the
  residual ionosphere is, per epoch, s (K a)² + (1 − s) Σ_i K_i² a_i² per axis with
  a = ``iono_frac`` · I_klob.  A common scale error hardly moves the horizontal (the
  clock and height take it), independent errors do, so the share whose model
  horizontal RMS equals the measured horizontal std is the share the data show; the
  table gives it with the model's vertical at that share against the measured one;
* for the velocity: the change of ε over each 30-s interval (what TDCP leaves), its
  RMS, its zenith-equivalent rate (× sin el / Δt) and the share of its variance a
  common scale of the model's own change explains.

NYA1 (IGS, 2024-05-03, solar maximum, 79° N) is where the default ``iono_frac`` was
measured; ESBC (EPN, 2020-06-25, solar minimum, 56° N) checks it.

Usage::

    python benchmarks/bench_gnss_iono.py [--write]
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from _common import machine, write_section

from mavpost.formats.registry import open_log
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import code_sigma_m, tdcp_sigma_m
from mavpost.gnss.ephemeris import select_ephemeris
from mavpost.gnss.spp import SppResult, spp_log

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
F1, F2 = 1575.42e6, 1227.60e6
GAMMA = (F1 / F2) ** 2
STATIONS = {
    "NYA1 2024-05-03": [DATA / "igs_nya1_2024124" / "NYA100NOR_S_20241240000_01D_30S_MO.crx.gz",
                        DATA / "igs_nya1_2024124" / "NYA100NOR_S_20241240000_01D_GN.rnx.gz"],
    "ESBC 2020-06-25": [DATA / "epn_esbc_2020177" / "ESBC00DNK_R_20201770000_01D_30S_MO.crx.gz",
                        DATA / "epn_esbc_2020177" / "ESBC00DNK_R_20201770000_01D_MN.rnx.gz"],
}


def measured_delays(obs: pd.DataFrame, eph: pd.DataFrame) -> pd.DataFrame:
    """``t_gps_s, sat, i_true_m, arc`` of GPS rows with C1C and C2W code and phase."""
    g = obs[obs["sat"].str.startswith("G")]
    key = ["t_gps_s", "sat"]
    cols = ["pr_m", "cp_cyc"]
    j = g[g["signal"] == "1C"][key + cols].merge(g[g["signal"] == "2W"][key + cols], on=key,
                                                suffixes=("1", "2"))
    rows = select_ephemeris(eph, j["sat"].to_numpy(dtype=str), j["t_gps_s"].to_numpy())
    j = j[rows >= 0].assign(tgd=eph["tgd_s"].to_numpy()[rows[rows >= 0]])
    j = j.dropna().sort_values(["sat", "t_gps_s"]).reset_index(drop=True)
    i_code = (j["pr_m2"] - j["pr_m1"]) / (GAMMA - 1) - C_MPS * j["tgd"]
    i_phase = (j["cp_cyc1"] * C_MPS / F1 - j["cp_cyc2"] * C_MPS / F2) / (GAMMA - 1)
    dt = j.groupby("sat")["t_gps_s"].diff()
    jump = i_phase.groupby(j["sat"]).diff().abs()
    arc = (dt.isna() | (dt > 1.5 * dt.median()) | (jump > 0.3)).cumsum()
    level = (i_code - i_phase).groupby(arc).transform("mean")
    n_arc = arc.map(arc.value_counts())
    out = pd.DataFrame({"t_gps_s": j["t_gps_s"], "sat": j["sat"], "i_true_m": i_phase + level,
                        "arc": arc})
    return out[n_arc >= 20]


TRUTH = {"NYA1 2024-05-03": np.array([1202433.7713, 252632.3291, 6237772.6456]),
         "ESBC 2020-06-25": np.array([3582105.2910, 532589.7313, 5232754.8054])}
"""Station coordinates (IGS SINEX; RINEX header), as in bench_gnss_sigma.py."""
EL_BINS_DEG = (10, 15, 20, 30, 40, 50, 60, 90)


def code_error_by_elevation(pos: SppResult, m: pd.DataFrame, eps: np.ndarray,
                            truth: np.ndarray) -> list[tuple[float, float]]:
    """Per elevation bin: std of the non-ionosphere code error at the known position
    and the model's code σ without its ionosphere and troposphere terms (RMS), m.

    The post-fit residual moved to the true position, v + h·(x̂ − x), plus the
    Klobuchar model's measured error ε leaves code noise, multipath, orbit/clock and the
    receiver clock; the weighted epoch mean removes the clock."""
    lat, lon, _ = lla_from_ecef(truth)
    err = (C_ne(lat, lon) @ (pos.r_e_m - truth).T).T
    k = np.searchsorted(pos.t_gps_s, m["t_gps_s"].to_numpy())
    el, az = m["el_rad"].to_numpy(), m["az_rad"].to_numpy()
    h = np.column_stack([-np.cos(el) * np.cos(az), -np.cos(el) * np.sin(az), np.sin(el)])
    u = m["resid_m"].to_numpy() + np.einsum("ij,ij->i", h, err[k]) + eps
    w = 1.0 / m["sigma_m"].to_numpy() ** 2
    t = m["t_gps_s"]
    u = u - (pd.Series(u * w).groupby(t.to_numpy()).transform("sum")
             / pd.Series(w).groupby(t.to_numpy()).transform("sum")).to_numpy()
    model = GnssModelConfig()
    sig = code_sigma_m(replace(model, iono_frac=0.0, tropo_frac=0.0), el, orbit_m=model.sisre("G"))
    eld = np.degrees(el)
    out = []
    for lo, hi in itertools.pairwise(EL_BINS_DEG):
        b = (eld >= lo) & (eld < hi)
        out.append((float(u[b].std()) if b.sum() > 100 else math.nan,
                    float(np.sqrt(np.mean(sig[b] ** 2))) if b.sum() > 100 else math.nan))
    return out


def velocity_of_the_change(m: pd.DataFrame) -> np.ndarray:
    """(3,) RMS N/E/D of the 30-s interval velocity error the change of the Klobuchar
    model's error alone causes, m/s (TDCP's a-priori weights, per epoch pair)."""
    m = m.sort_values(["arc", "t_gps_s"])
    de = -m.groupby("arc")["eps"].diff().to_numpy()
    dt = m.groupby("arc")["t_gps_s"].diff().to_numpy()
    ok = (dt > 25.0) & (dt < 35.0)
    el, az = m["el_rad"].to_numpy()[ok], m["az_rad"].to_numpy()[ok]
    h = np.column_stack([-np.cos(el) * np.cos(az), -np.cos(el) * np.sin(az), np.sin(el),
                         np.ones(el.size)])
    cfg = GnssModelConfig()
    w = 1.0 / tdcp_sigma_m(cfg, el, el, dt[ok]) ** 2
    de, dt = de[ok], dt[ok]
    v = []
    for idx in pd.Series(m["t_gps_s"].to_numpy()[ok]).groupby(
            m["t_gps_s"].to_numpy()[ok]).indices.values():
        if idx.size < 6:
            continue
        k = np.linalg.solve(h[idx].T @ (w[idx, None] * h[idx]), h[idx].T * w[idx])
        v.append(k[:3] @ de[idx] / dt[idx].mean())
    return np.asarray(np.sqrt(np.mean(np.asarray(v) ** 2, axis=0)))


def station(files: list[Path], truth: np.ndarray) -> dict[str, Any]:
    log = open_log(files)
    assert log.gnss_obs is not None and log.ephemeris is not None
    pos = spp_log(log)
    r = pos.residuals[pos.residuals["used"]]
    m = r.merge(measured_delays(log.gnss_obs, log.ephemeris), on=["t_gps_s", "sat"])
    eps = m["iono_m"] - m["i_true_m"]
    eps = (eps - eps.groupby(m["sat"]).transform("mean")).to_numpy()
    by_el = code_error_by_elevation(pos, m, eps, truth)
    el, az = m["el_rad"].to_numpy(), m["az_rad"].to_numpy()
    h = np.column_stack([-np.cos(el) * np.cos(az), -np.cos(el) * np.sin(az), np.sin(el),
                         np.ones(el.size)])  # ∂ρ/∂(north, east, down, clock)
    w = 1.0 / m["sigma_m"].to_numpy() ** 2
    klob = m["iono_m"].to_numpy()
    d_eps, d_model, d_own = [], [], []
    for idx in m.groupby("t_gps_s").indices.values():
        if idx.size < 6:
            continue
        hk, wk = h[idx], w[idx]
        k = np.linalg.solve(hk.T @ (wk[:, None] * hk), hk.T * wk)
        d_eps.append(k @ eps[idx])
        d_model.append(k @ klob[idx])
        d_own.append(k[:3] ** 2 @ klob[idx] ** 2)
    pe, pm = np.asarray(d_eps)[:, :3], np.asarray(d_model)[:, :3]
    share = pe.std(axis=0) / np.sqrt(np.mean(pm ** 2, axis=0))
    # the common share: model horizontal σ of the residual ionosphere against the measured
    frac = GnssModelConfig().iono_frac
    com, own = np.mean(pm ** 2, axis=0), np.mean(np.asarray(d_own), axis=0)
    grid = np.linspace(0.0, 1.0, 1001)
    sig = frac * np.sqrt(grid[:, None] * com + (1.0 - grid[:, None]) * own)  # (G, 3)
    h_meas = float(np.sqrt(np.mean(pe[:, :2].var(axis=0))))
    h_model = np.sqrt(np.mean(sig[:, :2] ** 2, axis=1))
    i_s = int(np.argmin(np.abs(h_model - h_meas)))
    # the 30-s change of the error (what TDCP leaves of the ionosphere)
    m = m.assign(eps=eps).sort_values(["arc", "t_gps_s"])
    dt = m.groupby("arc")["t_gps_s"].diff()
    de = m.groupby("arc")["eps"].diff()
    dk = m.groupby("arc")["iono_m"].diff()
    ok = (dt > 0.9 * dt.median()) & (dt < 1.1 * dt.median())
    d = pd.DataFrame({"t": m["t_gps_s"][ok], "de": -de[ok], "dk": dk[ok],
                      "sin": np.sin(m["el_rad"][ok]), "dt": dt[ok]})
    d["de_c"] = d["de"] - d.groupby("t")["de"].transform("mean")
    d["dk_c"] = d["dk"] - d.groupby("t")["dk"].transform("mean")
    num = (d["de_c"] * d["dk_c"]).groupby(d["t"]).transform("sum")
    den = (d["dk_c"] ** 2).groupby(d["t"]).transform("sum")
    explained = float(((num / den * d["dk_c"]) ** 2).sum() / (d["de_c"] ** 2).sum())
    v_change = velocity_of_the_change(m)
    return {"rows": float(len(eps)), "pos_std_n": pe[:, 0].std(), "pos_std_e": pe[:, 1].std(),
            "pos_std_d": pe[:, 2].std(), "share_d": float(share[2]),
            "model_rms_d": float(np.sqrt(np.mean(pm[:, 2] ** 2))),
            "h_meas": h_meas, "common": float(grid[i_s]), "d_at_common": float(sig[i_s, 2]),
            "h_at_0": float(h_model[0]), "h_at_1": float(h_model[-1]),
            "d30_rms_mm": 1e3 * float(np.sqrt(np.mean(d["de"] ** 2))),
            "rate_zenith_mmps": 1e3 * float(np.sqrt(np.mean((d["de"] * d["sin"] / d["dt"]) ** 2))),
            "common_share": explained, "by_el": by_el, "v_change": v_change}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    args = ap.parse_args()
    res = {name: station(files, TRUTH[name]) for name, files in STATIONS.items()}
    lines = ["<!-- gnss-iono:start -->",
             "## Broadcast ionosphere error measured with L1/L2 (`benchmarks/bench_gnss_iono.py`)",
             "", f"Machine: {machine()}.  ",
             "Command: `python benchmarks/bench_gnss_iono.py --write`.  Levelled "
             "geometry-free L1/L2 slant delays (GPS C1C/C2W, TGD), each satellite's day "
             "mean removed; SPP's own rows and weights.  The share is the common scale "
             "error of the Klobuchar model that gives the measured vertical error "
             f"(the model's `iono_frac`, {GnssModelConfig().iono_frac}, was measured on "
             "NYA1).", "",
             "| station | rows | position error from the ionosphere, std N / E / D | "
             "vertical of a 100 % scale error (RMS) | share | 30-s change of the error "
             "(RMS) | as a zenith rate | share of its variance a common scale explains |",
             "|---|---|---|---|---|---|---|---|"]
    for name, r in res.items():
        lines.append(
            f"| {name} | {r['rows']:.0f} | {r['pos_std_n']:.2f} / {r['pos_std_e']:.2f} / "
            f"{r['pos_std_d']:.2f} m | {r['model_rms_d']:.2f} m | {r['share_d']:.2f} | "
            f"{r['d30_rms_mm']:.1f} mm | {r['rate_zenith_mmps']:.2f} mm/s | "
            f"{r['common_share']:.2f} |")
    lines += ["", "Split between common and own (`iono_common_share`, model "
              f"{GnssModelConfig().iono_common_share}): the model's horizontal σ of the "
              f"residual ionosphere (`iono_frac` {GnssModelConfig().iono_frac}) as a function "
              "of the share, against the measured horizontal std (RMS of N and E):", "",
              "| station | measured horizontal | model at share 0 / 1 | share that matches | "
              "model vertical at that share (measured) |", "|---|---|---|---|---|"]
    for name, r in res.items():
        lines.append(f"| {name} | {r['h_meas']:.2f} m | {r['h_at_0']:.2f} / {r['h_at_1']:.2f} m "
                     f"| {r['common']:.2f} | {r['d_at_common']:.2f} m ({r['pos_std_d']:.2f} m) |")
    lines += ["", "Code error other than the ionosphere at the known position (post-fit "
              "residual moved to the true position, plus the measured Klobuchar error, "
              "epoch mean removed), std per elevation bin, against the default model's code "
              "σ without its atmosphere terms (0.3 + 0.3/sin el with SISRE 0.6), m:", "",
              "| station | " + " | ".join(f"{lo}–{hi}°" for lo, hi in
                                         itertools.pairwise(EL_BINS_DEG))
              + " |", "|---|" + "---|" * (len(EL_BINS_DEG) - 1)]
    for name, r in res.items():
        lines.append(f"| {name} | " + " | ".join(
            "–" if not np.isfinite(a) else f"{a:.2f} ({b:.2f})"
            for a, b in r["by_el"]) + " |")
    lines += ["", "Interval velocity error the 30-s change of the Klobuchar model's error "
              "alone causes (TDCP's a-priori weights), RMS N / E / D: " + "; ".join(
                  f"{name} " + " / ".join(f"{1e3 * x:.2f}" for x in r["v_change"])
                  + " mm/s" for name, r in res.items()) + "."]
    lines.append("<!-- gnss-iono:end -->")
    text = "\n".join(lines)
    print(text)
    if args.write:
        write_section("<!-- gnss-iono:start -->", "<!-- gnss-iono:end -->", text)


if __name__ == "__main__":
    main()
