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
from pathlib import Path

import numpy as np
from _common import machine, write_section

from mavpost.formats.registry import open_log
from mavpost.fusion.config import filter_gnss_model
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.pipeline import GnssConfig, gnss_solution
from mavpost.gnss.spp import SppConfig
from mavpost.gnss.tdcp import VelocityConfig
from mavpost.log import NavSolution
from mavpost.sim.config import SimConfig
from mavpost.sim.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MAVPOST_SHARED_DATA", ROOT.parent / "shared" / "data"))
NYA1 = DATA / "igs_nya1_2024124"
ESBC = DATA / "epn_esbc_2020177"
SAMPLE = ROOT / "sample_data"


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


def station(obs: Path, navs: list[Path], truth: np.ndarray) -> dict[str, object]:
    sol = gnss_solution(open_log([obs, *navs]), GnssConfig())
    n = len(sol.table)
    e_p, s_p, e_v, s_v = _ned_errors(sol, np.tile(truth, (n, 1)), np.zeros((n, 3)))
    return {"pos": _stats(e_p, s_p), "vel": _stats(e_v, s_v)}


def sample_flight() -> dict[str, object]:
    """The flight with its receiver's datasheet noise (the log's ``sensor_specs``: code
    1.0 m, phase 3 mm at zenith, × 1/sin el), as the filters use it."""
    log = open_log([SAMPLE / "flight.mcap", SAMPLE / "flight.obs", SAMPLE / "flight.nav"])
    specs = log.meta.sensor_specs or {}
    model = filter_gnss_model({k.partition(".")[2]: float(v) for k, v in specs.items()
                               if k.startswith("gnss.")})
    sol = gnss_solution(log, GnssConfig(spp=SppConfig(model=model)))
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
    return {"pos": _stats(e_p, s_p), "vel": _stats(e_v, s_v)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    args = ap.parse_args()
    sets = {
        "NYA1 2024-05-03": station(NYA1 / "NYA100NOR_S_20241240000_01D_30S_MO.crx.gz",
                                   [NYA1 / "NYA100NOR_S_20241240000_01D_GN.rnx.gz"],
                                   np.array([1202433.7713, 252632.3291, 6237772.6456])),
        "ESBC 2020-06-25": station(ESBC / "ESBC00DNK_R_20201770000_01D_30S_MO.crx.gz",
                                   [ESBC / "ESBC00DNK_R_20201770000_01D_MN.rnx.gz"],
                                   np.array([3582105.2910, 532589.7313, 5232754.8054])),
        "sample flight (4 Hz)": sample_flight(),
    }
    m = GnssModelConfig()
    lines = ["<!-- gnss-sigma:start -->",
             "## GNSS-only 1σ against the errors (`benchmarks/bench_gnss_sigma.py`)", "",
             f"Machine: {machine()}.  ",
             "Command: `python benchmarks/bench_gnss_sigma.py --write`.  Measurement model "
             f"(GPS L1 C/A): code σ² = σ_noise² + SISRE {m.sisre('G')}² + "
             f"({m.iono_frac} I)² + ({m.tropo_frac} T)², the atmosphere terms common to "
             "the satellites of an epoch (SPP's covariance is the sandwich form); "
             f"σ_noise on the stations the default {m.code_a_m} + {m.code_b_m}/sin el m, "
             "on the flight its receiver datasheet 1.0/sin el m (from the log); phase "
             f"{1e3 * m.phase_a_m:g} mm + {1e3 * m.phase_b_m:g} mm/sin el (flight 3 mm/sin "
             f"el), TDCP unmodelled change {m.phase_rate_mps:g} m/s · Δt/sin el per "
             f"satellite + {m.iono_frac} ΔI + {m.tropo_frac} ΔT common to the interval's "
             "satellites, each interval's covariance × max(1, σ̂₀²) of its "
             f"{VelocityConfig().variance_window} neighbours; epoch velocity from the "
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
    lines.append("<!-- gnss-sigma:end -->")
    text = "\n".join(lines)
    print(text)
    if args.write:
        write_section("<!-- gnss-sigma:start -->", "<!-- gnss-sigma:end -->", text)


if __name__ == "__main__":
    main()
