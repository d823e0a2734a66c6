"""The demo: the main job on the bundled sample flight.

It reads the sample flight (RINEX observation and navigation files and the MCAP log),
runs the estimators of :data:`DEFAULT_ESTIMATORS` on it (the 17- and 20-state GNSS/INS
filters aided by pseudoranges and time-differenced carrier phase, and the GTSAM
smoother seeded by the 20-state filter; the GNSS-only solution on request) and writes
each solution as a solution CSV (the filters at 10 Hz, the smoother at the 4 Hz GNSS
epochs), compares them with the flight's reference navigation system (boresight
estimated, the antenna lever arm from the log), and writes the comparison as JSON and
the HTML report.  Adding an estimator to the demo is one :class:`Estimator` entry.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from mavpost import __version__
from mavpost.errors import ConfigError, DataError
from mavpost.evaluate.align import AlignConfig
from mavpost.evaluate.compare import Comparison, comparison_json, format_table1
from mavpost.fileio import atomic_output, jsonable
from mavpost.formats.registry import open_log
from mavpost.formats.solution_csv import write_solution_csv
from mavpost.gnss.pipeline import GnssConfig, gnss_solution
from mavpost.log import FlightLog, NavSolution
from mavpost.reports.assemble import report_inputs
from mavpost.reports.html import write_html
from mavpost.sample_data import sample_data_dir

SAMPLE_FILES = ("flight.obs", "flight.nav", "flight.mcap")


@dataclass(frozen=True)
class EstimatorRun:
    """What an estimator gave: its solution and, for a filter or smoother, its
    measurement records (``t_gps_s, sat, kind, used, reason, slip, innovation,
    innovation_var, sigma``); ``result``: the estimator's full result (a forward
    filter's :class:`~mavpost.fusion.filter.FilterResult` at the IMU rate, for the
    estimators run after it)."""

    solution: NavSolution
    measurements: pd.DataFrame | None = None
    result: Any = None


@dataclass(frozen=True)
class Estimator:
    """One estimator the demo runs.

    Attributes:
        name: its short name (solution file ``<name>_solution.csv``, table column).
        description: what it is, in words.
        run: ``run(log, done) -> EstimatorRun``; ``done``: the runs of the estimators
            before it, by name (a smoother takes its seed from a filter there).
    """

    name: str
    description: str
    run: Callable[[FlightLog, Mapping[str, EstimatorRun]], EstimatorRun]


REPORT_RATE_HZ = 10.0
"""Filter solutions are written and compared at this rate (the IMU's 100 Hz thinned)."""

SMOOTHER_SEED = "tdcp20"
"""The forward filter whose result seeds the smoother (run for it when not in the demo)."""


def _gnss_only(log: FlightLog, done: Mapping[str, EstimatorRun]) -> EstimatorRun:
    return EstimatorRun(gnss_solution(log, GnssConfig()))


def _run_filter(variant: str, log: FlightLog) -> Any:
    from mavpost.fusion.config import load_config
    from mavpost.fusion.filter import run_filter

    return run_filter(log, load_config(variant, log.meta.sensor_specs, toml_path=None))


def _filter(variant: str) -> Callable[[FlightLog, Mapping[str, EstimatorRun]], EstimatorRun]:
    def run(log: FlightLog, done: Mapping[str, EstimatorRun]) -> EstimatorRun:
        from mavpost.fusion.filter import resample

        full = _run_filter(variant, log)
        res = resample(full, REPORT_RATE_HZ)
        return EstimatorRun(res.solution, res.measurements, full)
    return run


def _smoother(log: FlightLog, done: Mapping[str, EstimatorRun]) -> EstimatorRun:
    from mavpost.fusion.smoother import run_smoother

    prev = done.get(SMOOTHER_SEED)
    seed = prev.result if prev is not None and prev.result is not None else \
        _run_filter(SMOOTHER_SEED, log)
    res = run_smoother(log, filter_result=seed)
    sol = NavSolution(res.solution.table, res.solution.name, dict(res.solution.config))
    return EstimatorRun(sol, res.measurements)


ESTIMATORS: tuple[Estimator, ...] = (
    Estimator("tdcp17", "GNSS/INS filter, 17 states, pseudorange and time-differenced "
              "carrier phase", _filter("tdcp17")),
    Estimator("tdcp20", "GNSS/INS filter, 20 states (gyro drifts too)", _filter("tdcp20")),
    Estimator("smoother", "GTSAM factor-graph smoother over the whole flight, seeded by "
              "the 20-state filter", _smoother),
    Estimator("gnss", "GNSS only: single point positions, carrier-phase (TDCP) velocities",
              _gnss_only),
)
"""The estimators the demo knows, in the order of the table; adding one is one entry."""

DEFAULT_ESTIMATORS: tuple[Estimator, ...] = ESTIMATORS[:3]
"""What ``mavpost demo`` runs unless told: the two filters and the smoother."""


@dataclass(frozen=True)
class DemoResult:
    """What the demo wrote and measured.

    Attributes:
        outdir: the output folder.
        files: the files written.
        report: the HTML report.
        comparison: the solutions against the reference (None: no reference).
        names: the solution names, in order.
        table: the Table-1 text.
    """

    outdir: Path
    files: tuple[Path, ...]
    report: Path
    comparison: Comparison | None
    names: tuple[str, ...]
    table: str


def load_sample_flight() -> FlightLog:
    """The bundled sample flight as one :class:`~mavpost.log.FlightLog`."""
    d = sample_data_dir()
    return open_log([d / f for f in SAMPLE_FILES])


def select_estimators(names: Sequence[str] = ()) -> tuple[Estimator, ...]:
    """The estimators named (all when none); ConfigError names the known ones."""
    if not names:
        return DEFAULT_ESTIMATORS
    known = {e.name: e for e in ESTIMATORS}
    bad = [n for n in names if n not in known]
    if bad:
        raise ConfigError(f"unknown estimator {', '.join(bad)}: choose from "
                          f"{', '.join(known)}")
    return tuple(known[n] for n in dict.fromkeys(names))


def run_demo(outdir: str | Path, *, progress: Callable[[str], None] | None = None,
             estimators: tuple[Estimator, ...] = DEFAULT_ESTIMATORS) -> DemoResult:
    """Process the sample flight into ``outdir`` (created if needed).

    Writes ``<name>_solution.csv`` per estimator, ``compare.json`` (the statistics),
    ``report.html`` and ``demo_summary.json``.  ``progress`` gets one line per step.
    """
    say = progress or (lambda _msg: None)
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise DataError(f"{out} is a file: give a folder for the demo's results")
    out.mkdir(parents=True, exist_ok=True)
    n_steps = len(estimators) + 3
    say(f"[1/{n_steps}] reading the sample flight ({', '.join(SAMPLE_FILES)})")
    log = load_sample_flight()
    files: list[Path] = []
    sols: list[NavSolution] = []
    measurements: dict[str, pd.DataFrame] = {}
    done: dict[str, EstimatorRun] = {}
    for k, est in enumerate(estimators):
        say(f"[{k + 2}/{n_steps}] {est.name}: {est.description}")
        run = est.run(log, done)
        done[est.name] = run
        sols.append(run.solution)
        if run.measurements is not None:
            measurements[est.name] = run.measurements
        files.append(write_solution_csv(out / f"{est.name}_solution.csv", run.solution))
    names = tuple(e.name for e in estimators)
    say(f"[{n_steps - 1}/{n_steps}] comparing with the reference system "
        "(boresight estimated, lever arm from the log)")
    cfg = AlignConfig(boresight="estimate", antenna_lever_arm_b_m=log.meta.lever_arm_ba_b_m)
    options = {"input": [str(sample_data_dir() / f) for f in SAMPLE_FILES],
               "estimators": {e.name: e.description for e in estimators},
               "boresight": "estimate", "lever_arm_ba_b_m": log.meta.lever_arm_ba_b_m}
    inp = report_inputs(sols, names=names, reference=log.reference, log=log,
                        align_config=cfg, options=options, measurements=measurements,
                        title="mavpost demo: the sample flight")
    comp = inp.comparison
    doc: dict[str, Any] | None = comparison_json(comp, names) if comp is not None else None
    if doc is not None:
        path = out / "compare.json"
        with atomic_output(path) as tmp:
            tmp.write_text(json.dumps(jsonable(doc, "comparison"), indent=1) + "\n")
        files.append(path)
    say(f"[{n_steps}/{n_steps}] writing the report")
    report = write_html(out / "report.html", inp)
    files.append(report)
    summary: dict[str, Any] = {
        "mavpost": __version__,
        "input": options["input"],
        "solutions": {n: {"file": f.name, "epochs": len(s),
                          "epochs_without_position": int(
                              s.table[["lat_rad", "lon_rad", "h_m"]].isna().any(axis=1).sum()),
                          "config": dict(s.config)}
                      for n, s, f in zip(names, sols, files, strict=False)},
        "comparison": doc,
    }
    path = out / "demo_summary.json"
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(jsonable(summary, "demo summary"), indent=1) + "\n")
    files.append(path)
    table = format_table1(comp, names) if comp is not None else \
        "the sample flight has no reference: nothing compared"
    return DemoResult(out, tuple(files), report, comp, names, table)
