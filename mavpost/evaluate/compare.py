"""Several solutions against one reference: alignment, statistics, the Table-1 view, JSON.

:func:`compare` aligns each solution (:func:`~mavpost.evaluate.align.align`) and computes
its statistics over the whole flight and per phase
(:mod:`mavpost.evaluate.stats`).  :func:`comparison_json` is the machine-readable result
(``solutions[i].name``, ``solutions[i].attitude_deg.roll.sigma`` …; quantities that were
not compared are absent), :func:`table1_rows` the rows of a table like the source
paper's Table 1 (attitude error 1σ per axis, one column per solution, then position and
velocity).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mavpost import __version__
from mavpost.evaluate.align import (
    ATT_SIGMA,
    BORESIGHT_FRAME,
    AlignConfig,
    Aligned,
    align,
    has_attitude,
)
from mavpost.evaluate.stats import (
    PHASES,
    detect_phases,
    error_statistics,
    nees,
    phases_from_intervals,
)
from mavpost.log import NavSolution


@dataclass(frozen=True)
class SolutionComparison:
    """One solution against the reference.

    Attributes:
        aligned: the alignment and its error table.
        stats: ``{quantity: {axis: {n, mean, sigma, rms, max, p50, …}}}`` over the flight.
        phases: ``{phase: stats}`` for the phases with compared epochs.
        phase_labels: (N,) phase of each solution epoch (``""`` unknown).
        nees: ``{position|velocity|attitude: {dof, n, mean, frac_in_95}}``.
    """

    aligned: Aligned
    stats: Mapping[str, Any]
    phases: Mapping[str, Any]
    phase_labels: np.ndarray
    nees: Mapping[str, Any]

    @property
    def name(self) -> str:
        """The solution's name."""
        return self.aligned.name


@dataclass(frozen=True)
class Comparison:
    """Solutions against one reference.

    Attributes:
        reference_name: the reference's name; reference_has_attitude: whether it has.
        config: the alignment options used.
        solutions: one :class:`SolutionComparison` per solution, in the order given.
        phase_source: ``"detected"`` or ``"given"``.
    """

    reference_name: str
    reference_has_attitude: bool
    config: AlignConfig
    solutions: tuple[SolutionComparison, ...] = field(default_factory=tuple)
    phase_source: str = "detected"


def compare(solutions: Sequence[NavSolution], reference: NavSolution,
            config: AlignConfig | None = None, *,
            phases: Mapping[str, tuple[float, float]] | None = None) -> Comparison:
    """Compare each solution with the reference.

    Args:
        solutions: the solutions (names must differ).
        reference: the reference.
        config: alignment options.
        phases: known flight phases ``{static|turns|straight|...: (start, end)}`` in GPS
            s; detected from the reference when None.
    Raises:
        DataError: a solution does not overlap the reference, or an estimate fails.
    """
    cfg = config or AlignConfig()
    out = []
    for al in one_boresight(solutions, reference, cfg):
        err = al.errors
        ok = err["matched"].to_numpy(bool)
        if phases is not None:
            labels = phases_from_intervals(err["t_gps_s"], phases)
        else:
            labels = detect_phases(err["t_gps_s"], err["ref_speed_mps"], err["ref_course_rad"])
        names = list(phases) if phases is not None else list(PHASES)
        per_phase = {}
        for ph in names:
            m = ok & (labels == ph)
            st = error_statistics(err, m) if m.any() else {}
            if st:
                per_phase[ph] = {"epochs": int(m.sum()), **st}
        out.append(SolutionComparison(al, error_statistics(err, ok), per_phase, labels,
                                      nees(err, ok)))
    return Comparison(reference.name, has_attitude(reference), cfg, tuple(out),
                      "given" if phases is not None else "detected")


def attitude_sigma_rad(sol: NavSolution) -> float:
    """Median over the epochs of the solution's own attitude 1σ (RMS of the three axes),
    rad; inf when it gives none."""
    tab = sol.table
    if not all(c in tab for c in ATT_SIGMA):
        return float("inf")
    sd = np.column_stack([tab[c].to_numpy(np.float64) for c in ATT_SIGMA])
    rms = np.sqrt(np.mean(sd ** 2, axis=1))
    ok = np.isfinite(rms) & (rms > 0)
    return float(np.median(rms[ok])) if ok.any() else float("inf")


def one_boresight(solutions: Sequence[NavSolution], reference: NavSolution,
                  cfg: AlignConfig) -> list[Aligned]:
    """Align every solution, with one boresight for the installation when it is estimated.

    The boresight is a property of how the two IMUs are mounted, not of a solution.  An
    estimate against a solution takes in that solution's constant attitude error, so
    estimating it once per solution would hide each one's constant error from its own
    statistics.  With ``cfg.boresight == "estimate"`` and several solutions with attitude,
    it is estimated against the one whose own attitude 1σ is smallest
    (:func:`attitude_sigma_rad`; the smoother, where there is one) and applied to every
    solution; ``Boresight.from_solution`` names that solution.
    """
    aligned = [align(sol, reference, cfg) for sol in solutions]
    est = [k for k, al in enumerate(aligned) if al.boresight.source == "estimated"]
    if len(est) < 2:
        return aligned
    k0 = min(est, key=lambda k: (attitude_sigma_rad(solutions[k]),
                                 aligned[k].boresight.spread_rad))
    b0 = aligned[k0].boresight
    name0 = aligned[k0].name
    shared = (f"one boresight for the installation, estimated against {name0!r} (the "
              "solution with the smallest attitude 1σ) and applied to every solution "
              "compared, so each keeps its own constant attitude error")
    given = replace(cfg, boresight=b0.euler_rad)
    for k in est:
        al = aligned[k] if k == k0 else align(solutions[k], reference, given)
        notes = [n for n in al.notes if not n.startswith("boresight estimated")]
        notes.insert(0, f"boresight estimated; {shared}; it is relative to {BORESIGHT_FRAME}")
        aligned[k] = replace(al, boresight=b0, notes=tuple(notes))
    return aligned


def _deg3(e: tuple[float, float, float]) -> list[float]:
    return [float(np.degrees(x)) for x in e]


def comparison_json(c: Comparison, names: Sequence[str] | None = None) -> dict[str, Any]:
    """The comparison as plain JSON values (see the module docstring)."""
    sols = []
    for k, sc in enumerate(c.solutions):
        al = sc.aligned
        d: dict[str, Any] = {
            "name": names[k] if names else sc.name,
            "point_compared": al.point,
            "epochs": al.n_epochs,
            "epochs_compared": al.n_matched,
            "epochs_without_position": al.n_no_position,
            "time_offset_s": {"value": al.time_offset_s, "source": al.time_offset_source},
            **({"time_offset_sigma_s": al.time_offset_sigma_s}
               if al.time_offset_source == "estimated" else {}),
        }
        if al.boresight.source in ("estimated", "given"):
            b: dict[str, Any] = {"roll_pitch_yaw_deg": _deg3(al.boresight.euler_rad),
                 "source": al.boresight.source}
            if al.boresight.source == "estimated":
                b["epochs"] = al.boresight.n
                b["weighting"] = al.boresight.weighting
                b["spread_deg"] = float(np.degrees(al.boresight.spread_rad))
                b["from_solution"] = al.boresight.from_solution
                b["relative_to"] = BORESIGHT_FRAME
            d["boresight"] = b
        d.update(sc.stats)
        if sc.phases:
            d["phases"] = dict(sc.phases)
        if sc.nees:
            d["nees"] = dict(sc.nees)
        if al.notes:
            d["notes"] = list(dict.fromkeys(al.notes))
        sols.append(d)
    cfg = c.config
    return {
        "mavpost": __version__,
        "reference": {"name": c.reference_name, "has_attitude": c.reference_has_attitude},
        "options": {
            "boresight": (_deg3(cfg.boresight) if isinstance(cfg.boresight, tuple)
                          else cfg.boresight),
            "time_offset": cfg.time_offset, "reference_time_scale": cfg.ref_time_scale,
            "max_gap_s": cfg.max_gap_s, "tolerance_s": cfg.tolerance_s,
            "antenna_lever_arm_b_m": cfg.antenna_lever_arm_b_m,
            "reference_lever_arm_b_m": cfg.ref_lever_arm_b_m,
            "phases": c.phase_source,
        },
        "solutions": sols,
    }


def table1_rows(c: Comparison, names: Sequence[str] | None = None
                ) -> tuple[list[str], list[tuple[str, list[float | None]]]]:
    """Header (solution names) and rows ``(label, [value per solution])`` of a table like
    the source paper's Table 1: attitude 1σ (deg) per axis, then position and velocity
    RMS; None where a solution lacks the quantity.  Rows no solution has are left out."""
    header = list(names) if names else [s.name for s in c.solutions]
    spec = [
        ("Roll angle 1σ [°]", "attitude_deg", "roll", "sigma"),
        ("Pitch angle 1σ [°]", "attitude_deg", "pitch", "sigma"),
        ("Yaw angle 1σ [°]", "attitude_deg", "yaw", "sigma"),
        ("|roll| < 0.5° [%]", "attitude_deg", "roll", "frac_below_0_5"),
        ("Position north RMS [m]", "position_m", "north", "rms"),
        ("Position east RMS [m]", "position_m", "east", "rms"),
        ("Position down RMS [m]", "position_m", "down", "rms"),
        ("Position horizontal 95 % [m]", "position_m", "horizontal", "p95"),
        ("Velocity north RMS [m/s]", "velocity_mps", "north", "rms"),
        ("Velocity east RMS [m/s]", "velocity_mps", "east", "rms"),
        ("Velocity down RMS [m/s]", "velocity_mps", "down", "rms"),
    ]
    rows: list[tuple[str, list[float | None]]] = []
    for label, q, axis, key in spec:
        vals: list[float | None] = []
        for s in c.solutions:
            v = s.stats.get(q, {}).get(axis, {}).get(key)
            if v is not None and key == "frac_below_0_5":
                v = 100.0 * v
            vals.append(None if v is None else float(v))
        if any(v is not None for v in vals):
            rows.append((label, vals))
    return header, rows


def format_table1(c: Comparison, names: Sequence[str] | None = None) -> str:
    """:func:`table1_rows` as aligned plain text, with the points compared and the
    boresight under it."""
    header, rows = table1_rows(c, names)
    w0 = max([len("Error"), *(len(r[0]) for r in rows)])
    ws = [max(len(h), 9) for h in header]
    lines = ["  ".join(["Error".ljust(w0), *(h.rjust(w) for h, w in zip(header, ws,
                                                                         strict=True))])]
    lines.append("-" * len(lines[0]))
    for label, vals in rows:
        digits = 1 if "[%]" in label else (2 if "°" in label else 3)
        cells = ["-" if v is None else f"{v:.{digits}f}" for v in vals]
        lines.append("  ".join([label.ljust(w0), *(cl.rjust(w) for cl, w in zip(cells, ws,
                                                                                  strict=True))]))
    if not rows:
        lines.append("(nothing compared)")
    for name, s in zip(header, c.solutions, strict=True):
        al = s.aligned
        extra = []
        if al.boresight.source in ("estimated", "given"):
            r, p, y = _deg3(al.boresight.euler_rad)
            against = (f" (against {al.boresight.from_solution})"
                       if al.boresight.from_solution else "")
            extra.append(f"boresight {al.boresight.source} roll/pitch/yaw "
                         f"{r:.3f}/{p:.3f}/{y:.3f}°{against}")
        if al.time_offset_source != "none":
            sd = (f" ± {al.time_offset_sigma_s * 1e3:.1f}" if al.time_offset_source == "estimated"
                  else "")
            extra.append(f"time offset {al.time_offset_source} {al.time_offset_s * 1e3:.1f}{sd} ms")
        lines.append(f"{name}: {al.n_matched} of {al.n_epochs} epochs compared, "
                     f"{al.n_no_position} without a position, point compared: {al.point}"
                     + ("; " + "; ".join(extra) if extra else ""))
        for note in dict.fromkeys(al.notes):
            lines.append(f"  note: {note}")
    return "\n".join(lines)
