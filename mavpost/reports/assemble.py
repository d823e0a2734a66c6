"""From solutions, a reference and a log to the inputs of a report (the work behind
``mavpost report html``): the comparison and the GNSS measurement use are computed here,
so the HTML assembly only draws."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import DataError
from mavpost.evaluate.align import AlignConfig
from mavpost.evaluate.compare import compare
from mavpost.evaluate.gnss_use import gnss_use
from mavpost.log import FlightLog, NavSolution
from mavpost.reports.html import ReportInputs
from mavpost.reports.replays import PlannerReplay


def report_inputs(solutions: Sequence[NavSolution], *, names: Sequence[str] | None = None,
                  reference: NavSolution | None = None, log: FlightLog | None = None,
                  align_config: AlignConfig | None = None,
                  measurements: Mapping[str, pd.DataFrame] | None = None,
                  options: Mapping[str, Any] | None = None,
                  planner_replays: Mapping[str, PlannerReplay] | None = None,
                  title: str = "mavpost report") -> ReportInputs:
    """Compare (when a reference is given), work out the GNSS measurement use (when a log
    with observations and ephemerides is given) and gather everything for
    :func:`~mavpost.reports.html.render_html`.  ``measurements``: per solution name, a
    filter's measurement records (``t_gps_s, sat, kind, used, reason, slip, innovation,
    innovation_var``), for its innovations and per-satellite use; ``planner_replays``:
    replays (:func:`~mavpost.reports.replays.read_replay_json`) by name.

    Raises:
        DataError: a solution does not overlap the reference (see
            :func:`~mavpost.evaluate.align.align`).
    """
    nm = tuple(names) if names else tuple(s.name for s in solutions)
    meas = {k: m for k, m in (measurements or {}).items() if len(m)}
    comp = compare(solutions, reference, align_config) if reference is not None else None
    use, note = None, ""
    if log is None:
        note = "No log given (--log): no sky plot or measurement use."
    elif log.gnss_obs is None or log.ephemeris is None:
        note = "The log holds no GNSS observations with ephemerides: no sky plot."
    else:
        try:
            use = gnss_use(log)
        except DataError as err:
            note = f"No sky plot: {err}"
    return ReportInputs(solutions=tuple(solutions), names=nm, reference=reference,
                        comparison=comp, log=log, gnss=use, gnss_note=note,
                        innovations={k: innovations_table(m) for k, m in meas.items()},
                        measurement_use={k: measurement_use(m) for k, m in meas.items()},
                        options=dict(options or {}),
                        planner_replays=dict(planner_replays or {}),
                        title=title)


def innovations_table(measurements: pd.DataFrame) -> pd.DataFrame:
    """A filter's measurement records as the report's innovation table (used ones):
    ``t_gps_s, kind, value, sigma, unit`` (kind named in words)."""
    m = measurements[measurements["used"].astype(bool)]
    kinds = m["kind"].astype(str)
    words = {"pr": "pseudorange", "tdcp": "carrier-phase range change", "doppler": "Doppler"}
    units = {"pr": "m", "tdcp": "m", "doppler": "m/s"}
    return pd.DataFrame({"t_gps_s": m["t_gps_s"].to_numpy(np.float64),
                         "kind": kinds.map(lambda k: words.get(k, k)).to_numpy(),
                         "value": m["innovation"].to_numpy(np.float64),
                         "sigma": np.sqrt(m["innovation_var"].to_numpy(np.float64)),
                         "unit": kinds.map(lambda k: units.get(k, "")).to_numpy()})


def measurement_use(measurements: pd.DataFrame) -> pd.DataFrame:
    """Per satellite: the filter's measurements ``offered``, ``used``, ``rejected`` (by its
    innovation test) and ``slips`` (phase slips it flagged), over every kind."""
    m = measurements.assign(sat=measurements["sat"].astype(str),
                            used=measurements["used"].astype(bool),
                            rejected=measurements["reason"].astype(str) == "gate",
                            slips=measurements["slip"].astype(bool))
    out = m.groupby("sat").agg(offered=("used", "size"), used=("used", "sum"),
                               rejected=("rejected", "sum"), slips=("slips", "sum"))
    return out.reset_index().astype({"offered": np.int64, "used": np.int64,
                                     "rejected": np.int64, "slips": np.int64})
