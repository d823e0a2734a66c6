"""What every planner shares: the problem, the result, and path measures.

A planner is a small class with a ``name`` and
``plan(problem, rng) -> PlanResult``; it takes an explicit ``numpy.random.Generator``
so the same seed gives the same path.  Budgets are iteration counts, never wall-clock
limits (a time limit would make results depend on the machine's load).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from mavpost.planning.world import Checker

FloatArray = npt.NDArray[np.float64]

G_MPS2 = 9.80665

SUCCESS = "success"
FAILED = "failed"            # budget exhausted without a path
STUCK = "stuck"              # potential field: local minimum not escaped
START_INVALID = "start_invalid"
GOAL_INVALID = "goal_invalid"


@dataclass(frozen=True)
class VehicleLimits:
    """Fixed-wing limits for the kinodynamic planner and path measures.

    Attributes:
        speed_mps: nominal airspeed (paths are timed at it).
        speed_range_mps: allowed airspeed.
        max_bank_rad: bank limit; the turn-rate limit is g·tan(bank)/V.
        max_climb_mps: |climb rate| limit.
        max_accel_mps2: |dV/dt| limit.
    """

    speed_mps: float = 25.0
    speed_range_mps: tuple[float, float] = (20.0, 30.0)
    max_bank_rad: float = float(np.deg2rad(45.0))
    max_climb_mps: float = 3.0
    max_accel_mps2: float = 1.0

    def max_turn_rate_rps(self, speed_mps: float | FloatArray) -> FloatArray:
        """Turn-rate limit g·tan(bank_max)/V (rad/s)."""
        return np.asarray(G_MPS2 * np.tan(self.max_bank_rad) / np.asarray(speed_mps))


@dataclass(frozen=True)
class Problem:
    """One planning query.

    Attributes:
        checker: validity in the world (safety radius, box, edge resolution; counts checks).
        start: (dim,) start position.
        goal: (dim,) goal position.
        goal_tol_m: a path ends within this distance of the goal.
        t0_s: GPS time at the start.
        heading_rad: start course (kinodynamic planner).
        gamma_rad: start flight-path angle (positive climbing).
        speed_mps: start speed.
    """

    checker: Checker
    start: FloatArray
    goal: FloatArray
    goal_tol_m: float
    t0_s: float = 0.0
    heading_rad: float = 0.0
    gamma_rad: float = 0.0
    speed_mps: float = 25.0


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns.

    Attributes:
        planner: its name.
        status: ``success``, ``failed``, ``stuck``, ``start_invalid`` or ``goal_invalid``.
        path: (K, dim) vertices (empty when there is none).
        time_s: wall time of the whole plan (including shortcutting).
        time_first_s: wall time to the first solution (NaN without one).
        n_checks: validity checks (points) made.
        n_nodes: tree nodes (sampling planners) or steps (potential field).
        trapped: the potential field met a local minimum (escaped or not).
        samples: optional dense samples along the path (kinodynamic: (P, dim) positions),
            with ``sample_t_s`` (P,) times and ``controls``: dict of (P,) arrays
            (turn rate, bank, climb rate, speed) at each sample.
        extra: planner-specific figures.
    """

    planner: str
    status: str
    path: FloatArray
    time_s: float
    time_first_s: float
    n_checks: int
    n_nodes: int
    trapped: bool = False
    samples: FloatArray | None = None
    sample_t_s: FloatArray | None = None
    controls: dict[str, FloatArray] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """Whether the planner found a path."""
        return self.status == SUCCESS


class Planner(Protocol):
    """The interface every planner follows."""

    @property
    def name(self) -> str:
        """The planner's name."""
        ...

    def plan(self, problem: Problem, rng: np.random.Generator) -> PlanResult:
        """Plan from ``problem.start`` to ``problem.goal``."""
        ...


def path_length(path: FloatArray) -> float:
    """Length of a polyline (m)."""
    p = np.asarray(path, dtype=np.float64)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0


def shortcut(path: FloatArray, checker: Checker, rng: np.random.Generator,
             tries: int = 50) -> FloatArray:
    """Shorten a valid polyline: random shortcuts between two vertices whose straight edge
    is free, then one greedy pass from the start (each vertex to the farthest one it sees).
    """
    p = [np.asarray(q, dtype=np.float64) for q in path]
    for _ in range(tries):
        if len(p) < 3:
            break
        i, j = sorted(rng.choice(len(p), size=2, replace=False))
        if j - i < 2:
            continue
        if checker.edge_free(p[i], p[j]):
            p = p[:i + 1] + p[j:]
    out = [p[0]]
    i = 0
    while i < len(p) - 1:
        j = len(p) - 1
        while j > i + 1 and not checker.edge_free(p[i], p[j]):
            j -= 1
        out.append(p[j])
        i = j
    return np.asarray(out)


def polyline_turns(path: FloatArray, speed_mps: float) -> tuple[FloatArray, FloatArray]:
    """Turn rate and bank a vehicle at constant speed would need along a polyline.

    At each inner vertex the heading change Δψ (horizontal) is spread over the time to
    fly half of each adjacent segment: ω = Δψ · V / ((l₁ + l₂)/2), bank = atan(ω V / g).
    A polyline with sharp corners needs large values: that is the point of showing them.
    Returns:
        (K−2,) turn rates (rad/s) and banks (rad), both as magnitudes.
    """
    p = np.asarray(path, dtype=np.float64)
    if len(p) < 3:
        return np.zeros(0), np.zeros(0)
    d = np.diff(p[:, :2], axis=0)
    lens = np.linalg.norm(np.diff(p, axis=0), axis=1)
    psi = np.arctan2(d[:, 1], d[:, 0])
    dpsi = np.abs(np.angle(np.exp(1j * np.diff(psi))))
    half = np.maximum(0.5 * (lens[:-1] + lens[1:]), 1e-9)
    omega = dpsi * speed_mps / half
    return omega, np.arctan(omega * speed_mps / G_MPS2)


def invalid_result(name: str, checker: Checker, problem: Problem) -> PlanResult | None:
    """The result for a query whose start or goal is invalid, or None when both are valid."""
    if not checker.valid(problem.start[None])[0]:
        status = START_INVALID
    elif not checker.valid(problem.goal[None])[0]:
        status = GOAL_INVALID
    else:
        return None
    return PlanResult(name, status, np.zeros((0, checker.dim)), 0.0, float("nan"),
                      checker.n_checks, 0)
