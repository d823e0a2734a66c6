"""Kinodynamic RRT for a fixed-wing aircraft (the paper's section 3.3, Eq. 17).

State s = (position, heading ψ, flight-path angle γ, airspeed V); controls u = (turn rate
ω, climb rate ḣ, acceleration a), held constant over a step δt and limited by
:class:`~mavpost.planning.base.VehicleLimits`: |ω| ≤ g·tan(φ_max)/V (a coordinated turn at
the bank limit, checked at the largest speed of the step), |ḣ| ≤ ḣ_max (γ = asin(ḣ/V)),
|a| ≤ a_max and V within its range.  The motion ṡ = f(s, u) is

    ẋ = V cos γ cos ψ,   ẏ = V cos γ sin ψ,   ż = −V sin γ (z down; 2-D: no z, γ = 0),
    ψ̇ = ω,   V̇ = a,

integrated with the trapezoidal rule on sub-steps no longer than the checker's resolution
(a compiled loop, numba), and every sub-step point is checked (dense collision checks along
each arc).  The step
δt shrinks near obstacles (Choset et al.; the paper's "variable time δt"):
δt = clip((clearance − r_safe)/V, δt_min, δt_max) at the node being extended.

Each iteration samples a position (the goal with probability ``goal_bias``), takes the
tree node nearest to it in position, tries ``n_controls`` random controls plus one that
steers towards the sample (all arcs checked in one batch), and keeps the collision-free
arc that ends nearest to it.  A node within the goal tolerance — the problem's, but at
least ``goal_tol_factor`` safety radii, since an arc cannot aim at a point — ends the
search.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numba import njit

from mavpost.planning.base import (
    FAILED,
    G_MPS2,
    SUCCESS,
    PlanResult,
    Problem,
    VehicleLimits,
    invalid_result,
)
from mavpost.planning.rrt import Tree
from mavpost.planning.world import Checker

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Arcs:
    """Propagated steps for C controls from one state: (C, P, dim) positions and (C, P)
    headings, flight-path angles and speeds at the (P,) times ``tau`` from the step's
    start, with the (C,) controls ω, ḣ and a."""

    pos: FloatArray
    psi: FloatArray
    gamma: FloatArray
    speed: FloatArray
    tau: FloatArray
    omega: FloatArray
    climb: FloatArray
    accel: FloatArray


@njit(cache=True)
def _integrate(pos: np.ndarray, psi: float, speed: float, om: np.ndarray, cl: np.ndarray,
               ac: np.ndarray, tau: np.ndarray, v_lo: float, v_hi: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """The trapezoidal integration of :func:`propagate`, compiled: (C, P, dim) positions
    and (C, P) headings, flight-path angles and speeds."""
    nc = om.size
    npt_ = tau.size
    dim = pos.size
    p = np.empty((nc, npt_, dim))
    ps = np.empty((nc, npt_))
    gam = np.empty((nc, npt_))
    v = np.empty((nc, npt_))
    for c in range(nc):
        prev = np.zeros(3)
        for k in range(npt_):
            vk = min(max(speed + ac[c] * tau[k], v_lo), v_hi)
            pk = psi + om[c] * tau[k]
            gk = np.arcsin(min(max(cl[c] / vk, -1.0), 1.0))
            vh = vk * np.cos(gk)
            cur0 = vh * np.cos(pk)
            cur1 = vh * np.sin(pk)
            cur2 = -vk * np.sin(gk)
            v[c, k] = vk
            ps[c, k] = pk
            gam[c, k] = gk
            if k == 0:
                for d in range(dim):
                    p[c, 0, d] = pos[d]
            else:
                h = 0.5 * (tau[k] - tau[k - 1])
                p[c, k, 0] = p[c, k - 1, 0] + h * (prev[0] + cur0)
                p[c, k, 1] = p[c, k - 1, 1] + h * (prev[1] + cur1)
                if dim == 3:
                    p[c, k, 2] = p[c, k - 1, 2] + h * (prev[2] + cur2)
            prev[0] = cur0
            prev[1] = cur1
            prev[2] = cur2
    return p, ps, gam, v


def propagate(pos: FloatArray, psi: float, speed: float, omega: npt.ArrayLike,
              climb: npt.ArrayLike, accel: npt.ArrayLike, dt: float, limits: VehicleLimits,
              max_ds_m: float) -> Arcs:
    """Integrate ṡ = f(s, u) over dt for each of C controls (see module docstring);
    controls must be within limits.

    Args:
        pos: (dim,) start position; psi, speed: start heading and speed.
        omega, climb, accel: (C,) controls.
        dt: step, s.
        limits: speed range (the speed saturates at its bounds).
        max_ds_m: longest distance between successive sub-step points.
    """
    dim = len(pos)
    om = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    cl = np.atleast_1d(np.asarray(climb, dtype=np.float64)) * (1.0 if dim == 3 else 0.0)
    ac = np.atleast_1d(np.asarray(accel, dtype=np.float64))
    n = max(2, int(np.ceil(dt * limits.speed_range_mps[1] / max_ds_m)))
    tau = np.arange(n + 1, dtype=np.float64) * (dt / n)
    p, ps, gam, v = _integrate(np.asarray(pos, dtype=np.float64), float(psi), float(speed),
                               om, cl, ac, tau, float(limits.speed_range_mps[0]),
                               float(limits.speed_range_mps[1]))
    return Arcs(p, ps, gam, v, tau, om, cl, ac)


@dataclass(frozen=True)
class Arc:
    """One propagated step of the tree (one control of :class:`Arcs`)."""

    pos: FloatArray
    psi: FloatArray
    gamma: FloatArray
    speed: FloatArray
    tau: FloatArray
    omega: float
    climb: float
    accel: float


@dataclass(frozen=True)
class KinoRRT:
    """Kinodynamic RRT (see module docstring).

    Attributes:
        limits: the aircraft's limits.
        goal_bias: probability of sampling the goal.
        n_controls: random controls tried per extension (plus one steering control).
        dt_range_s: (δt_min, δt_max).
        max_iter: iteration budget.
        kd_threshold: nodes beyond which nearest neighbours use a k-d tree.
        goal_tol_factor: the goal tolerance is at least this many safety radii.
        name: planner name.
    """

    limits: VehicleLimits = field(default_factory=VehicleLimits)
    goal_bias: float = 0.1
    n_controls: int = 6
    dt_range_s: tuple[float, float] = (0.5, 4.0)
    max_iter: int = 3000
    kd_threshold: int = 2000
    goal_tol_factor: float = 3.0
    name: str = "kino-rrt"

    def _controls(self, rng: np.random.Generator, x: FloatArray, psi: float, speed: float,
                  target: FloatArray, dt: float) -> FloatArray:
        """(1 + n_controls, 3) controls (ω, ḣ, a): one steering towards the target, then
        uniform random ones within the limits."""
        lim = self.limits
        v_hi = min(speed + lim.max_accel_mps2 * dt, lim.speed_range_mps[1])
        w_max = G_MPS2 * math.tan(lim.max_bank_rad) / v_hi
        out = np.empty((1 + self.n_controls, 3))
        d = target - x
        want = math.atan2(float(d[1]), float(d[0]))
        dpsi = (want - psi + math.pi) % (2.0 * math.pi) - math.pi
        climb = 0.0
        if len(x) == 3:
            climb = min(max(-float(d[2]) / max(dt, 1e-6), -lim.max_climb_mps),
                        lim.max_climb_mps)
        dv = (lim.speed_mps - speed) / max(dt, 1e-6)
        out[0] = (min(max(dpsi / max(dt, 1e-6), -w_max), w_max), climb,
                  min(max(dv, -lim.max_accel_mps2), lim.max_accel_mps2))
        hi = np.array([w_max, lim.max_climb_mps, lim.max_accel_mps2])
        out[1:] = (2.0 * rng.random((self.n_controls, 3)) - 1.0) * hi
        return out

    def plan(self, problem: Problem, rng: np.random.Generator) -> PlanResult:
        """Grow a tree of propagated arcs until one ends near the goal."""
        t0 = time.perf_counter()
        ck: Checker = problem.checker
        n0 = ck.n_checks
        bad = invalid_result(self.name, ck, problem)
        if bad is not None:
            return bad
        lim = self.limits
        cap = self.max_iter + 2
        tree = Tree(problem.start, cap, self.kd_threshold)
        psi = np.zeros(cap)
        spd = np.zeros(cap)
        tt = np.zeros(cap)
        arcs: dict[int, Arc] = {}
        psi[0] = problem.heading_rad
        spd[0] = float(np.clip(problem.speed_mps, *lim.speed_range_mps))
        lo, span = ck.lo, ck.hi - ck.lo
        goal = problem.goal
        tol = max(problem.goal_tol_m, self.goal_tol_factor * ck.r_safe_m)
        found = -1
        for _ in range(self.max_iter):
            target = goal if rng.random() < self.goal_bias else lo + rng.random(len(lo)) * span
            i = tree.nearest(target)
            x = tree.x[i]
            c = float(ck.world.clearance(x[None])[0])
            dt = float(np.clip((c - ck.r_safe_m) / max(spd[i], 1e-3), *self.dt_range_s))
            u = self._controls(rng, x, float(psi[i]), float(spd[i]), target, dt)
            arcs_i = propagate(x, float(psi[i]), float(spd[i]), u[:, 0], u[:, 1], u[:, 2], dt,
                               lim, ck.resolution_m)
            m = len(arcs_i.tau) - 1
            # one batched validity call for every candidate arc
            ok = ck.valid(arcs_i.pos[:, 1:].reshape(-1, len(x)),
                          np.tile(problem.t0_s + tt[i] + arcs_i.tau[1:], len(u)))
            ok_arc = ok.reshape(len(u), m).all(axis=1)
            if not ok_arc.any():
                continue
            end_d = np.linalg.norm(arcs_i.pos[:, -1] - target, axis=1)
            c_best = int(np.argmin(np.where(ok_arc, end_d, np.inf)))
            best = Arc(arcs_i.pos[c_best], arcs_i.psi[c_best], arcs_i.gamma[c_best],
                       arcs_i.speed[c_best], arcs_i.tau, float(arcs_i.omega[c_best]),
                       float(arcs_i.climb[c_best]), float(arcs_i.accel[c_best]))
            j = tree.add(best.pos[-1], i)
            psi[j] = best.psi[-1]
            spd[j] = best.speed[-1]
            tt[j] = tt[i] + best.tau[-1]
            arcs[j] = best
            if float(np.linalg.norm(best.pos[-1] - goal)) <= tol:
                found = j
                break
        t = time.perf_counter() - t0
        if found < 0:
            return PlanResult(self.name, FAILED, np.zeros((0, ck.dim)), t, float("nan"),
                              ck.n_checks - n0, tree.n)
        chain = []
        k = found
        while k > 0:
            chain.append(k)
            k = int(tree.parent[k])
        chain.reverse()
        pos, ts, om, bank, climb, speed = [problem.start[None]], [np.zeros(1)], [], [], [], []
        for k in chain:
            arc = arcs[k]
            t_base = tt[k] - arc.tau[-1]
            pos.append(arc.pos[1:])
            ts.append(t_base + arc.tau[1:])
            om.append(np.full(len(arc.tau), arc.omega))
            bank.append(np.arctan(arc.omega * arc.speed / G_MPS2))
            climb.append(arc.speed * np.sin(arc.gamma))
            speed.append(arc.speed)
        controls = {"turn_rate_rps": np.concatenate(om), "bank_rad": np.concatenate(bank),
                    "climb_mps": np.concatenate(climb), "speed_mps": np.concatenate(speed)}
        return PlanResult(self.name, SUCCESS, tree.trace(found), t, t, ck.n_checks - n0, tree.n,
                          samples=np.concatenate(pos), sample_t_s=problem.t0_s
                          + np.concatenate(ts), controls=controls,
                          extra={"duration_s": float(tt[found])})
