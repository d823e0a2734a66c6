"""Potential-field planner: gradient descent on an attractive plus repulsive potential.

The paper's section 3.2, with its typography fixed:

    U_att(q) = ½ ξ ρ_goal(q)²,                     −∇U_att = −ξ (q − q_goal)      (12, 13)
    U_rep(q) = ½ η (1/ρ(q) − 1/ρ₀)²  for ρ ≤ ρ₀,   0 beyond                         (14)
    −∇U_rep(q) = η (1/ρ(q) − 1/ρ₀) (1/ρ(q)²) ∇ρ(q) for ρ ≤ ρ₀,  0 beyond            (15)

(the paper prints Eq. 14 without the square and Eq. 15 without η; the gradient of the
squared form is the one given here).  ρ(q) is the distance from the vehicle's safety
hull to the nearest obstacle, clearance(q) − r_safe, and ∇ρ the unit vector away from
the closest obstacle point q_c, (q − q_c)/‖q − q_c‖.  The influence distance ρ₀ is a
parameter of its own, not the vehicle radius.

Steps are bounded: q ← q + min(step_max, α‖F‖) F/‖F‖ with F = −∇U, and every step is
edge-checked.  A *local minimum* is declared when the best distance to the goal has not
improved by ``progress_tol_m`` over ``window`` steps (or a step would collide); the
planner then escapes by a random walk of ``walk_steps`` valid random steps and descends
again, at most ``max_escapes`` times; after that it reports ``stuck`` — never success.
Success needs the goal within ``goal_tol_m`` and a free straight edge to it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mavpost.planning.base import FAILED, STUCK, SUCCESS, PlanResult, Problem, invalid_result
from mavpost.planning.world import Checker

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PotentialField:
    """Potential-field planner (see module docstring).

    Attributes:
        xi: attractive gain ξ (1/s² in "force per metre").
        eta: repulsive gain η; None scales it to the query, η = ξ D₀ ρ₀³ with D₀ the
            start-goal distance, so that with a parabolic attraction the repulsion still
            balances it at ρ ≈ 0.3 ρ₀ (steps are bounded, so only the direction of the
            force matters far from the goal).
        rho0_m: influence distance ρ₀ of the repulsion.
        step_m: the largest step.
        alpha: step per unit force.
        max_steps: step budget.
        window, progress_tol_m: local-minimum test.
        walk_steps, max_escapes: random-walk escape (0 escapes: report stuck at once).
    """

    xi: float = 1.0
    eta: float | None = None
    rho0_m: float = 15.0
    step_m: float = 2.0
    alpha: float = 0.05
    max_steps: int = 3000
    window: int = 40
    progress_tol_m: float = 1.0
    walk_steps: int = 30
    max_escapes: int = 5
    name: str = "apf"

    def force(self, q: FloatArray, goal: FloatArray, clearance: float, grad: FloatArray,
              r_safe: float, eta: float) -> FloatArray:
        """−∇U at q (Eq. 13 + 15) given the clearance there and its gradient."""
        f = -self.xi * (q - goal)
        rho = max(clearance - r_safe, 1e-3)
        if rho <= self.rho0_m:
            f = f + eta * (1.0 / rho - 1.0 / self.rho0_m) / rho ** 2 * grad
        return np.asarray(f)

    def potential(self, q: FloatArray, goal: FloatArray, clearance: float,
                  r_safe: float, eta: float) -> float:
        """U at q (Eq. 12 + 14)."""
        u = 0.5 * self.xi * float(np.sum((q - goal) ** 2))
        rho = max(clearance - r_safe, 1e-3)
        if rho <= self.rho0_m:
            u += 0.5 * eta * (1.0 / rho - 1.0 / self.rho0_m) ** 2
        return u

    def eta_for(self, start: FloatArray, goal: FloatArray) -> float:
        """The repulsive gain of a query (see ``eta``)."""
        if self.eta is not None:
            return self.eta
        d0 = max(float(np.linalg.norm(goal - start)), self.rho0_m)
        return self.xi * d0 * self.rho0_m ** 3

    def plan(self, problem: Problem, rng: np.random.Generator) -> PlanResult:
        """Descend from start to goal (see module docstring)."""
        t_start = time.perf_counter()
        ck = problem.checker
        n0 = ck.n_checks
        bad = invalid_result(self.name, ck, problem)
        if bad is not None:
            return bad
        world, r_safe = ck.world, ck.r_safe_m
        goal = problem.goal
        q = problem.start.astype(np.float64).copy()
        eta = self.eta_for(q, goal)
        path = [q.copy()]
        best = float(np.linalg.norm(q - goal))
        best_step = 0
        trapped = False
        escapes = 0
        status = FAILED
        for k in range(self.max_steps):
            dgoal = float(np.linalg.norm(q - goal))
            if dgoal <= problem.goal_tol_m and ck.edge_free(q, goal):
                path.append(goal.copy())
                status = SUCCESS
                break
            c = float(world.clearance(q[None])[0])
            g = world.gradient(q[None])[0]
            f = self.force(q, goal, c, g, r_safe, eta)
            fn = float(np.linalg.norm(f))
            blocked = False
            if fn > 1e-12:
                step = min(self.step_m, self.alpha * fn, max(dgoal, 1e-3))
                q_new = q + step * f / fn
                if ck.edge_free(q, q_new):
                    q = q_new
                    path.append(q.copy())
                else:
                    blocked = True
            else:
                blocked = True
            d = float(np.linalg.norm(q - goal))
            if d < best - self.progress_tol_m:
                best, best_step = d, k
            if blocked or k - best_step >= self.window:
                trapped = True
                if escapes >= self.max_escapes:
                    status = STUCK
                    break
                escapes += 1
                q = self._walk(q, ck, rng, path)
                best, best_step = float(np.linalg.norm(q - goal)), k
        t = time.perf_counter() - t_start
        p = np.asarray(path) if status == SUCCESS else np.zeros((0, ck.dim))
        return PlanResult(self.name, status, p, t, t if status == SUCCESS else float("nan"),
                          ck.n_checks - n0, len(path), trapped=trapped,
                          extra={"escapes": escapes, "end": path[-1].tolist()})

    def _walk(self, q: FloatArray, ck: Checker, rng: np.random.Generator,
              path: list[FloatArray]) -> FloatArray:
        for _ in range(self.walk_steps):
            d = rng.standard_normal(len(q))
            d /= max(float(np.linalg.norm(d)), 1e-12)
            q_new = q + self.step_m * d
            if ck.edge_free(q, q_new):
                q = q_new
                path.append(q.copy())
        return q
