"""Fitting one clock to another from time-tagged events (shared by the readers).

A logger stamps events with its own clock (a boot-time counter, a sensor tick) and some
of them also with GPS or UTC time, always *late* by a transport delay that is never
negative.  The line through the points that stays on the early side of all of them
with the least mean distance (:func:`lower_envelope_fit`, or :func:`upper_envelope_fit`
when the other clock is the late one) maps the logger's clock onto GPS time without the
bias a least-squares fit would take from the delays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def lower_envelope_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """``(a, b)`` of the line ``a + b·x`` below every point ``(x, y)`` with the least mean
    distance to them (``y`` arrival times, ``x`` sample clock).

    That line maximises ``a + b·mean(x)`` under the points, so it is the edge of their
    lower convex hull above ``mean(x)`` (a linear programme solved geometrically).
    Needs two distinct ``x``.
    """
    order = np.argsort(x, kind="stable")
    xs, ys = x[order].tolist(), y[order].tolist()
    hull: list[tuple[float, float]] = []
    for px, py in zip(xs, ys, strict=True):
        if hull and px == hull[-1][0]:
            if py >= hull[-1][1]:
                continue
            hull.pop()
        while len(hull) >= 2:
            (ax, ay), (bx, by) = hull[-2], hull[-1]
            if (bx - ax) * (py - ay) - (by - ay) * (px - ax) <= 0:  # b not below a→p
                hull.pop()
            else:
                break
        hull.append((px, py))
    if len(hull) < 2:
        raise ValueError("need two distinct x")
    hx = np.array([h[0] for h in hull])
    k = int(np.clip(np.searchsorted(hx, float(np.mean(x)), side="right") - 1, 0, len(hull) - 2))
    (x0, y0), (x1, y1) = hull[k], hull[k + 1]
    slope = (y1 - y0) / (x1 - x0)
    return y0 - slope * x0, slope


def upper_envelope_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """``(a, b)`` of the line ``a + b·x`` above every point with the least mean distance
    (:func:`lower_envelope_fit` mirrored)."""
    a, b = lower_envelope_fit(x, -y)
    return -a, -b


@dataclass(frozen=True)
class ClockFit:
    """``t_gps = s + a + b·s`` for a logger clock reading ``s`` (seconds).

    Attributes:
        a: offset, s.
        b: rate error of the logger's clock against GPS time (0.01 = 1 % slow).
        how: ``"line"`` (offset and rate) or ``"offset"`` (too short a span for a rate).
        n: events used.
        median_delay_s: median delay of the events after the fitted line.
    """

    a: float
    b: float
    how: str
    n: int
    median_delay_s: float

    def __call__(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        return s + self.a + self.b * s


MIN_RATE_SPAN_S = 60.0
"""Events over a shorter span than this give a constant offset, not a rate."""
MAX_LINE_SCATTER_S = 0.25
"""A line whose 99th-percentile delay exceeds this does not describe the clocks; the
constant offset is used instead."""


def fit_logger_clock(s: np.ndarray, t_gps_s: np.ndarray) -> ClockFit:
    """Map a logger clock onto GPS time from events stamped by both, the logger stamp
    ``s`` (taken on reception, so late) and the GPS time ``t_gps_s`` of the event.

    The offset ``t_gps − s`` is fitted on its upper envelope (the least-delayed events);
    with at least :data:`MIN_RATE_SPAN_S` of events and a tight line a rate is fitted too.
    """
    s = np.asarray(s, dtype=np.float64)
    y = np.asarray(t_gps_s, dtype=np.float64) - s
    a, b, how = float(np.max(y)), 0.0, "offset"
    if s.size >= 2 and np.ptp(s) >= MIN_RATE_SPAN_S:
        a_fit, b_fit = upper_envelope_fit(s, y)
        if np.percentile(a_fit + b_fit * s - y, 99) < MAX_LINE_SCATTER_S:
            a, b, how = a_fit, b_fit, "line"
    return ClockFit(a, b, how, int(s.size), float(np.median(a + b * s - y)))
