"""Benchmark: are the GNSS-only 1σ honest?  error/σ of SPP positions and epoch velocities.

For each data set the GNSS-only pipeline (:func:`mavpost.gnss.pipeline.gnss_solution`,
default measurement model) runs and every solved epoch's error (solution − truth, NED)
is divided by the solution's own 1σ.  An honest σ gives a standard deviation of
error/σ near 1 per axis (the house goal: 0.7–1.3).

* NYA1 2024-05-03 (IGS, GPS, 30 s): truth the IGS SINEX coordinate (velocity 0).
* ESBC 2020-06-25 (EPN, GPS, 30 s): truth the RINEX header coordinate (≈ 1 m north
  offset common to all systems, see RESULTS.md; the standard deviation removes a mean).
* The bundled sample flight (GPS, 4 Hz): truth the simulator's antenna trajectory; the
  model takes the receiver datasheet noise the log carries, as the filters do.

Usage::

    python benchmarks/bench_gnss_sigma.py [--write]
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from _common import machine, write_section

from mavpost.formats.registry import open_log
from mavpost.fusion.config import filter_gnss_model
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import code_sigma_m
from mavpost.gnss.pipeline import GnssConfig, gnss_solution
from mavpost.gnss.spp import SppConfig, SppResult, spp_log
from mavpost.gnss.tdcp import VelocityConfig
from mavpost.log import NavSolution
from mavpost.sim.config import SimConfig
from mavpost.sim.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
NYA1 = DATA / "igs_nya1_2024124"
ESBC = DATA / "epn_esbc_2020177"
SAMPLE = ROOT / "sample_data"


NOTES = """
Causes, each measured (fourth session):
- **Flight SPP north (was 1.37):** the simulator's truth (read to understand, never to set
  the model) splits the north error: code multipath 4.42 m RMS, residual ionosphere 2.03 m,
  orbit/clock 0.75 m of the 5.60 m.  The log's datasheet gives the receiver's white noise
  only, so the σ has no multipath term (the filters carry it as range-bias states measured
  from the log's code-minus-carrier); the rest of the excess was the ionosphere, which the
  model took as 100 % common to an epoch's satellites: a common scale error hardly moves
  the horizontal.  With L1/L2 the Klobuchar model's own error moves NYA1's and ESBC's
  positions 0.24 m horizontally, which only a split of 0.72 (NYA1) / 0.81 (ESBC) common
  reproduces (`bench_gnss_iono.py`); `iono_common_share` = 0.75, now used by SPP and TDCP
  as by the filters.  It gives the flight iono σ 2.12 / 1.40 / 3.82 m against the truth's
  2.03 / 1.32 / 4.12 m.  Adding the multipath the filters measure from the log's
  code-minus-carrier (1.50 m) as well gives 0.89 / 0.80 / 0.81 (`--flight-multipath 1.5`;
  not done: the layer has no term for it yet, the filters carry it as states).
- **NYA1 epoch velocity east (was 1.36):** the L1/L2 ionosphere's 30-s change alone moves
  the interval velocities by 0.55 / 0.47 / 1.64 mm/s N/E/D, nearly all of NYA1's 0.65 / 0.58
  / 2.12 mm/s (ESBC: 0.13 / 0.09 / 0.22).  The a-posteriori factor took σ̂₀² ≈ 2 from the
  residuals, but of what the residual test left, and the test ran on the a-priori σ: at 4σ
  a-priori (2.8σ real) it rejected rows in 10 % of the intervals, and the factor of the
  rest was biased low.  The factor now comes from those intervals tested again against
  the neighbours' σ̂₀ (Pope's τ-test, repeated until it and the factor agree); the
  solutions keep the a-priori test (slips are caught as before, the static TDCP RMS is
  unchanged, `bench_gnss_velocity.py`).
- **NYA1 SPP down (0.58) is not reachable with a station-independent model.**  The vertical
  σ is two thirds white code noise and SISRE (table above); per row, the non-ionosphere
  code error at NYA1's known position (L1/L2 ionosphere removed; `bench_gnss_iono.py`
  second table) is 0.53–0.89 m from 60° to 10° elevation against the default model's
  0.77–1.56 m (0.3 + 0.3/sin el with SISRE 0.6): a geodetic receiver with a choke ring
  in 2024.  ESBC's is 0.67–0.93 m, at the model above 30°.  The vertical error is a slow
  offset (within an hour std(e/σ) D is 0.3–0.5 on both stations), so the day's figure
  rests on some 30–50 independent values.  A default scaled to NYA1 (× 0.65 on code
  noise and SISRE, `--code-scale 0.65`) gives NYA1 1.27 / 1.10 / 0.77 but ESBC 1.42 /
  1.33 / 0.91 (and the flight's SISRE would shrink too): the two receivers
  differ, and neither log gives a datasheet figure for its receiver, so the default stays
  and NYA1's down stays out of the band.  Even a code model fitted to both stations'
  low-elevation errors (0.34 + 0.12/sin el, `--station-code 0.34 0.12`, not adopted: fitted
  to these data) leaves NYA1's down at 0.69 (ESBC 1.14 / 1.09 / 0.79): NYA1's SISRE and
  high-elevation noise are below the defaults, which only a figure for that receiver
  (and the 2024 constellation) could say.  ESBC's down sits at the band's edge (0.70).
"""


def _ned_errors(sol: NavSolution, r_true: np.ndarray, v_true_n: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = sol.table
    r = sol.r_eb_e()
    lat, lon, _ = (np.atleast_1d(a) for a in lla_from_ecef(np.nan_to_num(r)))
    cne = C_ne(lat, lon).reshape(-1, 3, 3)
    e_p = np.einsum("kij,kj->ki", cne, r - r_true)
    s_p = t[["pn_sigma_m", "pe_sigma_m", "pd_sigma_m"]].to_numpy(float)
    e_v = t[["vn_mps", "ve_mps", "vd_mps"]].to_numpy(float) - v_true_n
    s_v = t[["vn_sigma_mps", "ve_sigma_mps", "vd_sigma_mps"]].to_numpy(float)
    return e_p, s_p, e_v, s_v


def _stats(e: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    ok = np.all(np.isfinite(e) & np.isfinite(s) & (s > 0), axis=1)
    z = e[ok] / s[ok]
    return z.std(axis=0), np.sqrt(np.mean(e[ok] ** 2, axis=0)), int(ok.sum())


def vertical_terms(pos: SppResult, truth: np.ndarray) -> dict[str, float]:
    """What the SPP's vertical σ is made of, and how the vertical error/σ behaves in time.

    Per epoch the down variance of each term of the code σ model (white elevation
    noise, broadcast orbit/clock, the ionosphere's common and own parts, the common
    troposphere) projected by the epoch's gain K = N⁻¹ Hᵀ W; RMS over the day.  And
    std(error/σ) of the down axis within each hour (the mean over the hours): when it
    is far below the whole day's, the vertical error is a slowly varying offset."""
    m = pos.config.model
    r = pos.residuals[pos.residuals["used"]]
    el, az = r["el_rad"].to_numpy(), r["az_rad"].to_numpy()
    h = np.column_stack([-np.cos(el) * np.cos(az), -np.cos(el) * np.sin(az), np.sin(el),
                         np.ones(el.size)])
    sig = r["sigma_m"].to_numpy()
    noise2 = code_sigma_m(replace(m, sisre_m=(), iono_frac=0.0, tropo_frac=0.0), el) ** 2
    a = m.iono_frac * r["iono_m"].to_numpy()
    b = m.tropo_frac * r["tropo_m"].to_numpy()
    orbit2 = np.maximum(sig ** 2 - noise2 - a * a - b * b, 0.0)
    s = m.iono_common_share
    terms: dict[str, list[float]] = {k: [] for k in ("noise", "orbit", "iono", "tropo")}
    t_of = {t: i for i, t in enumerate(pos.t_gps_s)}
    eps = []
    for t, idx in r.groupby("t_gps_s").indices.items():
        k = np.linalg.solve(h[idx].T @ (h[idx] / sig[idx, None] ** 2), h[idx].T / sig[idx] ** 2)
        kd = k[2]
        terms["noise"].append(kd ** 2 @ noise2[idx])
        terms["orbit"].append(kd ** 2 @ orbit2[idx])
        terms["iono"].append(s * (kd @ a[idx]) ** 2 + (1 - s) * kd ** 2 @ a[idx] ** 2)
        terms["tropo"].append((kd @ b[idx]) ** 2)
        eps.append(t_of[t])
    e = np.asarray(eps)
    lat, lon, _ = (np.atleast_1d(v) for v in lla_from_ecef(pos.r_e_m[e]))
    cne = C_ne(lat, lon).reshape(-1, 3, 3)
    err_d = np.einsum("kj,kj->k", cne[:, 2], pos.r_e_m[e] - truth)
    sd_d = np.sqrt(np.einsum("kj,kjl,kl->k", cne[:, 2], pos.cov_e_m2[e], cne[:, 2]))
    z = err_d / sd_d
    ok = np.isfinite(z)
    hour = (pos.t_gps_s[e] // 3600).astype(np.int64)
    within = [float(z[ok & (hour == hh)].std()) for hh in np.unique(hour[ok])]
    out = {k: float(np.sqrt(np.mean(v))) for k, v in terms.items()}
    out.update(sigma=float(np.sqrt(np.mean(sd_d[ok] ** 2))),
               err=float(np.sqrt(np.mean(err_d[ok] ** 2))), within=float(np.mean(within)))
    return out


def scaled(model: GnssModelConfig, f: float, code: bool = True) -> GnssModelConfig:
    """``model`` with its SISRE (and, with ``code``, its code noise a, b) × ``f``."""
    kw: dict[str, Any] = {"sisre_m": tuple((k, v * f) for k, v in model.sisre_m)}
    if code:
        kw.update(code_a_m=model.code_a_m * f, code_b_m=model.code_b_m * f)
    return replace(model, **kw)


def station(obs: Path, navs: list[Path], truth: np.ndarray, f: float = 1.0,
            code_ab: tuple[float, float] | None = None) -> dict[str, object]:
    log = open_log([obs, *navs])
    base = GnssModelConfig()
    if code_ab is not None:
        base = replace(base, code_a_m=code_ab[0], code_b_m=code_ab[1])
    spp_cfg = SppConfig(model=scaled(base, f))
    sol = gnss_solution(log, GnssConfig(spp=spp_cfg))
    n = len(sol.table)
    e_p, s_p, e_v, s_v = _ned_errors(sol, np.tile(truth, (n, 1)), np.zeros((n, 3)))
    return {"pos": _stats(e_p, s_p), "vel": _stats(e_v, s_v),
            "vertical": vertical_terms(spp_log(log, spp_cfg), truth)}


def flight_error_split(pos: SppResult, z: Any) -> dict[str, np.ndarray]:
    """What the flight's SPP position errors are made of, from the simulator's truth
    (to understand the errors only: nothing here sets the model).  Per epoch the gain
    K = N⁻¹ Hᵀ W of the SPP's rows times each simulated per-row error (code multipath,
    broadcast orbit/clock, the ionosphere and troposphere minus the applied models);
    RMS N/E/D over the flight, m."""
    r = pos.residuals[pos.residuals["used"]]
    tags, t_true = z["clock_t_tag_s"], z["clock_t_true_s"]
    k = np.clip(np.searchsorted(tags, r["t_gps_s"].to_numpy() - 1e-6), 0, tags.size - 1)
    key = [f"{t:.2f}{sat}" for t, sat in zip(t_true[k], r["sat"], strict=True)]
    truth_key = [f"{t:.2f}{sat}" for t, sat in zip(z["gnss_obs_t_gps_s"], z["gnss_obs_sat"],
                                                    strict=True)]
    j = pd.Series(np.arange(len(truth_key)), index=truth_key).reindex(key).to_numpy()
    ok = np.isfinite(j)
    j = j[ok].astype(np.int64)
    r = r[ok]
    parts = {"multipath": z["gnss_obs_mp_code_m"][j], "orbit/clock": z["gnss_obs_sisre_range_m"][j],
             "ionosphere": z["gnss_obs_iono_m"][j] - r["iono_m"].to_numpy(),
             "troposphere": z["gnss_obs_tropo_m"][j] - r["tropo_m"].to_numpy()}
    el, az = r["el_rad"].to_numpy(), r["az_rad"].to_numpy()
    h = np.column_stack([-np.cos(el) * np.cos(az), -np.cos(el) * np.sin(az), np.sin(el),
                         np.ones(el.size)])
    w = 1.0 / r["sigma_m"].to_numpy() ** 2
    acc: dict[str, list[np.ndarray]] = {p: [] for p in parts}
    for idx in r.groupby("t_gps_s").indices.values():
        if idx.size < 4:
            continue
        kk = np.linalg.solve(h[idx].T @ (w[idx, None] * h[idx]), h[idx].T * w[idx])[:3]
        for p, v in parts.items():
            acc[p].append(kk @ v[idx])
    return {p: np.sqrt(np.mean(np.asarray(v) ** 2, axis=0)) for p, v in acc.items()}


def sample_flight(f: float = 1.0, multipath_m: float = 0.0) -> dict[str, object]:
    """The flight with its receiver's datasheet noise (the log's ``sensor_specs``: code
    1.0 m, phase 3 mm at zenith, × 1/sin el), as the filters use it."""
    log = open_log([SAMPLE / "flight.mcap", SAMPLE / "flight.obs", SAMPLE / "flight.nav"])
    specs = log.meta.sensor_specs or {}
    model = scaled(filter_gnss_model({k.partition(".")[2]: float(v) for k, v in specs.items()
                                      if k.startswith("gnss.")}), f, code=False)
    model = replace(model, code_a_m=multipath_m)  # a what-if: a flat multipath term
    sol = gnss_solution(log, GnssConfig(spp=SppConfig(model=model)))
    with np.load(SAMPLE / "truth.npz") as z:
        split = flight_error_split(spp_log(log, SppConfig(model=model)), z)
    with np.load(SAMPLE / "truth.npz") as z:
        traj = Trajectory(*(z[f"traj_{k}"] for k in (
            "t_gps_s", "lat_rad", "lon_rad", "h_m", "v_eb_n", "q_nb", "omega_ib_b",
            "f_ib_b", "phase")))
        tags, t_true = z["clock_t_tag_s"], z["clock_t_true_s"]
    t = sol.table["t_gps_s"].to_numpy(float)
    k = np.clip(np.searchsorted(tags, t - 1e-6), 0, tags.size - 1)
    st = traj.at(t_true[k])
    lever = SimConfig().gnss.lever_arm_ba_b_m
    r_true, v_true_e = st.lever_arm_ecef(lever)
    lat, lon, _ = (np.atleast_1d(a) for a in lla_from_ecef(r_true))
    v_true_n = np.einsum("kij,kj->ki", C_ne(lat, lon).reshape(-1, 3, 3), v_true_e)
    e_p, s_p, e_v, s_v = _ned_errors(sol, r_true, v_true_n)
    return {"pos": _stats(e_p, s_p), "vel": _stats(e_v, s_v), "split": split}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    ap.add_argument("--code-scale", type=float, default=1.0,
                    help="scale the stations' default code noise and every SISRE by this "
                         "(a what-if: the flight keeps its datasheet noise; not written)")
    ap.add_argument("--flight-multipath", type=float, default=0.0,
                    help="add a code multipath σ (m, elevation-independent) to the flight's "
                         "datasheet noise (a what-if; not written)")
    ap.add_argument("--station-code", type=float, nargs=2, metavar=("A", "B"), default=None,
                    help="the stations' code noise a + b/sin el, m (a what-if; not written)")
    args = ap.parse_args()
    f = args.code_scale
    ab = tuple(args.station_code) if args.station_code else None
    if (f != 1.0 or args.flight_multipath or ab) and args.write:
        ap.error("--code-scale, --flight-multipath and --station-code are what-ifs: not "
                 "with --write")
    sets = {
        "NYA1 2024-05-03": station(NYA1 / "NYA100NOR_S_20241240000_01D_30S_MO.crx.gz",
                                   [NYA1 / "NYA100NOR_S_20241240000_01D_GN.rnx.gz"],
                                   np.array([1202433.7713, 252632.3291, 6237772.6456]), f, ab),
        "ESBC 2020-06-25": station(ESBC / "ESBC00DNK_R_20201770000_01D_30S_MO.crx.gz",
                                   [ESBC / "ESBC00DNK_R_20201770000_01D_MN.rnx.gz"],
                                   np.array([3582105.2910, 532589.7313, 5232754.8054]), f, ab),
        "sample flight (4 Hz)": sample_flight(f, args.flight_multipath),
    }
    m = GnssModelConfig()
    lines = ["<!-- gnss-sigma:start -->",
             "## GNSS-only 1σ against the errors (`benchmarks/bench_gnss_sigma.py`)", "",
             f"Machine: {machine()}.  ",
             "Command: `python benchmarks/bench_gnss_sigma.py --write`.  Measurement model "
             f"(GPS L1 C/A): code σ² = σ_noise² + SISRE {m.sisre('G')}² + "
             f"({m.iono_frac} I)² + ({m.tropo_frac} T)², the troposphere term and "
             f"{m.iono_common_share:g} of the ionosphere's variance common to the "
             "satellites of an epoch, the rest each row's own (SPP's covariance is the "
             "sandwich form); "
             f"σ_noise on the stations the default {m.code_a_m} + {m.code_b_m}/sin el m, "
             "on the flight its receiver datasheet 1.0/sin el m (from the log); phase "
             f"{1e3 * m.phase_a_m:g} mm + {1e3 * m.phase_b_m:g} mm/sin el (flight 3 mm/sin "
             f"el), TDCP unmodelled change {m.phase_rate_mps:g} m/s · Δt/sin el per "
             f"satellite + {m.iono_frac} ΔI (split as in SPP) + {m.tropo_frac} ΔT common "
             "to the interval's satellites, each interval's covariance × max(1, σ̂₀²) of "
             f"its {VelocityConfig().variance_window} neighbours (from residuals tested "
             "against that σ̂₀: τ-test); epoch velocity from the "
             "two adjacent intervals, or four (fourth-order difference) on axes with a "
             "significant curvature term, with the intervals' correlations.", "",
             "| data | quantity | epochs | std(error/σ) N / E / D | RMS error N / E / D |",
             "|---|---|---|---|---|"]
    for name, r in sets.items():
        for q, unit, scale in (("pos", "m", 1.0), ("vel", "mm/s", 1e3)):
            sd, rms, n = r[q]  # type: ignore[misc]
            lines.append(f"| {name} | {'position' if q == 'pos' else 'velocity'} | {n} | "
                         + " / ".join(f"{x:.2f}" for x in sd) + " | "
                         + " / ".join(f"{x * scale:.2f}" for x in rms) + f" {unit} |")
    lines += ["", "What the stations' SPP vertical σ is made of (RMS over the day of each "
              "term's down σ; `vertical_terms`) against the vertical error, and std(error/σ) "
              "of the down axis within each hour (mean over the hours):", "",
              "| station | white code noise | orbit/clock (SISRE) | ionosphere | troposphere "
              "| total σ | error RMS | std(e/σ) D, day / within the hour |",
              "|---|---|---|---|---|---|---|---|"]
    for name, r in sets.items():
        v = r.get("vertical")
        if isinstance(v, dict):
            lines.append(f"| {name} | {v['noise']:.2f} | {v['orbit']:.2f} | {v['iono']:.2f} | "
                         f"{v['tropo']:.2f} | {v['sigma']:.2f} | {v['err']:.2f} m | "
                         f"{r['pos'][0][2]:.2f} / {v['within']:.2f} |")  # type: ignore[index]
    split = sets["sample flight (4 Hz)"].get("split")
    if isinstance(split, dict):
        lines += ["", "The flight's SPP position error by cause (the simulator's per-row "
                  "errors through each epoch's SPP gain, RMS N / E / D; `flight_error_split`, "
                  "to understand only): " + "; ".join(
                      f"{p} " + " / ".join(f"{x:.2f}" for x in v) + " m"
                      for p, v in split.items()) + "."]
    lines += ["", NOTES.strip()]
    lines.append("<!-- gnss-sigma:end -->")
    text = "\n".join(lines)
    print(text)
    if args.write:
        write_section("<!-- gnss-sigma:start -->", "<!-- gnss-sigma:end -->", text)


if __name__ == "__main__":
    main()
