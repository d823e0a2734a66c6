"""The HTML report: one self-contained file a user can send to a colleague.

Every figure is a matplotlib figure rendered as SVG and embedded as a ``data:`` image
(no external fetch; an SVG shown as an image cannot run script, and its element ids
cannot clash with the page's).  The page holds no script at all and says so to the
browser: its Content-Security-Policy allows only inline style and ``data:`` images.
Every text taken from an input (names, comments, configuration, metadata) is escaped
with :func:`html.escape`.  A section whose data the inputs lack is kept with a note
that says what is missing — never filled with made-up numbers.

Sections: summary and configuration; the Table-1 comparison (with per-phase statistics
and NEES); roll angle and satellites tracked (Figure 4 of the source paper); attitude
errors (Figure 5); cumulative frequencies (Figure 6); position and velocity errors;
ground track; sky plot and per-satellite measurement use; innovations with ±3σ;
estimated biases and drifts; planner replays.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from mavpost import __version__
from mavpost.evaluate.align import ATT_ERR, POS_ERR, VEL_ERR, has_attitude
from mavpost.evaluate.compare import Comparison, table1_rows
from mavpost.evaluate.gnss_use import GnssUse
from mavpost.evaluate.stats import cumulative_frequency, quantity_series
from mavpost.fileio import atomic_output, jsonable
from mavpost.geo.frames import ned_from_ecef
from mavpost.log import FlightLog, NavSolution
from mavpost.reports import figures
from mavpost.reports.replays import PlannerReplay, replay_figure, summary_rows

MAX_POINTS = 4000
"""Samples per line in a time-series figure (longer series are thinned evenly)."""

CSP = "default-src 'none'; style-src 'unsafe-inline'; img-src data:"

SECTIONS = (
    ("summary", "Summary and configuration"),
    ("table1", "Comparison with the reference (Table 1)"),
    ("fig4", "Roll angle and satellites tracked (Figure 4)"),
    ("fig5", "Attitude errors (Figure 5)"),
    ("fig6", "Cumulative frequencies of the attitude errors (Figure 6)"),
    ("posvel", "Position and velocity errors"),
    ("track", "Ground track"),
    ("gnss", "Satellite sky plot and measurement use"),
    ("innovations", "Innovations with ±3σ"),
    ("states", "Estimated biases and drifts"),
    ("planning", "Planner replays"),
)
"""Section ids and titles, in order; every report has each of them (with a note when
the inputs lack its data)."""

STATE_PREFIXES = ("bg_", "ba_", "dg_", "drift", "clk", "sf_")
"""Solution columns shown as estimated sensor states."""


@dataclass(frozen=True)
class ReportInputs:
    """What a report is made of.

    Attributes:
        solutions: the solutions (one name each in ``names``).
        names: display names, same length.
        reference: the reference, or None.
        comparison: the comparison of the solutions with the reference, or None.
        log: the flight log (metadata, GNSS observations), or None.
        gnss: measurement use of the log's GNSS data, or None.
        gnss_note: why ``gnss`` is None (shown in its section).
        innovations: per solution name, a table with ``t_gps_s, kind, value, sigma``
            (the filter's innovations), when the estimator gave them.
        measurement_use: per solution name, per satellite ``sat, offered, used,
            rejected, slips`` of a filter's GNSS measurements.
        planner_replays: per replay name, a planner replay (the JSON of
            ``mavpost plan replay --json``, :mod:`mavpost.reports.replays`), when given.
        options: the options of the command, echoed in the summary.
        title: the page title.
    """

    solutions: tuple[NavSolution, ...]
    names: tuple[str, ...]
    reference: NavSolution | None = None
    comparison: Comparison | None = None
    log: FlightLog | None = None
    gnss: GnssUse | None = None
    gnss_note: str = ""
    innovations: Mapping[str, Any] = field(default_factory=dict)
    measurement_use: Mapping[str, Any] = field(default_factory=dict)
    planner_replays: Mapping[str, PlannerReplay] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)
    title: str = "mavpost report"


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _thin(n: int, limit: int = MAX_POINTS) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / limit))))


def _img(fig: Figure, fig_id: str, caption: str) -> str:
    svg = figures.svg_text(fig).encode("utf-8")
    data = base64.b64encode(svg).decode("ascii")
    return (f'<figure id="{_e(fig_id)}"><img class="figure" alt="{_e(caption)}" '
            f'src="data:image/svg+xml;base64,{data}"><figcaption>{_e(caption)}'
            "</figcaption></figure>")


def _note(text: str) -> str:
    return f'<p class="note">{_e(text)}</p>'


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return "–" if not np.isfinite(v) else f"{v:.{digits}f}"
    return _e(v)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    """A table from already escaped cells."""
    c = f' class="{cls}"' if cls else ""
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{x}</td>" for x in r) + "</tr>" for r in rows)
    return f"<table{c}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


# --- sections ---------------------------------------------------------------------------


def _span(sol: NavSolution) -> str:
    t = sol.table["t_gps_s"].to_numpy(np.float64)
    return f"{t.min():.2f} – {t.max():.2f}" if len(t) else "–"


def _summary(inp: ReportInputs) -> str:
    rows = []
    for name, sol in zip(inp.names, inp.solutions, strict=True):
        pos = sol.table[["lat_rad", "lon_rad", "h_m"]].notna().all(axis=1)
        rows.append([_e(name), _e(sol.config.get("filter", sol.config.get("source", "–"))),
                     str(len(sol)), str(int((~pos).sum())), _e(_span(sol)),
                     _e(sol.config.get("point", "body")),
                     "yes" if has_attitude(sol) else "no"])
    parts = ["<p>Made by mavpost " + _e(__version__) + ".</p>",
             _table(["solution", "estimator", "epochs", "epochs without position",
                     "GPS time span [s]", "point", "attitude"], rows)]
    if inp.reference is not None:
        ref = inp.reference
        parts.append(f"<p>Reference: <b>{_e(ref.name)}</b>, {len(ref)} samples, "
                     f"{_e(_span(ref))} s GPS, "
                     f"{'with' if has_attitude(ref) else 'without'} attitude.</p>")
    else:
        parts.append(_note("No reference given: the comparison sections are omitted."))
    if inp.log is not None:
        m = inp.log.meta
        facts = [["sources", _e(", ".join(m.sources) or "–")],
                 ["channels", _e(", ".join(inp.log.channels()) or "–")],
                 ["marker", _e(m.marker or "–")], ["receiver", _e(m.receiver or "–")],
                 ["lever arm IMU→antenna [m]", _e(m.lever_arm_ba_b_m)]]
        parts.append("<h3>Log</h3>" + _table(["", ""], facts))
        extra = json.dumps(jsonable(dict(m.extra), "metadata", default=str), indent=1,
                           ensure_ascii=False)[:20000]
        parts.append(f"<details><summary>log metadata</summary><pre>{_e(extra)}</pre>"
                     "</details>")
    if inp.options:
        parts.append("<h3>Options</h3><pre>" + _e(json.dumps(
            jsonable(dict(inp.options), "options", default=str), indent=1)) + "</pre>")
    for name, sol in zip(inp.names, inp.solutions, strict=True):
        cfg = json.dumps(jsonable(dict(sol.config), "config", default=str), indent=1,
                         ensure_ascii=False)
        parts.append(f"<details><summary>configuration of {_e(name)}</summary>"
                     f"<pre>{_e(cfg)}</pre></details>")
    return "".join(parts)


def _table1(inp: ReportInputs) -> str:
    c = inp.comparison
    if c is None:
        return _note("No reference given: nothing to compare with.")
    header, rows = table1_rows(c, inp.names)
    cells = [[_e(label), *(_fmt(v, 1 if "[%]" in label else (2 if "°" in label else 3))
                           for v in vals)] for label, vals in rows]
    parts = [_table(["error", *(_e(h) for h in header)], cells, "table1")
             if cells else _note("No quantity could be compared.")]
    facts = []
    for name, s in zip(inp.names, c.solutions, strict=True):
        al = s.aligned
        b = al.boresight
        bs = ("–" if b.source not in ("estimated", "given") else
              " / ".join(f"{np.degrees(x):.3f}" for x in b.euler_rad) + f"° ({b.source}"
              + (f" against {_e(b.from_solution)}" if b.from_solution else "") + ")")
        facts.append([_e(name), str(al.n_matched), str(al.n_no_position), _e(al.point), bs,
                      f"{al.time_offset_s * 1e3:.1f} ms ({_e(al.time_offset_source)})",
                      "<br>".join(_e(n) for n in dict.fromkeys(al.notes)) or "–"])
    parts.append(_table(["solution", "epochs compared", "epochs without position",
                         "point compared", "boresight roll/pitch/yaw", "time offset",
                         "notes"], facts))
    ph_rows = []
    for name, s in zip(inp.names, c.solutions, strict=True):
        for ph, st in s.phases.items():
            att = st.get("attitude_deg", {})
            pos = st.get("position_m", {}).get("horizontal", {})
            vel = st.get("velocity_mps", {}).get("3d", {})
            ph_rows.append([_e(name), _e(ph), str(st["epochs"]),
                            *(_fmt(att.get(a, {}).get("sigma"), 2)
                              for a in ("roll", "pitch", "yaw")),
                            _fmt(pos.get("rms")), _fmt(vel.get("rms"))])
    if ph_rows:
        parts.append(f"<h3>Per flight phase ({_e(c.phase_source)})</h3>" + _table(
            ["solution", "phase", "epochs", "roll 1σ [°]", "pitch 1σ [°]", "yaw 1σ [°]",
             "horizontal RMS [m]", "3-D velocity RMS [m/s]"], ph_rows))
    n_rows = []
    for name, s in zip(inp.names, c.solutions, strict=True):
        for q, d in s.nees.items():
            n_rows.append([_e(name), _e(q), str(d["dof"]), str(d["n"]), _fmt(d["mean"], 2),
                           _fmt(100 * d["frac_in_95"], 1)])
    if n_rows:
        parts.append("<h3>Consistency (NEES of the solution's own 1σ)</h3>" + _table(
            ["solution", "quantity", "dof", "epochs", "mean NEES", "inside 95 % [%]"],
            n_rows))
    else:
        parts.append(_note("No NEES: the solutions carry no 1σ for the quantities compared."))
    return "".join(parts)


def _fig4(inp: ReportInputs) -> str:
    roll_src = next(((n, s) for n, s in zip(inp.names, inp.solutions, strict=True)
                     if has_attitude(s)), None)
    if roll_src is None and inp.reference is not None and has_attitude(inp.reference):
        roll_src = (f"reference {inp.reference.name}", inp.reference)
    if inp.gnss is not None:
        t_s, n_s, src = inp.gnss.t_epochs_gps_s, inp.gnss.n_sats_tracked, "the log"
    else:
        withn = next((s for s in inp.solutions if "n_sat" in s.table.columns), None)
        if withn is None:
            t_s, n_s, src = np.zeros(0), np.zeros(0), ""
        else:
            t_s = withn.table["t_gps_s"].to_numpy(np.float64)
            n_s, src = withn.table["n_sat"].to_numpy(np.float64), f"solution {withn.name}"
    if roll_src is None:
        return _note("No solution or reference has attitude: no roll angle to show.")
    name, sol = roll_src
    t = sol.table["t_gps_s"].to_numpy(np.float64)
    sl = _thin(len(t))
    day = np.floor(t[0] / 86400.0) * 86400.0
    fig = figures.roll_and_satellites(t[sl] - day, sol.table["roll_rad"].to_numpy()[sl],
                                      np.asarray(t_s) - day, n_s)
    note = "" if src else _note("Satellites tracked: neither a log nor a solution gives them.")
    return _img(fig, "fig-roll-satellites", f"Roll angle ({name}) and satellites tracked"
                + (f" ({src})" if src else "")) + note


def _att_compared(inp: ReportInputs) -> list[tuple[str, Any]]:
    if inp.comparison is None:
        return []
    return [(n, s) for n, s in zip(inp.names, inp.comparison.solutions, strict=True)
            if "attitude_deg" in s.stats]


def _fig5(inp: ReportInputs) -> str:
    sel = _att_compared(inp)
    if not sel:
        return _note(_why_no_attitude(inp))
    series = {}
    for n, s in sel:
        e = s.aligned.errors
        sl = _thin(len(e))
        series[n] = (e["t_gps_s"].to_numpy()[sl], e[list(ATT_ERR)].to_numpy()[sl])
    return _img(figures.attitude_errors(series), "fig-attitude-errors",
                "Attitude errors against the reference (solution minus reference)")


def _why_no_attitude(inp: ReportInputs) -> str:
    if inp.comparison is None:
        return "No reference given: no attitude errors."
    if not inp.comparison.reference_has_attitude:
        return "The reference has no attitude: position and velocity only."
    return "No solution has attitude: position and velocity only."


def _fig6(inp: ReportInputs) -> str:
    sel = _att_compared(inp)
    if not sel:
        return _note(_why_no_attitude(inp))
    curves: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for n, s in sel:
        ser = quantity_series(s.aligned.errors[s.aligned.errors["matched"]], "attitude_deg")
        curves[n] = {}
        for axis, x in ser.items():
            lv, fr = cumulative_frequency(x)
            sl = _thin(len(lv))
            curves[n][axis] = (lv[sl], fr[sl])
    return _img(figures.cumulative_frequencies(curves), "fig-cumulative-frequency",
                "Relative cumulative frequency of |attitude error|")


def _posvel(inp: ReportInputs) -> str:
    c = inp.comparison
    if c is None:
        return _note("No reference given: no position or velocity errors.")
    out = []
    for cols, unit, q, fid in ((POS_ERR, "m", "position", "fig-position-errors"),
                               (VEL_ERR, "m/s", "velocity", "fig-velocity-errors")):
        series = {}
        for n, s in zip(inp.names, c.solutions, strict=True):
            e = s.aligned.errors
            sl = _thin(len(e))
            m = e[list(cols)].to_numpy()
            if np.isfinite(m).any():
                series[n] = (e["t_gps_s"].to_numpy()[sl], m[sl])
        if series:
            out.append(_img(figures.ned_errors(series, unit=unit, quantity=q), fid,
                            f"{q.capitalize()} errors against the reference ({unit})"))
        else:
            out.append(_note(f"No solution has a {q} to compare."))
    return "".join(out)


def _track(inp: ReportInputs) -> str:
    tracks: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    items = list(zip(inp.names, inp.solutions, strict=True))
    if inp.reference is not None:
        items.append((f"reference {inp.reference.name}", inp.reference))
    origin = None
    for n, s in items:
        r = s.r_eb_e()
        r = r[np.isfinite(r).all(axis=1)]
        if not len(r):
            continue
        if origin is None:
            origin = r[0]
        ned = np.atleast_2d(ned_from_ecef(r[_thin(len(r))], origin))
        tracks[n] = (ned[:, 1], ned[:, 0])
    if not tracks:
        return _note("No solution has a position.")
    return _img(figures.ground_track(tracks), "fig-ground-track",
                "Ground track (east/north from the first position)")


def _filter_use(inp: ReportInputs) -> str:
    parts = []
    for k, (name, per) in enumerate(inp.measurement_use.items()):
        parts.append(_img(figures.satellite_use(
            per["sat"].tolist(), {"used": per["used"].to_numpy(), "rejected": per[
                "rejected"].to_numpy(), "slips": per["slips"].to_numpy()}),
            f"fig-filter-use-{k}", f"GNSS measurements of {name} per satellite: used, "
            "rejected by its innovation test, phase slips"))
        rows = [[_e(r.sat), str(r.offered), str(r.used), str(r.rejected), str(r.slips)]
                for r in per.itertuples()]
        parts.append(_table(["satellite", "measurements", "used", "rejected", "slips"], rows))
    return "".join(parts)


def _gnss(inp: ReportInputs) -> str:
    g = inp.gnss
    if g is None:
        return _note(inp.gnss_note or "No log with GNSS observations given (--log): no sky "
                     "plot or measurement use.") + _filter_use(inp)
    sky = g.sky[np.isfinite(g.sky["el_rad"])]
    sky = sky.iloc[_thin(len(sky), 20000)]
    parts = [_img(figures.sky_plot(sky["sat"].to_numpy(), sky["az_rad"].to_numpy(),
                                   sky["el_rad"].to_numpy()), "fig-sky-plot",
                  "Satellite sky plot (from the log's observations and ephemerides)")]
    per = g.per_satellite
    parts.append(_img(figures.satellite_use(
        per["sat"].tolist(), {"used": per["used"].to_numpy(), "rejected":
                              per["rejected"].to_numpy(), "slips (LLI)":
                              per["slips_lli"].to_numpy()}), "fig-satellite-use",
        "Pseudoranges used and rejected (RAIM) by single point positioning, and the "
        "receiver's loss-of-lock flags, per satellite"))
    rows = [[_e(r.sat), str(r.observations), str(r.used), str(r.rejected), str(r.slips_lli)]
            for r in per.itertuples()]
    parts.append(_table(["satellite", "pseudoranges", "used", "rejected", "slips (LLI)"], rows))
    return "".join(parts) + _filter_use(inp)


def _innovations(inp: ReportInputs) -> str:
    if not inp.innovations:
        return _note("The solutions given carry no filter innovations (a GNSS-only solution "
                     "has none; a filter's process log holds them).")
    parts = []
    for k, (name, tab) in enumerate(inp.innovations.items()):
        for j, kind in enumerate(sorted(set(tab["kind"].astype(str)))):
            m = tab["kind"].astype(str) == kind
            sub = tab[m].iloc[_thin(int(m.sum()), MAX_POINTS)]
            parts.append(_img(figures.innovations(
                sub["t_gps_s"].to_numpy(), sub["value"].to_numpy(), sub["sigma"].to_numpy(),
                unit=str(sub["unit"].iloc[0]) if "unit" in sub else "", title=f"{name}: {kind}"),
                f"fig-innovations-{k}-{j}", f"Innovations of {name}: {kind}, with ±3σ"))
    return "".join(parts)


def _states(inp: ReportInputs) -> str:
    parts = []
    for k, (name, sol) in enumerate(zip(inp.names, inp.solutions, strict=True)):
        cols = [c for c in sol.table.columns if str(c).startswith(STATE_PREFIXES)
                and "sigma" not in str(c)]
        cols = [c for c in cols if np.isfinite(sol.table[c].to_numpy(np.float64)).any()]
        if not cols:
            continue
        sl = _thin(len(sol))
        series = {str(c): sol.table[c].to_numpy(np.float64)[sl] for c in cols[:12]}
        parts.append(_img(figures.states_over_time(sol.table["t_gps_s"].to_numpy()[sl], series,
                                                   title=f"Estimated states of {name}"),
                          f"fig-states-{k}", f"Estimated biases, drifts and clock of {name}"))
    return "".join(parts) or _note("No solution carries estimated biases or drifts.")


def _planning(inp: ReportInputs) -> str:
    if not inp.planner_replays:
        return _note("No planner replay given (--plan-replay, the JSON of "
                     "'mavpost plan replay --json').")
    parts = []
    for k, (name, rep) in enumerate(inp.planner_replays.items()):
        d = rep.doc
        cyc = rep.summary.get("cycles")
        cyc = cyc if isinstance(cyc, Mapping) else {}
        facts = (f"From {_e(rep.source)}: {_e(d.get('kind', '?'))} replay, "
                 f"poses: {_e(d.get('pose_source', '?'))}; frame: {_e(d.get('frame', '?'))}; "
                 f"scans {_e(d.get('n_scans', '?'))}, planning cycles "
                 f"{_e(cyc.get('planning_cycles', '?'))}, with a goal "
                 f"{_e(cyc.get('with_goal', '?'))}, straight path blocked "
                 f"{_e(cyc.get('straight_path_blocked', '?'))}.")
        rows = [[_e(x) for x in r] for r in summary_rows(rep)]
        parts.append(f"<h3>{_e(name)}</h3><p>{facts}</p>")
        parts.append(_table(["planner", "runs", "successes", "planning time [s]<br>"
                             "median / p90 / max", "time to first [s]<br>median / p90 / max",
                             "path length [m]<br>median / p90 / max",
                             "smallest clearance [m]<br>min / median"], rows)
                     if rows else _note("The replay holds no planner statistics."))
        parts.append(_img(replay_figure(rep.doc), f"fig-planning-{k}",
                          f"Planner replay {name}: planned paths and clearances"))
    return "".join(parts)


_BUILDERS: dict[str, Callable[[ReportInputs], str]] = {
    "summary": _summary, "table1": _table1, "fig4": _fig4, "fig5": _fig5, "fig6": _fig6,
    "posvel": _posvel, "track": _track, "gnss": _gnss, "innovations": _innovations,
    "states": _states, "planning": _planning,
}

_STYLE = """
body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;color:#222}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}
td,th{border:1px solid #bbb;padding:.2em .5em;text-align:right}
th{background:#eee}td:first-child{text-align:left}
img.figure{max-width:100%;height:auto;border:1px solid #eee}
figure{margin:.8em 0}figcaption{font-size:.85em;color:#555}
.note{color:#7a4b00;background:#fff6e0;padding:.3em .6em;border-left:3px solid #e0a000}
pre{background:#f6f6f6;padding:.5em;overflow:auto;max-height:24em;font-size:.8em}
nav a{margin-right:.8em}
"""


def render_html(inp: ReportInputs) -> str:
    """The report as one HTML document (module docstring)."""
    if len(inp.names) != len(inp.solutions):
        raise ValueError("one name per solution")
    nav = "".join(f'<a href="#{sid}">{_e(title)}</a>' for sid, title in SECTIONS)
    body = []
    for sid, title in SECTIONS:
        body.append(f'<section id="{sid}"><h2>{_e(title)}</h2>{_BUILDERS[sid](inp)}</section>')
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f'<meta http-equiv="Content-Security-Policy" content="{CSP}">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{_e(inp.title)}</title><style>{_STYLE}</style></head><body>"
            f"<h1>{_e(inp.title)}</h1><nav>{nav}</nav>{''.join(body)}</body></html>\n")


def write_html(path: str | Path, inp: ReportInputs) -> Path:
    """Write :func:`render_html` to ``path`` (temporary name, then rename)."""
    target = Path(path)
    text = render_html(inp)
    with atomic_output(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target
