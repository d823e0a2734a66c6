"""The clearance interface every planner sees, and the analytic worlds behind it.

A *world* answers one question for a batch of points: how far is each from the nearest
obstacle surface (``clearance``, m; negative inside), and which way does that distance grow
(``gradient``, a unit vector where defined).  A point is *valid* when its clearance is at
least the safety radius ``r_safe_m`` (vehicle radius plus margin) and it lies inside the
planning box; :class:`Checker` applies that rule, checks edges at a resolution tied to the
safety radius and counts every point it checks (the "validity checks" of the metrics).

Worlds here:

* :class:`AnalyticWorld` — vertical cylinders, oriented boxes and moving spheres (the
  sample flight's truth world, read from its ``truth.json`` by
  :func:`mavpost.planning.truth.truth_world`, and the constructed test worlds).  Exact
  distances; in 2-D the obstacles are their footprints.  The truth world is for checking
  paths only: no planner is ever given it by the replay.
* :class:`mavpost.planning.grid.GridWorld` — the map sensed by the laser.
* :class:`UnionWorld` — the minimum of several worlds (the static map plus the tracked
  moving obstacles).

Coordinates are metres in the planning frame (2-D: x, y; 3-D: x north, y east, z down for
flights).  Times are GPS seconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class World(Protocol):
    """What a planner may ask of the world."""

    @property
    def dim(self) -> int:
        """2 or 3."""
        ...

    def clearance(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """(N,) signed distance (m) of the points ``p`` (N, dim) to the nearest obstacle
        surface (negative inside); ``t`` (N,) GPS s places moving obstacles (worlds
        without them ignore it)."""
        ...

    def gradient(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """(N, dim) gradient of :meth:`clearance` (unit length where it is defined)."""
        ...


def numeric_gradient(world: World, p: FloatArray, t: FloatArray | None = None,
                     h: float = 0.05) -> FloatArray:
    """(N, dim) central-difference gradient of ``world.clearance`` with step ``h`` (m)."""
    p = np.atleast_2d(np.asarray(p, dtype=np.float64))
    g = np.empty_like(p)
    for k in range(p.shape[1]):
        d = np.zeros(p.shape[1])
        d[k] = h
        g[:, k] = (world.clearance(p + d, t) - world.clearance(p - d, t)) / (2 * h)
    return g


def _seg_dist(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """(N, S) distance from points p (N, D) to segments a→b (S, D)."""
    ab = b - a
    ap = p[:, None, :] - a[None]
    den = np.maximum(np.sum(ab * ab, axis=-1), 1e-12)
    s = np.clip(np.sum(ap * ab[None], axis=-1) / den[None], 0.0, 1.0)
    q = a[None] + s[..., None] * ab[None]
    return np.asarray(np.linalg.norm(p[:, None, :] - q, axis=-1))


@dataclass(frozen=True)
class AnalyticWorld:
    """Obstacles as shapes, with exact clearance.

    Attributes:
        dim: 2 (footprints in x, y) or 3 (x, y, z down; the ground is z = 0 and
            obstacles stand on it, up to z = −height).
        cyl_xy_m: (C, 2) vertical cylinder centres; cyl_radius_m (C,); cyl_height_m (C,)
            (inf: unbounded).
        box_xy_m: (B, 2) box centres; box_half_m (B, 2) half lengths along the box's own
            x and y axes; box_yaw_rad (B,) yaw of the box's x axis from the frame's x axis
            towards y; box_height_m (B,).
        sph_p0_m: (S, dim) moving sphere centres at ``sph_t_ref_s`` (S,); sph_v_mps (S, dim)
            constant velocities; sph_radius_m (S,).  With ``t`` None the spheres are
            taken at their reference time.
        capsules: (K, 2, dim) segments with radii ``capsule_radius_m`` (K,) (walls of
            constructed worlds, or swept obstacles).
    """

    dim: int
    cyl_xy_m: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    cyl_radius_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    cyl_height_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    box_xy_m: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    box_half_m: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    box_yaw_rad: FloatArray = field(default_factory=lambda: np.zeros(0))
    box_height_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    sph_p0_m: FloatArray | None = None
    sph_v_mps: FloatArray | None = None
    sph_radius_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    sph_t_ref_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    capsules: FloatArray | None = None
    capsule_radius_m: FloatArray = field(default_factory=lambda: np.zeros(0))

    def _static(self, p: FloatArray) -> list[FloatArray]:
        parts: list[FloatArray] = []
        xy = p[:, :2]
        if len(self.cyl_radius_m):
            dh = np.linalg.norm(xy[:, None, :] - self.cyl_xy_m[None], axis=-1) \
                - self.cyl_radius_m[None]
            parts.append(self._extrude(dh, p, self.cyl_height_m))
        if len(self.box_half_m):
            c, s = np.cos(self.box_yaw_rad), np.sin(self.box_yaw_rad)
            rel = xy[:, None, :] - self.box_xy_m[None]
            u = rel[..., 0] * c[None] + rel[..., 1] * s[None]
            v = -rel[..., 0] * s[None] + rel[..., 1] * c[None]
            qx = np.abs(u) - self.box_half_m[None, :, 0]
            qy = np.abs(v) - self.box_half_m[None, :, 1]
            outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0))
            inside = np.minimum(np.maximum(qx, qy), 0.0)
            parts.append(self._extrude(outside + inside, p, self.box_height_m))
        if self.capsules is not None and len(self.capsules):
            d = _seg_dist(p, self.capsules[:, 0], self.capsules[:, 1]) \
                - self.capsule_radius_m[None]
            parts.append(d)
        return parts

    def _extrude(self, dh: FloatArray, p: FloatArray, height: FloatArray) -> FloatArray:
        """Signed distance of a vertical prism (footprint distance ``dh``, (N, K)) of the
        given heights standing on z = 0 (z down)."""
        if self.dim == 2:
            return dh
        up = -p[:, 2:3] - height[None]          # > 0 above the top
        up = np.where(np.isfinite(up), up, -np.inf)
        out = np.hypot(np.maximum(dh, 0), np.maximum(up, 0))
        inside = np.minimum(np.maximum(dh, up), 0.0)
        return np.asarray(out + inside)

    def sphere_centres(self, t: FloatArray | None, n: int) -> FloatArray:
        """(N, S, dim) sphere centres at the times ``t`` (N,) (reference time if None)."""
        assert self.sph_p0_m is not None and self.sph_v_mps is not None
        if t is None:
            return np.broadcast_to(self.sph_p0_m[None], (n, *self.sph_p0_m.shape))
        dt = np.asarray(t, dtype=np.float64).reshape(-1)[:, None] - self.sph_t_ref_s[None]
        return np.asarray(self.sph_p0_m[None] + dt[..., None] * self.sph_v_mps[None])

    def clearance_each(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """(N, K) clearance to each obstacle: cylinders, boxes, spheres, then capsules (the
        order of the truth file's obstacle ids)."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        parts = self._static(p)
        if self.sph_p0_m is not None and len(self.sph_radius_m):
            c = self.sphere_centres(t, len(p))
            d = np.linalg.norm(p[:, None, :] - c[..., :self.dim], axis=-1)
            parts.insert(len(parts) - (1 if self.capsules is not None and len(self.capsules)
                                       else 0), d - self.sph_radius_m[None])
        if not parts:
            return np.full((len(p), 0), np.inf)
        return np.concatenate(parts, axis=1)

    def clearance(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """See :class:`World`."""
        c = self.clearance_each(p, t)
        if c.shape[1] == 0:
            return np.full(len(c), np.inf)
        return np.asarray(np.min(c, axis=1))

    def gradient(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """See :class:`World` (central differences of the exact distance)."""
        return numeric_gradient(self, p, t)


@dataclass(frozen=True)
class UnionWorld:
    """The union of several worlds' obstacles: clearance is the minimum."""

    dim: int
    parts: tuple[World, ...]

    def clearance(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """See :class:`World`."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        out = np.full(len(p), np.inf)
        for w in self.parts:
            out = np.minimum(out, w.clearance(p, t))
        return out

    def gradient(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """The gradient of the part nearest to each point."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        if not self.parts:
            return np.zeros_like(p)
        c = np.stack([w.clearance(p, t) for w in self.parts])
        k = np.argmin(c, axis=0)
        out = np.zeros_like(p)
        for i, w in enumerate(self.parts):
            m = k == i
            if m.any():
                out[m] = w.gradient(p[m], None if t is None else np.asarray(t)[m])
        return out


class Checker:
    """Validity of points and edges in a world, with a count of points checked.

    A point is valid when it is inside the box [lo, hi] and its clearance is at least
    ``r_safe_m``.  Edges are checked at points no farther apart than ``resolution_m``
    (default half the safety radius, so a check can miss an obstacle corner by at most a
    quarter of the radius), both ends included.

    Args:
        world: the world.
        r_safe_m: safety radius (vehicle radius + margin), m.
        lo, hi: (dim,) the planning box.
        resolution_m: edge check spacing; default ``r_safe_m / 2``.
    """

    def __init__(self, world: World, r_safe_m: float, lo: npt.ArrayLike, hi: npt.ArrayLike,
                 resolution_m: float | None = None) -> None:
        self.world = world
        self.r_safe_m = float(r_safe_m)
        self.lo = np.asarray(lo, dtype=np.float64)
        self.hi = np.asarray(hi, dtype=np.float64)
        self.resolution_m = float(resolution_m if resolution_m is not None else r_safe_m / 2)
        self.n_checks = 0

    @property
    def dim(self) -> int:
        """Dimension of the space."""
        return len(self.lo)

    def valid(self, p: FloatArray, t: FloatArray | None = None) -> npt.NDArray[np.bool_]:
        """(N,) validity of the points (N, dim)."""
        p = np.atleast_2d(p)
        self.n_checks += len(p)
        inside: npt.NDArray[np.bool_] = np.asarray(((p >= self.lo) & (p <= self.hi)).all(axis=1))
        if inside.all():
            return np.asarray(self.world.clearance(p, t) >= self.r_safe_m)
        ok = inside.copy()
        if inside.any():
            ok[inside] = self.world.clearance(p[inside],
                                              None if t is None else np.asarray(t)[inside]) \
                >= self.r_safe_m
        return ok

    def edge_points(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """(K, dim) points from a to b (both included) at most ``resolution_m`` apart."""
        d = b - a
        n = max(1, math.ceil(math.sqrt(float(d @ d)) / self.resolution_m))
        s = np.arange(n + 1, dtype=np.float64)[:, None] * (1.0 / n)
        return np.asarray(a[None] + s * d[None])

    def edge_free(self, a: FloatArray, b: FloatArray) -> bool:
        """Whether the straight edge a→b is valid at every check point."""
        return bool(np.all(self.valid(self.edge_points(a, b))))

    def free_prefix(self, a: FloatArray, b: FloatArray) -> float:
        """Fraction s ∈ [0, 1] of the edge a→b that is valid from a (up to the last valid
        check point before the first invalid one; 1 when the whole edge is free)."""
        pts = self.edge_points(a, b)
        ok = self.valid(pts)
        if ok.all():
            return 1.0
        k = int(np.argmin(ok))
        return 0.0 if k == 0 else (k - 1) / (len(pts) - 1)


def path_clearance(world: World, path: FloatArray, step_m: float = 0.5,
                   times: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """Clearance densely along a polyline.

    Args:
        world: any world.
        path: (K, dim) vertices.
        step_m: spacing of the check points along each segment (m).
        times: (K,) GPS s at the vertices (interpolated along the path) for moving
            obstacles, or None.
    Returns:
        (s_m, clearance_m): (P,) arc length of each check point and its clearance.
    """
    path = np.asarray(path, dtype=np.float64)
    if len(path) == 1:
        return np.zeros(1), world.clearance(path, None if times is None else times[:1])
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s_v = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(s_v[-1] / step_m)) + 1)
    s = np.unique(np.concatenate([np.linspace(0.0, s_v[-1], n), s_v]))
    pts = np.stack([np.interp(s, s_v, path[:, k]) for k in range(path.shape[1])], axis=1)
    t = None if times is None else np.interp(s, s_v, np.asarray(times, dtype=np.float64))
    return s, world.clearance(pts, t)


def u_trap(dim: int = 2, depth_m: float = 20.0, width_m: float = 24.0,
           wall_m: float = 1.0) -> tuple[AnalyticWorld, FloatArray, FloatArray, FloatArray,
                                         FloatArray]:
    """A U-shaped trap between start and goal (its opening faces the start).

    The cup's bottom wall stands across the straight line from start to goal; its arms
    reach back towards the start, so gradient descent on a potential field runs into
    the cup and stops there.
    Returns:
        (world, start, goal, lo, hi) in metres (3-D: the walls are tall, the box spans
        z from −60 to −1 m).
    """
    x_bottom = 30.0
    half = width_m / 2
    walls = [((x_bottom, -half), (x_bottom, half)),
             ((x_bottom - depth_m, -half), (x_bottom, -half)),
             ((x_bottom - depth_m, half), (x_bottom, half))]
    if dim == 2:
        caps = np.array(walls, dtype=np.float64)
        start, goal = np.array([0.0, 0.0]), np.array([50.0, 0.0])
        lo, hi = np.array([-20.0, -40.0]), np.array([70.0, 40.0])
    else:
        # walls as vertical panels: capsules at several heights would leave gaps, so the
        # 3-D trap uses thin boxes of unbounded height
        caps = None
    if dim == 2:
        return (AnalyticWorld(dim=2, capsules=caps, capsule_radius_m=np.full(3, wall_m / 2)),
                start, goal, lo, hi)
    ctr, half_l, yaw = [], [], []
    for (ax, ay), (bx, by) in walls:
        ctr.append(((ax + bx) / 2, (ay + by) / 2))
        length = float(np.hypot(bx - ax, by - ay))
        half_l.append((length / 2 + wall_m / 2, wall_m / 2))
        yaw.append(float(np.arctan2(by - ay, bx - ax)))
    world = AnalyticWorld(dim=3, box_xy_m=np.array(ctr), box_half_m=np.array(half_l),
                          box_yaw_rad=np.array(yaw), box_height_m=np.full(3, np.inf))
    return (world, np.array([0.0, 0.0, -30.0]), np.array([50.0, 0.0, -30.0]),
            np.array([-20.0, -40.0, -60.0]), np.array([70.0, 40.0, -1.0]))


def stack_worlds(dim: int, worlds: Sequence[World]) -> World:
    """One world for several (the only one when there is one)."""
    if len(worlds) == 1:
        return worlds[0]
    return UnionWorld(dim, tuple(worlds))
