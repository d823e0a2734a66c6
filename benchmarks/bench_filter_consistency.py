"""Consistency of the forward GNSS/INS filter over simulated flights: NEES and NIS.

Simulates flights with different seeds (``mavpost.sim``: the sample flight's
configuration, by default with the 5.5-minute profile of
``sample_data/variant_clock_jump_slips.toml`` — every phase of the sample flight, the
spec allows other durations through ``[profile]`` — but without that variant's forced
clock jump and slips), writes each to files and reads them back as a user would, runs
the filter variants with ``run_filter`` on the log's datasheet figures (the truth is
read here only), and reports

* **NEES** of attitude (roll, pitch, yaw), velocity (NED) and position (NED) at the
  10 Hz truth epochs after the heading is known: e = solution − truth, NEES = Σ (e/σ)²
  over the three axes with the solution's 1σ columns.  The solution carries only the
  diagonal of the covariance, so this NEES ignores the correlations between axes;
  for a consistent filter it is close to χ²(3).  The share of epochs inside the
  two-sided 95 % band [χ²₀.₀₂₅(3), χ²₀.₉₇₅(3)] = [0.216, 9.35] should be near 95 %;
  the shares below and above say whether the filter is pessimistic or optimistic.
  Also std(e/σ) per axis (1 for a consistent filter).
* **NIS** of each scalar measurement update the filter made or gated (the
  measurements table's ``innovation``² / ``innovation_var``, finite rows), per kind
  (``pr``, ``tdcp``, ``doppler``): share inside [χ²₀.₀₂₅(1), χ²₀.₉₇₅(1)] =
  [0.00098, 5.02], mean (1 when consistent) and the share above the band.  The
  pseudorange's time-correlated errors are filter states
  (:mod:`mavpost.fusion.rangebias`), so its NIS should be χ²(1) too.
* the velocity and position RMS against the truth over all flights.

A variant may carry filter-key overrides, ``tdcp20@code_multipath_tau_s=10``: the
sensitivity to the correlation times is shown that way (``--section`` writes it into
its own part of RESULTS.md), on the same flights when ``--flights DIR`` keeps them.

    python benchmarks/bench_filter_consistency.py [--seeds 10] [--jobs 2]
        [--variants tdcp20,tdcp17] [--full] [--flights DIR] [--cache DIR]
        [--section NAME] [--write]

Runs each seed in its own process (``--jobs``); the machine is shared, so the time is
indicative only.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2

from benchmarks._common import machine, write_section

SHORT_PROFILE = (Path(__file__).resolve().parents[1] / "sample_data"
                 / "variant_clock_jump_slips.toml")
NEES_BAND = (float(chi2.ppf(0.025, 3)), float(chi2.ppf(0.975, 3)))
NIS_BAND = (float(chi2.ppf(0.025, 1)), float(chi2.ppf(0.975, 1)))
BLOCKS = ("att", "vel", "pos")
PROFILE_WORDS = {True: "the sample flight's profile",
                 False: "the 5.5-minute profile of sample_data/variant_clock_jump_slips.toml "
                        "without its forced clock jump and slips"}


def _sim_config(full: bool) -> Any:
    from mavpost.sim.config import SimConfig, config_from_dict

    if full:
        return SimConfig()
    doc = tomllib.loads(SHORT_PROFILE.read_text(encoding="utf-8"))
    keep: dict[str, Any] = {k: doc[k] for k in ("profile", "world") if k in doc}
    return config_from_dict(keep, str(SHORT_PROFILE))


def _stats_nees(e: np.ndarray, s: np.ndarray) -> dict[str, Any]:
    ok = np.all(np.isfinite(e) & np.isfinite(s) & (s > 0), axis=1)
    z = e[ok] / s[ok]
    nees = np.sum(z ** 2, axis=1)
    return {"n": int(ok.sum()), "in": int(np.sum((nees >= NEES_BAND[0]) & (nees <= NEES_BAND[1]))),
            "lo": int(np.sum(nees < NEES_BAND[0])), "hi": int(np.sum(nees > NEES_BAND[1])),
            "sum": float(np.sum(nees)), "z2": np.sum(z ** 2, axis=0).tolist(),
            "z": np.sum(z, axis=0).tolist()}


def _stats_nis(m: Any, kind: str) -> dict[str, Any]:
    k = m[m["kind"] == kind]
    nu = k["innovation"].to_numpy(np.float64)
    s = k["innovation_var"].to_numpy(np.float64)
    ok = np.isfinite(nu) & np.isfinite(s) & (s > 0)
    nis = nu[ok] ** 2 / s[ok]
    return {"n": int(ok.sum()), "in": int(np.sum((nis >= NIS_BAND[0]) & (nis <= NIS_BAND[1]))),
            "lo": int(np.sum(nis < NIS_BAND[0])), "hi": int(np.sum(nis > NIS_BAND[1])),
            "sum": float(np.sum(nis)), "used": int(k["used"].sum()), "rows": len(k)}


def _flight(seed: int, full: bool, keep: Path | None) -> tuple[Any, dict[str, Any], float]:
    """The simulated flight of a seed as a log read back from its files, its truth and
    the simulation time (0 when taken from ``keep``, the folder keeping the flights)."""
    from mavpost.formats.registry import open_log
    from mavpost.sim.flight import simulate_flight

    def read(folder: Path) -> tuple[Any, dict[str, Any]]:
        log = open_log([folder / "flight.mcap", folder / "flight.obs", folder / "flight.nav"])
        return log, dict(np.load(folder / "truth.npz"))

    if keep is not None:
        folder = keep / f"{seed}_{'full' if full else 'short'}"
        if (folder / "done").exists():
            log, z = read(folder)
            return log, z, 0.0
        t = time.perf_counter()
        simulate_flight(_sim_config(full), seed, folder, progress=False)
        t_sim = time.perf_counter() - t
        (folder / "done").write_text("")
        log, z = read(folder)
        return log, z, t_sim
    with tempfile.TemporaryDirectory(prefix=f"consistency{seed}_") as tmp:
        t = time.perf_counter()
        simulate_flight(_sim_config(full), seed, Path(tmp), progress=False)
        t_sim = time.perf_counter() - t
        log, z = read(Path(tmp))
    return log, z, t_sim


def one_seed(seed: int, variants: tuple[str, ...], full: bool, keep: Path | None = None,
             overrides: tuple[tuple[str, float], ...] = ()) -> dict[str, Any]:
    """Simulate one flight (or take it from ``keep``), run the variants (each a name,
    optionally ``name@key=value,...`` with filter-key overrides), return NEES/NIS counts
    and the error RMS per variant."""
    from dataclasses import replace

    from mavpost.fusion.config import load_config
    from mavpost.fusion.filter import run_filter
    from mavpost.gnss.config import GNSS_MODEL_FIELDS
    from tests.flights import truth_errors

    out: dict[str, Any] = {"seed": seed}
    log, z, out["t_sim_s"] = _flight(seed, full, keep)
    out["duration_s"] = float(z["traj_t_gps_s"][-1] - z["traj_t_gps_s"][0])
    for v in variants:
        t = time.perf_counter()
        name, _, extra = v.partition("@")
        kw = dict(overrides)
        kw.update({a.split("=")[0]: float(a.split("=")[1]) for a in extra.split(",") if a})
        cfg = load_config(name, log.meta.sensor_specs)
        gk = {k: kw.pop(k) for k in list(kw) if k in GNSS_MODEL_FIELDS}
        cfg = replace(cfg, gnss=replace(cfg.gnss, **gk), **kw)
        res = run_filter(log, cfg)
        t_run = time.perf_counter() - t
        tab = res.solution.table
        t_from = float(res.config["t_heading_valid_gps_s"]) - float(z["traj_t_gps_s"][0])
        e = truth_errors(tab, z, max(t_from, 0.0))
        s = {"att": (np.radians(e["att_deg"]), np.radians(e["att_sigma_deg"])),
             "vel": (e["vel"], e["vel_sigma"]), "pos": (e["pos"], e["pos_sigma"])}
        rec: dict[str, Any] = {"t_run_s": t_run,
                               "pos_ss": np.sum(e["pos"] ** 2, axis=0).tolist(),
                               "vel_ss": np.sum(e["vel"] ** 2, axis=0).tolist(),
                               "n_err": len(e["pos"])}
        for b in BLOCKS:
            rec[b] = _stats_nees(*s[b])
        for kind in ("pr", "tdcp", "doppler"):
            rec[kind] = _stats_nis(res.measurements, kind)
        out[v] = rec
    return out


def _merge(recs: list[dict[str, Any]], v: str, key: str) -> dict[str, Any]:
    acc: dict[str, Any] = {}
    for r in recs:
        for k, x in r[v][key].items():
            if isinstance(x, list):
                acc[k] = np.add(acc.get(k, 0.0), x)
            else:
                acc[k] = acc.get(k, 0) + x
    return acc


def _pct(a: float, n: float) -> str:
    return f"{100.0 * a / n:.1f} %" if n else "–"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=101)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--variants", default="tdcp20,tdcp17")
    ap.add_argument("--full", action="store_true",
                    help="the sample flight's 14-minute profile instead of the 5.5-minute one")
    ap.add_argument("--cache", type=Path, default=None,
                    help="folder keeping each seed's counts (a rerun skips seeds done)")
    ap.add_argument("--flights", type=Path, default=None,
                    help="folder keeping the simulated flights (a rerun reads them back)")
    ap.add_argument("--section", default="filter-consistency",
                    help="RESULTS.md section to write (e.g. filter-consistency-tau for a "
                         "sensitivity run)")
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    variants = tuple(args.variants.split(","))
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    recs: list[dict[str, Any]] = []
    def cached(seed: int) -> Path | None:
        tag = f"{seed}_{'full' if args.full else 'short'}_{'-'.join(variants)}.json"
        return None if args.cache is None else args.cache / tag

    todo = []
    for s in seeds:
        c = cached(s)
        if c is not None and c.exists():
            recs.append(json.loads(c.read_text()))
        else:
            todo.append(s)
    if args.cache is not None:
        args.cache.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        futs = [ex.submit(one_seed, s, variants, args.full, args.flights) for s in todo]
        for f in futs:
            r = f.result()
            c = cached(r["seed"])
            if c is not None:
                c.write_text(json.dumps(r))
            recs.append(r)
            print(f"seed {r['seed']}: " + "; ".join(
                f"{v} NEES in band att {_pct(r[v]['att']['in'], r[v]['att']['n'])} "
                f"vel {_pct(r[v]['vel']['in'], r[v]['vel']['n'])} "
                f"pos {_pct(r[v]['pos']['in'], r[v]['pos']['n'])}, NIS tdcp "
                f"{_pct(r[v]['tdcp']['in'], r[v]['tdcp']['n'])} pr "
                f"{_pct(r[v]['pr']['in'], r[v]['pr']['n'])}" for v in variants), flush=True)
    wall = time.perf_counter() - t0
    dur = float(np.mean([r["duration_s"] for r in recs]))
    nees_lines = ["| variant | block | epochs | inside 95 % band | below | above | mean NEES "
                  "(3) | mean(e/σ) per axis | std(e/σ) per axis |",
                  "|---|---|---|---|---|---|---|---|---|"]
    nis_lines = ["| variant | measurement | updates | inside 95 % band | below | above | "
                 "mean NIS (1) |", "|---|---|---|---|---|---|---|"]
    for v in variants:
        for b in BLOCKS:
            a = _merge(recs, v, b)
            n = a["n"]
            mean_z = a["z"] / n
            sd = np.sqrt(a["z2"] / n - mean_z ** 2)
            nees_lines.append(
                f"| {v} | {b} | {n} | {_pct(a['in'], n)} | {_pct(a['lo'], n)} | "
                f"{_pct(a['hi'], n)} | {a['sum'] / n:.2f} | "
                + " / ".join(f"{x:+.2f}" for x in mean_z) + " | "
                + " / ".join(f"{x:.2f}" for x in sd) + " |")
        for kind in ("pr", "tdcp", "doppler"):
            a = _merge(recs, v, kind)
            if not a["n"]:
                continue
            n = a["n"]
            nis_lines.append(f"| {v} | {kind} | {n} | {_pct(a['in'], n)} | "
                             f"{_pct(a['lo'], n)} | {_pct(a['hi'], n)} | "
                             f"{a['sum'] / n:.3f} |")
    err_lines = ["| variant | velocity RMS N / E / D m/s | position RMS N / E / D m |",
                 "|---|---|---|"]
    for v in variants:
        ne = sum(r[v]["n_err"] for r in recs)
        vr = np.sqrt(np.sum([r[v]["vel_ss"] for r in recs], axis=0) / ne)
        pr = np.sqrt(np.sum([r[v]["pos_ss"] for r in recs], axis=0) / ne)
        err_lines.append(f"| {v} | " + " / ".join(f"{x:.3f}" for x in vr) + " | "
                         + " / ".join(f"{x:.2f}" for x in pr) + " |")
    run_s = {v: float(np.mean([r[v]["t_run_s"] for r in recs])) for v in variants}
    t_sim = float(np.mean([r["t_sim_s"] for r in recs]))
    text = "\n".join([
        f"<!-- {args.section}:start -->",
        "## Forward filter consistency over simulated flights "
        "(`benchmarks/bench_filter_consistency.py`)", "",
        f"Machine: {machine()}.  ",
        f"Command: `python benchmarks/bench_filter_consistency.py --seeds {args.seeds} "
        f"--first-seed {args.first_seed} --jobs {args.jobs} --variants {args.variants}"
        f"{' --full' if args.full else ''}"
        f"{'' if args.section == 'filter-consistency' else ' --section ' + args.section}"
        f" --write`.  {len(recs)} flights, seeds "
        f"{seeds[0]}–{seeds[-1]}, {dur:.0f} s each "
        f"({PROFILE_WORDS[args.full]}); "
        "the filter on the log's datasheet figures; errors against truth.npz at 10 Hz "
        "from the time the heading is known.  NEES from the solution's diagonal 1σ "
        f"(χ²(3) band {NEES_BAND[0]:.3f}–{NEES_BAND[1]:.2f}); NIS per scalar update "
        f"(χ²(1) band {NIS_BAND[0]:.5f}–{NIS_BAND[1]:.2f}), used and gated rows.  "
        f"Mean per flight on a shared machine: simulation {t_sim:.0f} s, filter "
        + ", ".join(f"{v} {t:.1f} s" for v, t in run_s.items())
        + f" (this invocation {wall / 60:.1f} min wall; seeds in --cache are not rerun).",
        "",
        *nees_lines, "", *nis_lines, "", "Errors against the truth over all flights "
        "(same epochs as the NEES):", "", *err_lines, f"<!-- {args.section}:end -->"])
    print(text)
    if args.write:
        write_section(f"<!-- {args.section}:start -->", f"<!-- {args.section}:end -->", text)


if __name__ == "__main__":
    main()
