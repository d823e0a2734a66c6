"""Fitting one clock to another from time-tagged events (shared by the readers).

A logger stamps events with its own clock (a boot-time counter, a sensor tick) and some
of them also with GPS or UTC time, always *late* by a transport delay that is never
negative.  The line through the points that stays on the early side of all of them
with the least mean distance (:func:`lower_envelope_fit`, or :func:`upper_envelope_fit`
when the other clock is the late one) maps the logger's clock onto GPS time without the
bias a least-squares fit would take from the delays.
"""

from __future__ import annotations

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
