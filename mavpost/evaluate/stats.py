"""Error statistics: per axis, per flight phase, the cumulative frequency of |error|, NEES.

Per axis (NaN samples ignored): ``n``, ``mean``, ``sigma`` (standard deviation about
the mean, population form), ``rms``, ``max`` (of |error|) and the percentiles
``p50 p68 p75 p95 p99`` of |error| — the levels below which that share of the absolute
errors lies, read off the relative cumulative frequency curve of |error| (the source
paper's Figure 6, :func:`cumulative_frequency`).  Attitude axes also get
``frac_below_0_5``: the share of |error| < 0.5°.

Quantities: ``attitude_deg`` (roll, pitch, yaw), ``position_m`` (north, east, down,
horizontal, 3d) and ``velocity_mps`` (north, east, down, horizontal, 3d); horizontal and
3d are the norms of the error vectors.  A quantity with no compared sample is left out
(not filled with empty entries).

Flight phases: ``static`` (reference speed below 0.5 m/s), ``turns`` (course rate above
3 °/s, over a 2 s running mean) and ``straight`` (the rest), from the reference's own
velocity — or given as time intervals.

Consistency: NEES = Σ (e_k / σ_k)² over the axes of a quantity, with σ the solution's
1σ combined with the reference's (diagonal only: the solution CSV carries no
correlations).  A consistent solution has mean NEES ≈ dof and ~95 % of the epochs
inside the two-sided 95 % χ² interval.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy.stats import chi2

from mavpost.evaluate.align import ATT_ERR, POS_ERR, VEL_ERR, sigma_name

FloatArray = npt.NDArray[np.float64]

PERCENTILES = (50, 68, 75, 95, 99)
PHASES = ("static", "turns", "straight")
STATIC_SPEED_MPS = 0.5
TURN_RATE_RPS = np.radians(3.0)
TURN_WINDOW_S = 2.0

AXES = ("north", "east", "down")
QUANTITIES: dict[str, tuple[tuple[str, str, str], float]] = {
    # quantity: (error columns, scale to the unit in the name)
    "attitude_deg": (ATT_ERR, float(np.degrees(1.0))),
    "position_m": (POS_ERR, 1.0),
    "velocity_mps": (VEL_ERR, 1.0),
}
ATT_AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class AxisStats:
    """Statistics of one error axis (see the module docstring); units as given."""

    n: int
    mean: float
    sigma: float
    rms: float
    max: float
    p50: float
    p68: float
    p75: float
    p95: float
    p99: float

    def as_dict(self) -> dict[str, float | int]:
        """The fields as a plain dict."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def axis_stats(x: npt.ArrayLike) -> AxisStats | None:
    """Statistics of the finite samples of x, or None when there is none."""
    a = np.asarray(x, dtype=np.float64)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return None
    ab = np.abs(a)
    p = np.percentile(ab, PERCENTILES)
    return AxisStats(int(a.size), float(a.mean()), float(a.std()),
                     float(np.sqrt(np.mean(a * a))), float(ab.max()),
                     *(float(v) for v in p))


def cumulative_frequency(x: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Relative cumulative frequency of |x|: (sorted |x|, share of samples ≤ each)."""
    a = np.sort(np.abs(np.asarray(x, dtype=np.float64)))
    a = a[np.isfinite(a)]
    return a, np.arange(1, a.size + 1, dtype=np.float64) / max(a.size, 1)


def frac_below(x: npt.ArrayLike, limit: float) -> float:
    """Share of the finite samples with |x| < limit (NaN when none)."""
    a = np.asarray(x, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(np.mean(np.abs(a) < limit)) if a.size else float("nan")


def quantity_series(err: pd.DataFrame, quantity: str) -> dict[str, FloatArray]:
    """The error series of a quantity by axis name, in the quantity's unit."""
    cols, scale = QUANTITIES[quantity]
    m = np.column_stack([err[c].to_numpy(np.float64) for c in cols]) * scale
    if quantity == "attitude_deg":
        return dict(zip(ATT_AXES, m.T, strict=True))
    out = dict(zip(AXES, m.T, strict=True))
    out["horizontal"] = np.hypot(m[:, 0], m[:, 1])
    out["3d"] = np.sqrt(np.sum(m * m, axis=1))
    return out


def error_statistics(err: pd.DataFrame, mask: npt.ArrayLike | None = None
                     ) -> dict[str, dict[str, dict[str, float | int]]]:
    """``{quantity: {axis: stats}}`` of the error table (rows where ``mask``); quantities
    and axes without a finite sample are left out."""
    sel = np.ones(len(err), bool) if mask is None else np.asarray(mask, bool)
    out: dict[str, dict[str, dict[str, float | int]]] = {}
    for q in QUANTITIES:
        axes: dict[str, dict[str, float | int]] = {}
        for axis, x in quantity_series(err, q).items():
            st = axis_stats(x[sel])
            if st is None:
                continue
            d = st.as_dict()
            if q == "attitude_deg":
                d["frac_below_0_5"] = frac_below(x[sel], 0.5)
            axes[axis] = d
        if axes:
            out[q] = axes
    return out


def detect_phases(t_gps_s: npt.ArrayLike, speed_mps: npt.ArrayLike,
                  course_rad: npt.ArrayLike) -> npt.NDArray[np.str_]:
    """Phase label per epoch: ``static``, ``turns``, ``straight`` or ``""`` (unknown).

    Course rate from the unwrapped course by central differences, averaged over
    :data:`TURN_WINDOW_S`; see the module docstring for the thresholds.
    """
    t = np.asarray(t_gps_s, np.float64)
    v = np.asarray(speed_mps, np.float64)
    c = np.asarray(course_rad, np.float64)
    lab = np.full(t.size, "", dtype="<U8")
    ok = np.isfinite(v) & np.isfinite(c) & np.isfinite(t)
    if ok.sum() < 3:
        return lab
    idx = np.flatnonzero(ok)
    tt, vv, cc = t[idx], v[idx], np.unwrap(c[idx])
    moving = vv >= STATIC_SPEED_MPS
    rate = np.gradient(cc, tt)
    rate[~moving] = 0.0
    # running mean over the window by cumulative sums on the time axis
    cs = np.concatenate([[0.0], np.cumsum(rate)])
    lo = np.searchsorted(tt, tt - TURN_WINDOW_S / 2)
    hi = np.searchsorted(tt, tt + TURN_WINDOW_S / 2, side="right")
    mean_rate = (cs[hi] - cs[lo]) / np.maximum(hi - lo, 1)
    out = np.where(~moving, "static", np.where(np.abs(mean_rate) > TURN_RATE_RPS, "turns",
                                               "straight"))
    lab[idx] = out
    return lab


def phases_from_intervals(t_gps_s: npt.ArrayLike, intervals: Mapping[str, tuple[float, float]]
                          ) -> npt.NDArray[np.str_]:
    """Phase label per epoch from known ``{label: (start, end)}`` intervals (GPS s)."""
    t = np.asarray(t_gps_s, np.float64)
    lab = np.full(t.size, "", dtype="<U32")
    for name, (a, b) in intervals.items():
        lab[(t >= a) & (t < b)] = name
    return lab


def nees(err: pd.DataFrame, mask: npt.ArrayLike | None = None) -> dict[str, dict[str, Any]]:
    """NEES per quantity (module docstring): ``{quantity: {dof, n, mean, frac_in_95}}``;
    quantities without a 1σ on every axis are left out."""
    sel = np.ones(len(err), bool) if mask is None else np.asarray(mask, bool)
    out: dict[str, dict[str, Any]] = {}
    for q, (cols, _) in QUANTITIES.items():
        e = np.column_stack([err[c].to_numpy(np.float64) for c in cols])
        sd = np.column_stack([err[sigma_name(c)].to_numpy(np.float64) for c in cols])
        ok = sel & np.isfinite(e).all(axis=1) & np.isfinite(sd).all(axis=1) & (sd > 0).all(axis=1)
        if not ok.any():
            continue
        x = np.sum((e[ok] / sd[ok]) ** 2, axis=1)
        dof = len(cols)
        lo, hi = chi2.ppf([0.025, 0.975], dof)
        out[q.split("_")[0]] = {"dof": dof, "n": int(ok.sum()), "mean": float(x.mean()),
                                "frac_in_95": float(np.mean((x >= lo) & (x <= hi)))}
    return out
