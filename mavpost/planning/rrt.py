"""Rapidly-exploring random trees: RRT, goal-biased RRT and RRT-Connect (LaValle; Kuffner
and LaValle 2000), geometric, in 2-D or 3-D.

Trees keep their nodes in preallocated numpy arrays (positions and parent indices).  The
nearest node is found by a vectorised linear scan while a tree is small and by a k-d tree
(``scipy.spatial.cKDTree``) past ``kd_threshold`` nodes: the k-d tree covers the nodes
present at its last rebuild and a linear scan covers the few added since; it is rebuilt
when those exceed a quarter of it.  Edges are checked at the checker's resolution (half
the safety radius).  A found path is shortened by shortcutting
(:func:`mavpost.planning.base.shortcut`).

A plain-Python linear-scan RRT (:class:`LinearScanRRT`, one point check at a time, no
numpy in the loop) is kept as the speed benchmark's baseline.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from mavpost.planning.base import (
    FAILED,
    SUCCESS,
    PlanResult,
    Problem,
    invalid_result,
    shortcut,
)
from mavpost.planning.world import Checker

FloatArray = npt.NDArray[np.float64]


class Tree:
    """Nodes and parents in numpy arrays, with nearest-neighbour search."""

    def __init__(self, root: FloatArray, capacity: int, kd_threshold: int) -> None:
        self.x = np.empty((capacity, len(root)))
        self.parent = np.full(capacity, -1, dtype=np.int64)
        self.x[0] = root
        self.n = 1
        self.kd_threshold = kd_threshold
        self._kd: cKDTree | None = None
        self._kd_n = 0

    def add(self, q: FloatArray, parent: int) -> int:
        """Append a node; return its index."""
        if self.n == len(self.x):
            self.x = np.concatenate([self.x, np.empty_like(self.x)])
            self.parent = np.concatenate([self.parent, np.full(len(self.parent), -1)])
        self.x[self.n] = q
        self.parent[self.n] = parent
        self.n += 1
        return self.n - 1

    def nearest(self, q: FloatArray) -> int:
        """Index of the node nearest to q."""
        n = self.n
        if n <= self.kd_threshold:
            d = self.x[:n] - q
            return int(np.argmin(np.einsum("ij,ij->i", d, d)))
        if self._kd is None or n - self._kd_n > max(256, self._kd_n // 4):
            self._kd = cKDTree(self.x[:n])
            self._kd_n = n
        dk, ik = self._kd.query(q)
        best, best_d = int(ik), float(dk) ** 2
        if n > self._kd_n:
            d = self.x[self._kd_n:n] - q
            dd = np.einsum("ij,ij->i", d, d)
            j = int(np.argmin(dd))
            if dd[j] < best_d:
                best = self._kd_n + j
        return best

    def trace(self, i: int) -> FloatArray:
        """Positions from the root to node i."""
        out = []
        while i >= 0:
            out.append(self.x[i])
            i = int(self.parent[i])
        return np.asarray(out[::-1])


def _steer(a: FloatArray, b: FloatArray, step: float) -> FloatArray:
    d = b - a
    n = float(np.linalg.norm(d))
    return b.copy() if n <= step else np.asarray(a + d * (step / n))


@dataclass(frozen=True)
class RRT:
    """Geometric RRT; ``goal_bias`` > 0 makes it the goal-biased RRT.

    Attributes:
        goal_bias: probability of sampling the goal.
        step_m: the extension step (None: max(2 r_safe, box diagonal / 50)).
        max_iter: sampling budget.
        kd_threshold: nodes beyond which the nearest neighbour uses a k-d tree.
        shortcut_tries: random shortcut attempts on a found path (0: none).
        name: planner name.
    """

    goal_bias: float = 0.0
    step_m: float | None = None
    max_iter: int = 5000
    kd_threshold: int = 2000
    shortcut_tries: int = 50
    name: str = "rrt"

    def step_for(self, ck: Checker) -> float:
        """The extension step of a query."""
        if self.step_m is not None:
            return self.step_m
        return max(2.0 * ck.r_safe_m, float(np.linalg.norm(ck.hi - ck.lo)) / 50.0)

    def plan(self, problem: Problem, rng: np.random.Generator) -> PlanResult:
        """Grow one tree from the start until a node sees the goal."""
        t0 = time.perf_counter()
        ck = problem.checker
        n0 = ck.n_checks
        bad = invalid_result(self.name, ck, problem)
        if bad is not None:
            return bad
        step = self.step_for(ck)
        goal = problem.goal
        tree = Tree(problem.start, self.max_iter + 2, self.kd_threshold)
        lo, span = ck.lo, ck.hi - ck.lo
        path = None
        if float(np.linalg.norm(goal - problem.start)) <= step and ck.edge_free(problem.start,
                                                                               goal):
            path = np.asarray([problem.start, goal])
        for _ in range(self.max_iter if path is None else 0):
            q_rand = goal if rng.random() < self.goal_bias else lo + rng.random(len(lo)) * span
            i = tree.nearest(q_rand)
            q_new = _steer(tree.x[i], q_rand, step)
            if not ck.edge_free(tree.x[i], q_new):
                continue
            j = tree.add(q_new, i)
            if float(np.linalg.norm(goal - q_new)) <= step and ck.edge_free(q_new, goal):
                k = tree.add(goal, j)
                path = tree.trace(k)
                break
        return _finish(self.name, path, tree.n, ck, n0, t0, rng, self.shortcut_tries)


@dataclass(frozen=True)
class RRTConnect:
    """Bidirectional RRT-Connect: a tree from each end; one extends towards a random sample,
    the other connects towards the new node greedily; they swap roles each iteration.

    Attributes: as :class:`RRT` (no goal bias).
    """

    step_m: float | None = None
    max_iter: int = 5000
    kd_threshold: int = 2000
    shortcut_tries: int = 50
    name: str = "rrt-connect"

    def plan(self, problem: Problem, rng: np.random.Generator) -> PlanResult:
        """Grow two trees until they meet."""
        t0 = time.perf_counter()
        ck = problem.checker
        n0 = ck.n_checks
        bad = invalid_result(self.name, ck, problem)
        if bad is not None:
            return bad
        step = RRT(step_m=self.step_m).step_for(ck)
        ta = Tree(problem.start, self.max_iter + 2, self.kd_threshold)
        tb = Tree(problem.goal, self.max_iter + 2, self.kd_threshold)
        lo, span = ck.lo, ck.hi - ck.lo
        path = None
        a_is_start = True
        for _ in range(self.max_iter):
            q_rand = lo + rng.random(len(lo)) * span
            i = ta.nearest(q_rand)
            q_new = _steer(ta.x[i], q_rand, step)
            if ck.edge_free(ta.x[i], q_new):
                ja = ta.add(q_new, i)
                jb = self._connect(tb, q_new, ck, step)
                if jb is not None:
                    if a_is_start:
                        path = np.concatenate([ta.trace(ja), tb.trace(jb)[::-1]])
                    else:
                        path = np.concatenate([tb.trace(jb), ta.trace(ja)[::-1]])
                    break
            ta, tb = tb, ta
            a_is_start = not a_is_start
        return _finish(self.name, path, ta.n + tb.n, ck, n0, t0, rng, self.shortcut_tries)

    @staticmethod
    def _connect(tree: Tree, q: FloatArray, ck: Checker, step: float) -> int | None:
        """Extend ``tree`` from its node nearest to q straight towards q, as far as free;
        return the index of the node at q when it was reached."""
        i = tree.nearest(q)
        a = tree.x[i]
        length = float(np.linalg.norm(q - a))
        s = ck.free_prefix(a, q)
        reach = s * length
        n = int(reach // step)
        for k in range(1, n + 1):
            i = tree.add(a + (q - a) * (k * step / length), i)
        if s >= 1.0:
            if length - n * step > 1e-9:
                i = tree.add(q, i)
            return i
        return None


def _finish(name: str, path: FloatArray | None, n_nodes: int, ck: Checker, n0: int, t0: float,
            rng: np.random.Generator, tries: int) -> PlanResult:
    t_first = time.perf_counter() - t0
    if path is None:
        return PlanResult(name, FAILED, np.zeros((0, ck.dim)), t_first, float("nan"),
                          ck.n_checks - n0, n_nodes)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    path = path[keep]
    raw = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    if tries > 0:
        path = shortcut(path, ck, rng, tries)
    return PlanResult(name, SUCCESS, path, time.perf_counter() - t0, t_first,
                      ck.n_checks - n0, n_nodes, extra={"raw_length_m": raw})


@dataclass(frozen=True)
class LinearScanRRT:
    """Goal-biased RRT in plain Python: lists of tuples, a linear nearest-neighbour scan and
    one validity call per edge point (the speed benchmark's baseline; no shortcutting)."""

    goal_bias: float = 0.05
    step_m: float | None = None
    max_iter: int = 5000
    name: str = "rrt-linear-python"

    def plan(self, problem: Problem, rng: np.random.Generator) -> PlanResult:
        """Grow one tree; nearest neighbour by scanning every node."""
        t0 = time.perf_counter()
        ck = problem.checker
        n0 = ck.n_checks
        step = RRT(step_m=self.step_m).step_for(ck)
        res = ck.resolution_m
        lo = [float(v) for v in ck.lo]
        hi = [float(v) for v in ck.hi]
        goal = tuple(float(v) for v in problem.goal)
        nodes: list[tuple[float, ...]] = [tuple(float(v) for v in problem.start)]
        parent = [-1]

        def valid(q: tuple[float, ...]) -> bool:
            return bool(ck.valid(np.asarray(q)[None])[0])

        def free(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
            n = max(1, math.ceil(math.dist(a, b) / res))
            return all(valid(tuple(x + (y - x) * k / n for x, y in zip(a, b, strict=True)))
                       for k in range(n + 1))

        found = -1
        for _ in range(self.max_iter):
            if rng.random() < self.goal_bias:
                q = goal
            else:
                q = tuple(a + (b - a) * rng.random() for a, b in zip(lo, hi, strict=True))
            best, bd = 0, math.inf
            for i, x in enumerate(nodes):
                d = math.dist(x, q)
                if d < bd:
                    best, bd = i, d
            x = nodes[best]
            q_new = q if bd <= step else tuple(a + (b - a) * step / bd
                                               for a, b in zip(x, q, strict=True))
            if not free(x, q_new):
                continue
            nodes.append(q_new)
            parent.append(best)
            if math.dist(q_new, goal) <= step and free(q_new, goal):
                nodes.append(goal)
                parent.append(len(nodes) - 2)
                found = len(nodes) - 1
                break
        t = time.perf_counter() - t0
        if found < 0:
            return PlanResult(self.name, FAILED, np.zeros((0, ck.dim)), t, float("nan"),
                              ck.n_checks - n0, len(nodes))
        out = []
        while found >= 0:
            out.append(nodes[found])
            found = parent[found]
        return PlanResult(self.name, SUCCESS, np.asarray(out[::-1]), t, t, ck.n_checks - n0,
                          len(nodes))
