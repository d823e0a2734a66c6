"""Goals beyond the obstacles the laser has detected, so that the planners have to work.

A replay whose goals all lie in open space proves nothing.  Where a log has no mission
waypoints, each planning cycle takes a *detected obstacle* of the sensed map and puts the
goal behind it, on the far side as seen from the vehicle:

1. The detected obstacles are the connected groups (8-neighbours, ``scipy.ndimage.label``)
   of occupied cells of the static map within ``goal_max_range_m`` of the vehicle — every
   obstacle the laser has seen so far, not only those in the current scan — plus the tracked
   moving obstacles (at their position now).
2. Each cycle takes the one targeted least often so far (then the nearest): every detected
   obstacle gets its turn.  A target is remembered by its centroid; a later group counts as
   the same obstacle when a remembered centroid lies within its cells' bounding box grown by
   two cells and the safety radius.
3. The aim point is the group's cell nearest to its centroid (a cell that was hit, so the
   straight line to the goal crosses the obstacle); the goal lies on the horizontal line
   from the vehicle through the aim point, ``beyond_m`` past the group's farthest cell along
   that line, at the vehicle's height but no lower than ``min_alt_m`` above the frame's
   origin (3-D).  When that point is blocked in the sensed map or off the map, it is pushed
   further (by half of ``beyond_m``, three times), then the next target is tried.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from mavpost.planning.grid import EvidenceGrid

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class GoalPick:
    """A goal and how it was chosen.

    Attributes:
        goal_m: (dim,) the goal.
        how: words for the output.
        aim_m: (2,) the aim point (a detected obstacle's cell) or None (waypoint, given goal).
        target_key: what identifies the target ('cell x,y' or 'track n'), or None.
        times_before: how often that target had been used before.
    """

    goal_m: FloatArray
    how: str
    aim_m: FloatArray | None
    target_key: str | None
    times_before: int


@dataclass(frozen=True)
class Candidate:
    """A detected obstacle near the vehicle: its cells' centres (C, 2), centroid and aim."""

    cells_m: FloatArray
    centroid_m: FloatArray
    aim_m: FloatArray
    dist_m: float
    track_id: int | None = None


def detected_obstacles(grid: EvidenceGrid, pos_xy: FloatArray, max_range_m: float,
                       min_range_m: float) -> list[Candidate]:
    """The connected groups of occupied cells whose nearest cell lies between ``min_range_m``
    and ``max_range_m`` (horizontally) from ``pos_xy``."""
    s = grid.spec
    i0, i1, j0, j1 = grid.window(pos_xy - max_range_m, pos_xy + max_range_m)
    occ = grid.hits[i0:i1, j0:j1] >= grid.min_hits
    if not occ.any():
        return []
    lab, n = ndimage.label(occ, structure=np.ones((3, 3), dtype=bool))
    ii, jj = np.nonzero(lab)
    ll = lab[ii, jj] - 1
    order = np.argsort(ll, kind="stable")
    ii, jj, ll = ii[order], jj[order], ll[order]
    xy = np.stack([s.x0_m + (i0 + ii + 0.5) * s.cell_m, s.y0_m + (j0 + jj + 0.5) * s.cell_m],
                  axis=1)
    bounds = np.searchsorted(ll, np.arange(n + 1))
    out = []
    for g in range(n):
        c = xy[bounds[g]:bounds[g + 1]]
        d = np.linalg.norm(c - pos_xy, axis=1)
        dmin = float(d.min())
        if not (min_range_m <= dmin <= max_range_m):
            continue
        cen = c.mean(axis=0)
        aim = c[int(np.argmin(np.linalg.norm(c - cen, axis=1)))]
        out.append(Candidate(c, cen, aim, dmin))
    return out


class MapGoals:
    """Goals beyond detected obstacles (see module docstring).

    Args:
        beyond_m: distance of the goal past the obstacle's far side.
        max_range_m: obstacles farther than this are not targets.
        min_range_m: nor are those nearer than this (the vehicle is at them already).
        r_safe_m: the safety radius (identity test of remembered targets).
        min_alt_m: 3-D goals are at least this high (z ≤ −min_alt_m).
    """

    def __init__(self, beyond_m: float, max_range_m: float, min_range_m: float,
                 r_safe_m: float, min_alt_m: float) -> None:
        self.beyond_m = float(beyond_m)
        self.max_range_m = float(max_range_m)
        self.min_range_m = float(min_range_m)
        self.r_safe_m = float(r_safe_m)
        self.min_alt_m = float(min_alt_m)
        self.targets: list[tuple[FloatArray, int]] = []   # remembered centroids and counts
        self.track_counts: dict[int, int] = {}

    def _count(self, c: Candidate, cell_m: float) -> tuple[int, int | None]:
        """(times targeted before, index of the remembered target or None)."""
        if c.track_id is not None:
            return self.track_counts.get(c.track_id, 0), None
        grow = 2 * cell_m + self.r_safe_m
        lo = c.cells_m.min(axis=0) - grow
        hi = c.cells_m.max(axis=0) + grow
        n, idx = 0, None
        for k, (cen, cnt) in enumerate(self.targets):
            if bool(np.all(cen >= lo) and np.all(cen <= hi)):
                n += cnt
                idx = k if idx is None else idx
        return n, idx

    def pick(self, grid: EvidenceGrid, pos_m: FloatArray,
             moving: list[tuple[int, FloatArray, float]],
             blocked_at: object) -> GoalPick | None:
        """The goal of a cycle at the vehicle's position ``pos_m`` (dim,).

        Args:
            grid: the sensed map so far.
            pos_m: the vehicle's position.
            moving: (track id, centre (dim,), radius) of the tracked moving obstacles.
            blocked_at: callable(goal) → True when a goal point is blocked or off the map.
        """
        dim = len(pos_m)
        xy0 = np.asarray(pos_m[:2], dtype=np.float64)
        cands = detected_obstacles(grid, xy0, self.max_range_m, self.min_range_m)
        for tid, centre, radius in moving:
            d = float(np.linalg.norm(centre[:2] - xy0))
            if self.min_range_m <= d - radius <= self.max_range_m:
                ring = centre[:2] + radius * np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0],
                                                       [0.0, -1.0]])
                cands.append(Candidate(np.vstack([centre[None, :2], ring]), centre[:2].copy(),
                                       centre[:2].copy(), d - radius, tid))
        cell = grid.spec.cell_m
        scored = []
        for c in cands:
            n, idx = self._count(c, cell)
            scored.append((n, c.dist_m, c, idx))
        scored.sort(key=lambda x: (x[0], x[1]))
        for n, _, c, idx in scored[:8]:
            u = c.aim_m - xy0
            nu = float(np.linalg.norm(u))
            if nu < 1e-6:
                continue
            u = u / nu
            far = float(np.max((c.cells_m - xy0) @ u)) + cell
            for push in range(4):
                past = self.beyond_m * (1 + 0.5 * push)
                g = np.empty(dim)
                g[:2] = xy0 + (far + past) * u
                if dim == 3:
                    g[2] = min(float(pos_m[2]), -self.min_alt_m)
                if blocked_at(g):   # type: ignore[operator]
                    continue
                if c.track_id is not None:
                    self.track_counts[c.track_id] = n + 1
                    key = f"track {c.track_id}"
                    what = f"the moving obstacle tracked as {c.track_id}"
                else:
                    if idx is None:
                        self.targets.append((c.centroid_m.copy(), 1))
                    else:
                        cen, cnt = self.targets[idx]
                        self.targets[idx] = (cen, cnt + 1)
                    key = f"cell {c.aim_m[0]:.0f},{c.aim_m[1]:.0f}"
                    what = (f"the detected obstacle of {len(c.cells_m)} cells at "
                            f"({c.aim_m[0]:.0f}, {c.aim_m[1]:.0f}) m")
                how = f"{past:.0f} m beyond the far side of {what}, targeted {n} times before"
                return GoalPick(g, how, c.aim_m.copy(), key, n)
        return None
