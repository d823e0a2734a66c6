"""Comparison against a reference: what it recovers on the sample flight and the walk,
and how long comparison, report and demo take.

* Sample flight: the simulation's truth (read here, never by processing) against the
  flight's reference system: the boresight estimate against the simulated one, the
  reference's noise as 1σ, and a known time offset put on the truth and estimated back.
* Walk (real data): the GNSS-only solution against the receiver's RTK .pos, and the
  tightly-coupled one when the consumer-MEMS profile (examples/mems_icm20948.toml) is there.
* The demo's Table 1 (the filters against the reference).
* Timings: ``compare`` of truth vs reference (8201 epochs against 41001 samples), the
  HTML report of the GNSS-only solution, the whole demo — taken on a machine shared with
  other work (the load average is printed); compare them with each other, not across
  runs.

Run from the repository root: ``python benchmarks/bench_evaluate.py [--write]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import machine, write_section

from mavpost.demo import load_sample_flight, run_demo
from mavpost.evaluate.align import AlignConfig
from mavpost.evaluate.compare import compare
from mavpost.evaluate.reference import read_reference
from mavpost.geo.rotations import euler_from_quat
from mavpost.gnss.config import GnssModelConfig, parse_systems
from mavpost.gnss.pipeline import GnssConfig, gnss_solution
from mavpost.gnss.spp import SppConfig
from mavpost.log import NAV_SOLUTION, NavSolution
from mavpost.reports.assemble import report_inputs
from mavpost.reports.html import render_html
from mavpost.sample_data import sample_data_dir

ROOT = Path(__file__).resolve().parents[1]
WALK = ROOT.parent / "shared" / "data" / "gnss_imu_walk_0827"
START, END = "<!-- evaluate:start -->", "<!-- evaluate:end -->"


def _truth(shift_s: float = 0.0) -> tuple[NavSolution, dict[str, Any]]:
    d = sample_data_dir()
    z = np.load(d / "truth.npz")
    r, p, y = euler_from_quat(z["traj_q_nb"])
    v = z["traj_v_eb_n"]
    tab = NAV_SOLUTION.make({
        "t_gps_s": z["traj_t_gps_s"] + shift_s, "lat_rad": z["traj_lat_rad"],
        "lon_rad": z["traj_lon_rad"], "h_m": z["traj_h_m"], "vn_mps": v[:, 0],
        "ve_mps": v[:, 1], "vd_mps": v[:, 2], "roll_rad": r, "pitch_rad": p, "yaw_rad": y})
    meta = json.loads((d / "truth.json").read_text())
    return NavSolution(tab, "truth", {"point": "body"}), meta


def sample_flight() -> dict[str, Any]:
    ref = read_reference(sample_data_dir() / "reference.csv")
    truth, meta = _truth()
    t0 = time.perf_counter()
    c = compare([truth], ref, AlignConfig(boresight="estimate"))
    t_cmp = time.perf_counter() - t0
    s = c.solutions[0]
    shifted, _ = _truth(0.1)
    c2 = compare([shifted], ref, AlignConfig(boresight="estimate", time_offset="estimate"))
    a2 = c2.solutions[0].aligned
    return {"boresight_sim_deg": meta["config"]["reference"]["boresight_deg"],
            "boresight_est_deg": [float(np.degrees(x)) for x in s.aligned.boresight.euler_rad],
            "spread_deg": float(np.degrees(s.aligned.boresight.spread_rad)),
            "att_sigma_deg": {k: s.stats["attitude_deg"][k]["sigma"]
                              for k in ("roll", "pitch", "yaw")},
            "pos_sigma_m": {k: s.stats["position_m"][k]["sigma"]
                            for k in ("north", "east", "down")},
            "vel_sigma_mps": {k: s.stats["velocity_mps"][k]["sigma"]
                              for k in ("north", "east", "down")},
            "offset_true_s": 0.1, "offset_est_s": a2.time_offset_s,
            "offset_sigma_s": a2.time_offset_sigma_s,
            "phases": {k: v["epochs"] for k, v in s.phases.items()},
            "t_compare_s": t_cmp}


def walk_tightly_coupled(tmp: Path) -> NavSolution | None:
    """The walk's tightly-coupled (tdcp20) solution by the command the README gives
    (needs the consumer-MEMS profile examples/mems_icm20948.toml; None without it)."""
    import subprocess

    from mavpost.formats.solution_csv import read_solution_csv

    prof = ROOT / "examples" / "mems_icm20948.toml"
    if not prof.exists():
        return None
    out = tmp / "walk_tdcp20.csv"
    subprocess.run([sys.executable, "-m", "mavpost", "process", "log",
                    str(WALK / "gnss_1730.ubx"), str(WALK / "imu_1730.csv"),
                    "--imu-mapping", str(ROOT / "examples" / "walk_0827_imu.toml"),
                    "--config", str(prof), "-o", str(out), "--no-progress"], check=True)
    return read_solution_csv(out)


def walk() -> dict[str, Any] | None:
    if not (WALK / "gnss_1730.ubx").exists():
        return None
    from mavpost.formats.registry import open_log

    log = open_log([WALK / "gnss_1730.ubx"])
    model = GnssModelConfig(systems=parse_systems("GE"), iono="none")
    sol = gnss_solution(log, GnssConfig(spp=SppConfig(model=model)))
    ref = read_reference(WALK / "gnss_1730_sf.pos")
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as d:
        tc = walk_tightly_coupled(Path(d))
    if tc is not None:
        c = compare([tc], ref, AlignConfig(ref_lever_arm_b_m="antenna"))
        s = c.solutions[0]
        out["tdcp20"] = {"h_p50_m": s.stats["position_m"]["horizontal"]["p50"],
                         "h_rms_m": s.stats["position_m"]["horizontal"]["rms"],
                         "v_rms_mps": [s.stats["velocity_mps"][k]["rms"]
                                       for k in ("north", "east", "down")],
                         "n": s.aligned.n_matched, "notes": list(s.aligned.notes)}
    for key, off in (("no_offset", "none"), ("offset", "estimate")):
        c = compare([sol], ref, AlignConfig(time_offset=off, ref_lever_arm_b_m="antenna"))
        s = c.solutions[0]
        out[key] = {"h_p50_m": s.stats["position_m"]["horizontal"]["p50"],
                    "v_rms_mps": [s.stats["velocity_mps"][k]["rms"]
                                  for k in ("north", "east", "down")],
                    "offset_s": s.aligned.time_offset_s,
                    "offset_sigma_s": s.aligned.time_offset_sigma_s,
                    "n": s.aligned.n_matched}
    return out


def timings() -> dict[str, Any]:
    log = load_sample_flight()
    sol = gnss_solution(log)
    t0 = time.perf_counter()
    inp = report_inputs([sol], reference=log.reference, log=log,
                        align_config=AlignConfig(boresight="estimate",
                                                 antenna_lever_arm_b_m=log.meta.lever_arm_ba_b_m))
    t_inputs = time.perf_counter() - t0
    t0 = time.perf_counter()
    html = render_html(inp)
    t_html = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = run_demo(d)
        t_demo = time.perf_counter() - t0
        demo_mb = (Path(d) / "report.html").stat().st_size / 1e6
        doc = json.loads((Path(d) / "compare.json").read_text())
    return {"report_inputs_s": t_inputs, "render_html_s": t_html, "html_mb": len(html) / 1e6,
            "demo_s": t_demo, "demo_html_mb": demo_mb, "table": res.table,
            "missing_keys": missing_json_keys(doc), "n_solutions": len(doc["solutions"])}


JSON_STATS = ("mean", "sigma", "rms", "max", "p50", "p75", "p95")
"""The statistics every axis must have in the comparison JSON (the issue's list)."""


def missing_json_keys(doc: dict[str, Any]) -> list[str]:
    """The keys the comparison JSON must hold for each solution with attitude and are
    absent: name; attitude_deg.{roll,pitch,yaw}.{JSON_STATS, frac_below_0_5};
    position_m.{north,east,down,horizontal}.{JSON_STATS}; velocity_mps.{north,east,down}."""
    out = []
    for i, s in enumerate(doc["solutions"]):
        want = ["name"]
        want += [f"attitude_deg.{a}.{k}" for a in ("roll", "pitch", "yaw")
                 for k in (*JSON_STATS, "frac_below_0_5")]
        want += [f"position_m.{a}.{k}" for a in ("north", "east", "down", "horizontal")
                 for k in JSON_STATS]
        want += [f"velocity_mps.{a}.{k}" for a in ("north", "east", "down") for k in JSON_STATS]
        for key in want:
            node: Any = s
            for part in key.split("."):
                node = node.get(part) if isinstance(node, dict) else None
            if node is None:
                out.append(f"solutions[{i}].{key}")
    return out


def section(sf: dict[str, Any], wk: dict[str, Any] | None, tm: dict[str, Any]) -> str:
    b_s, b_e = sf["boresight_sim_deg"], sf["boresight_est_deg"]
    lines = [
        START,
        "## Comparison against a reference (`benchmarks/bench_evaluate.py`)",
        "",
        f"Machine: {machine()}.  ",
        "Command: `python benchmarks/bench_evaluate.py --write` (from the repository root). "
        "The machine was shared with other sessions: timings are indicative only.",
        "",
        "### Sample flight: the simulation's truth against the reference system",
        "",
        "| quantity | simulated | recovered |",
        "|---|---|---|",
        "| boresight roll / pitch / yaw [°] | " + " / ".join(f"{x:.3f}" for x in b_s) + " | "
        + " / ".join(f"{x:.4f}" for x in b_e) + f" (spread {sf['spread_deg']:.3f}°) |",
        "| attitude noise 1σ roll / pitch / yaw [°] | 0.02 / 0.02 / 0.05 | "
        + " / ".join(f"{sf['att_sigma_deg'][k]:.4f}" for k in ("roll", "pitch", "yaw")) + " |",
        "| position noise 1σ N / E / D [m] | 0.02 / 0.02 / 0.02 | "
        + " / ".join(f"{sf['pos_sigma_m'][k]:.4f}" for k in ("north", "east", "down")) + " |",
        "| velocity noise 1σ N / E / D [m/s] | 0.01 / 0.01 / 0.01 | "
        + " / ".join(f"{sf['vel_sigma_mps'][k]:.4f}" for k in ("north", "east", "down")) + " |",
        f"| time offset put on the truth [ms] | {sf['offset_true_s'] * 1e3:.1f} | "
        f"{sf['offset_est_s'] * 1e3:.3f} ± {sf['offset_sigma_s'] * 1e3:.3f} |",
        "",
        "Phases detected from the reference's velocity (epochs of the 10 Hz truth): "
        + ", ".join(f"{k} {v}" for k, v in sf["phases"].items()) + ".",
        "",
    ]
    if wk is not None:
        a, b = wk["no_offset"], wk["offset"]
        lines += [
            "### Walk (real data): GNSS-only solution (SPP G+E, TDCP) against the receiver's "
            "RTK `.pos`",
            "",
            "| time offset | epochs | horizontal p50 [m] | velocity RMS N / E / D [m/s] |",
            "|---|---|---|---|",
            f"| none | {a['n']} | {a['h_p50_m']:.2f} | "
            + " / ".join(f"{x:.3f}" for x in a["v_rms_mps"]) + " |",
            f"| estimated {b['offset_s'] * 1e3:.1f} ± {b['offset_sigma_s'] * 1e3:.1f} ms | "
            f"{b['n']} | {b['h_p50_m']:.2f} | "
            + " / ".join(f"{x:.3f}" for x in b["v_rms_mps"]) + " |",
            "",
            "The receiver's velocity columns lag the carrier-phase epoch velocity (the central "
            "difference over the two adjacent 0.25 s intervals) by about half an epoch; with "
            "the offset estimated the velocity agreement improves accordingly.",
            "",
        ]
        if "tdcp20" in wk:
            tc = wk["tdcp20"]
            lines += [
                "The walk's tightly-coupled solution (tdcp20 with the consumer-MEMS profile "
                "`examples/mems_icm20948.toml`, the command of the README) against the same "
                f"`.pos` (no time offset; {tc['n']} epochs compared; position and velocity "
                f"only): horizontal p50 {tc['h_p50_m']:.2f} m, RMS {tc['h_rms_m']:.2f} m; "
                "velocity RMS N / E / D " + " / ".join(f"{x:.3f}" for x in tc["v_rms_mps"])
                + " m/s.  Notes: " + "; ".join(tc["notes"]) + ".",
                "",
            ]
    lines += [
        "### The demo's Table 1 (`mavpost demo`, boresight estimated)",
        "",
        "The filters as they are on this branch today (the estimated boresight also takes in "
        "each filter's constant attitude error, so it differs from the simulated one):",
        "",
        "```",
        tm["table"],
        "```",
        "",
        f"The demo's compare.json ({tm['n_solutions']} solutions): "
        + ("every key the comparison promises is there (name; attitude_deg.{roll,pitch,yaw}."
           "{mean,sigma,rms,max,p50,p75,p95,frac_below_0_5}; the same under position_m."
           "{north,east,down,horizontal} and velocity_mps.{north,east,down})."
           if not tm["missing_keys"] else "MISSING: " + ", ".join(tm["missing_keys"])),
        "",
        "### Timings (s)",
        "",
        f"compare truth vs reference (8201 epochs, 41001 samples): {sf['t_compare_s']:.2f}; "
        f"report of the GNSS-only solution: inputs (comparison, GNSS use by SPP) "
        f"{tm['report_inputs_s']:.2f}, HTML rendering {tm['render_html_s']:.2f} "
        f"({tm['html_mb']:.1f} MB); "
        f"whole demo (two filters, smoother, report of {tm['demo_html_mb']:.1f} MB): "
        f"{tm['demo_s']:.1f}.",
        END,
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    args = ap.parse_args()
    text = section(sample_flight(), walk(), timings())
    print(text)
    if args.write:
        write_section(START, END, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
