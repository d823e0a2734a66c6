"""The map sensed by the laser: an evidence grid built by ray casting, and its distance field.

Evidence grid
    A horizontal grid of square cells (x, y of the planning frame) holding three counts per
    cell: *hits* (a beam ended there), *free* (a beam passed through it) and *shadow* (the
    cell lies within ``shadow_m`` behind a hit, unseen).  Every beam marks the cells it
    crosses free up to its end point and the end cell hit; a beam without a return marks
    free up to the maximum range and nothing else (a no-return is no obstacle).  A 3-D beam
    (a fan tilted in a banked turn) marks free only where it is within ``free_band_m`` of
    the laser's height, so a beam that passes high over a tree does not erase it.
    A cell is *occupied* when at least ``min_hits`` static returns ended in it.  Free counts
    do not erase hits: a beam can graze past a thin obstacle inside a cell (a mast in a
    2 m cell, passed by the same beam in each of 600 scans on the ground), so free counts
    serve the shadow rule and the detection of moving obstacles, not occupancy.  A cell is
    *blocked* for planning when occupied, or in a shadow that no beam has ever seen free —
    the unseen back of an obstacle is not assumed empty.

    A planar fan cannot measure heights, so in 3-D a sensed obstacle is a column from the
    ground up (conservative: the planners go around, never over).

Distance field
    :meth:`EvidenceGrid.world` crops the grid to a planning box and runs an exact Euclidean
    distance transform (``scipy.ndimage.distance_transform_edt``) on the blocked cells; the
    clearance of a point is the bilinearly interpolated distance to the nearest blocked
    cell centre minus half a cell, and its gradient that of the field.  Inflation by the
    vehicle radius and margin is the planners' threshold on that clearance
    (:class:`mavpost.planning.world.Checker`).

The ray casting loop is compiled with numba (a scan of the sample flight crosses ~30 000
cells); everything else is numpy/scipy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit
from scipy import ndimage

FloatArray = npt.NDArray[np.float64]


@njit(cache=True)
def _mark(arr: np.ndarray, i: int, j: int) -> None:
    if 0 <= i < arr.shape[0] and 0 <= j < arr.shape[1]:
        arr[i, j] += 1


@njit(cache=True)
def _cast(hits: np.ndarray, free: np.ndarray, shadow: np.ndarray, x0: float, y0: float,
          cell: float, ox: np.ndarray, oy: np.ndarray, dx: np.ndarray, dy: np.ndarray,
          free_len: np.ndarray, hit_len: np.ndarray, is_hit: np.ndarray,
          shadow_len: float) -> None:  # pragma: no cover - compiled
    step = 0.5 * cell
    for k in range(ox.size):
        hi = -1
        hj = -1
        if is_hit[k]:
            hi = int(np.floor((ox[k] + dx[k] * hit_len[k] - x0) / cell))
            hj = int(np.floor((oy[k] + dy[k] * hit_len[k] - y0) / cell))
        li = -(1 << 30)
        lj = -(1 << 30)
        n = int(free_len[k] / step)
        for s in range(n + 1):
            r = min(s * step, free_len[k])
            i = int(np.floor((ox[k] + dx[k] * r - x0) / cell))
            j = int(np.floor((oy[k] + dy[k] * r - y0) / cell))
            if (i == li and j == lj) or (i == hi and j == hj):
                continue
            li = i
            lj = j
            _mark(free, i, j)
        if is_hit[k]:
            _mark(hits, hi, hj)
            li = hi
            lj = hj
            n2 = int(shadow_len / step)
            for s in range(1, n2 + 1):
                r = hit_len[k] + s * step
                i = int(np.floor((ox[k] + dx[k] * r - x0) / cell))
                j = int(np.floor((oy[k] + dy[k] * r - y0) / cell))
                if i == li and j == lj:
                    continue
                li = i
                lj = j
                _mark(shadow, i, j)


@njit(cache=True)
def bilinear(f: np.ndarray, x0: float, y0: float, cell: float, xs: np.ndarray,
             ys: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """(N,) bilinear interpolation of the cell-centred field ``f`` (nx, ny) of a grid with
    corner (x0, y0) and cell size ``cell`` at the points (xs, ys); points off the grid take
    the value at its nearest edge."""
    nx, ny = f.shape
    out = np.empty(xs.size)
    for k in range(xs.size):
        u = min(max((xs[k] - x0) / cell - 0.5, 0.0), nx - 1.0)
        v = min(max((ys[k] - y0) / cell - 0.5, 0.0), ny - 1.0)
        i = min(int(np.floor(u)), max(nx - 2, 0))
        j = min(int(np.floor(v)), max(ny - 2, 0))
        fu = u - i
        fv = v - j
        i1 = min(i + 1, nx - 1)
        j1 = min(j + 1, ny - 1)
        out[k] = ((1 - fu) * (1 - fv) * f[i, j] + fu * (1 - fv) * f[i1, j]
                  + (1 - fu) * fv * f[i, j1] + fu * fv * f[i1, j1])
    return out


@dataclass(frozen=True)
class GridSpec:
    """Where a grid lies: the corner (x0, y0) of cell (0, 0), the cell size and the shape."""

    x0_m: float
    y0_m: float
    cell_m: float
    nx: int
    ny: int

    @staticmethod
    def covering(lo_xy: npt.ArrayLike, hi_xy: npt.ArrayLike, cell_m: float) -> GridSpec:
        """The grid of ``cell_m`` cells that covers the box [lo, hi] (x, y)."""
        lo = np.floor(np.asarray(lo_xy, dtype=np.float64) / cell_m) * cell_m
        hi = np.asarray(hi_xy, dtype=np.float64)
        n = np.maximum(np.ceil((hi - lo) / cell_m).astype(int), 1)
        return GridSpec(float(lo[0]), float(lo[1]), float(cell_m), int(n[0]), int(n[1]))

    def index(self, xy: FloatArray) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """Cell indices (i, j) of the points (N, 2) (may fall outside the grid)."""
        i = np.floor((xy[:, 0] - self.x0_m) / self.cell_m).astype(np.int64)
        j = np.floor((xy[:, 1] - self.y0_m) / self.cell_m).astype(np.int64)
        return i, j

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_lo, x_hi, y_lo, y_hi) of the grid, m."""
        return (self.x0_m, self.x0_m + self.nx * self.cell_m,
                self.y0_m, self.y0_m + self.ny * self.cell_m)


class EvidenceGrid:
    """Hit, free and shadow counts per cell (see module docstring).

    Args:
        spec: the grid.
        min_hits: static returns that make a cell occupied.
        shadow_m: depth of the unseen shadow behind each hit that counts as blocked
            until a beam sees it free.
        free_band_m: in 3-D, beams mark free only within this height of the laser.
    """

    def __init__(self, spec: GridSpec, min_hits: int = 1, shadow_m: float = 0.0,
                 free_band_m: float = np.inf) -> None:
        self.spec = spec
        self.min_hits = int(min_hits)
        self.shadow_m = float(shadow_m)
        self.free_band_m = float(free_band_m)
        self.hits = np.zeros((spec.nx, spec.ny), dtype=np.int32)
        self.free = np.zeros((spec.nx, spec.ny), dtype=np.int32)
        self.shadow = np.zeros((spec.nx, spec.ny), dtype=np.int32)

    def integrate(self, origin_m: FloatArray, dir_m: FloatArray, range_m: FloatArray,
                  max_range_m: float, static: npt.NDArray[np.bool_] | None = None) -> None:
        """Ray-cast one scan (or several) into the grid.

        Args:
            origin_m: (R, 2 or 3) beam origins in the planning frame, m.
            dir_m: (R, 2 or 3) unit beam directions (3-D: z down).
            range_m: (R,) ranges; NaN (or ≥ ``max_range_m``) where there was no return.
            max_range_m: the sensor's maximum range.
            static: (R,) False for returns that belong to moving obstacles: their beams
                mark free up to the return but leave no hit or shadow.  Default: all True.
        """
        o = np.asarray(origin_m, dtype=np.float64)
        d = np.asarray(dir_m, dtype=np.float64)
        r = np.asarray(range_m, dtype=np.float64)
        if len(r) == 0:
            return
        ret = np.isfinite(r) & (r < max_range_m)
        length = np.where(ret, r, max_range_m)
        h = np.hypot(d[:, 0], d[:, 1])
        h = np.maximum(h, 1e-9)
        band = np.full(len(r), np.inf)
        if d.shape[1] == 3 and np.isfinite(self.free_band_m):
            vz = np.abs(d[:, 2])
            band = np.where(vz > 1e-9, self.free_band_m / np.maximum(vz, 1e-9), np.inf)
        free_len = np.minimum(length, band) * h
        # nothing to mark beyond the grid's edge: stop each ray where it leaves the grid
        ux, uy = d[:, 0] / h, d[:, 1] / h
        x0, x1, y0, y1 = self.spec.extent
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(ux > 0, (x1 - o[:, 0]) / ux, np.where(ux < 0, (x0 - o[:, 0]) / ux,
                                                                  np.inf))
            ty = np.where(uy > 0, (y1 - o[:, 1]) / uy, np.where(uy < 0, (y0 - o[:, 1]) / uy,
                                                                  np.inf))
        free_len = np.minimum(free_len, np.maximum(np.minimum(tx, ty), 0.0) + self.spec.cell_m)
        is_hit = ret if static is None else ret & np.asarray(static, dtype=bool)
        _cast(self.hits, self.free, self.shadow, self.spec.x0_m, self.spec.y0_m,
              self.spec.cell_m, o[:, 0].copy(), o[:, 1].copy(), (d[:, 0] / h).copy(),
              (d[:, 1] / h).copy(), free_len, length * h, is_hit, self.shadow_m)

    def occupied(self) -> npt.NDArray[np.bool_]:
        """(nx, ny) occupied cells."""
        return np.asarray(self.hits >= self.min_hits)

    def blocked(self) -> npt.NDArray[np.bool_]:
        """(nx, ny) cells a planner must not enter: occupied, or unseen shadow."""
        return np.asarray(self.occupied() | ((self.shadow > 0) & (self.free == 0)))

    def prior_free(self, xy: FloatArray, min_free: int = 2) -> npt.NDArray[np.bool_]:
        """(N,) whether the cells of the points were seen free (≥ ``min_free`` beams) and
        never hit: a return there now is something that moved in."""
        i, j = self.spec.index(xy)
        ok = (i >= 0) & (i < self.spec.nx) & (j >= 0) & (j < self.spec.ny)
        out = np.zeros(len(xy), dtype=bool)
        out[ok] = (self.free[i[ok], j[ok]] >= min_free) & (self.hits[i[ok], j[ok]] == 0)
        return out

    def world(self, lo: npt.ArrayLike, hi: npt.ArrayLike, dim: int,
              pad_m: float = 0.0) -> GridWorld:
        """The distance-field world of the blocked cells within the box [lo, hi] (+ pad).

        Obstacles outside the crop are not seen by the returned world, so ``pad_m`` should
        exceed the largest clearance the caller cares about (the potential field's
        influence distance)."""
        lo = np.asarray(lo, dtype=np.float64)[:2] - pad_m
        hi = np.asarray(hi, dtype=np.float64)[:2] + pad_m
        s = self.spec
        i0, i1, j0, j1 = self.window(lo, hi)
        blk = self.blocked_window(i0, i1, j0, j1)
        sub = GridSpec(s.x0_m + i0 * s.cell_m, s.y0_m + j0 * s.cell_m, s.cell_m,
                       i1 - i0, j1 - j0)
        return GridWorld.from_blocked(blk, sub, dim)

    def window(self, lo_xy: npt.ArrayLike, hi_xy: npt.ArrayLike) -> tuple[int, int, int, int]:
        """Index bounds (i0, i1, j0, j1) (end exclusive, at least one cell) of the cells
        covering the box [lo, hi] (x, y), clipped to the grid."""
        lo = np.asarray(lo_xy, dtype=np.float64)
        hi = np.asarray(hi_xy, dtype=np.float64)
        s = self.spec
        i0 = int(np.clip(np.floor((lo[0] - s.x0_m) / s.cell_m), 0, s.nx - 1))
        i1 = int(np.clip(np.ceil((hi[0] - s.x0_m) / s.cell_m) + 1, i0 + 1, s.nx))
        j0 = int(np.clip(np.floor((lo[1] - s.y0_m) / s.cell_m), 0, s.ny - 1))
        j1 = int(np.clip(np.ceil((hi[1] - s.y0_m) / s.cell_m) + 1, j0 + 1, s.ny))
        return i0, i1, j0, j1

    def blocked_window(self, i0: int, i1: int, j0: int, j1: int) -> npt.NDArray[np.bool_]:
        """The :meth:`blocked` cells of an index window only (no full-grid pass)."""
        h = self.hits[i0:i1, j0:j1]
        return np.asarray((h >= self.min_hits) | ((self.shadow[i0:i1, j0:j1] > 0)
                                                  & (self.free[i0:i1, j0:j1] == 0)))

    def blocked_near(self, xy: npt.ArrayLike, radius_m: float) -> bool:
        """Whether a blocked cell lies within ``radius_m`` (in cells, rounded up) of the
        point, or the point is off the grid."""
        p = np.asarray(xy, dtype=np.float64)[:2]
        i, j = self.spec.index(p[None])
        if not (0 <= i[0] < self.spec.nx and 0 <= j[0] < self.spec.ny):
            return True
        rr = int(np.ceil(radius_m / self.spec.cell_m))
        return bool(self.blocked_window(max(int(i[0]) - rr, 0), int(i[0]) + rr + 1,
                                        max(int(j[0]) - rr, 0), int(j[0]) + rr + 1).any())


class GridWorld:
    """Clearance from a distance field over blocked cells (see module docstring).

    Args:
        dist_m: (nx, ny) distance of each cell centre to the nearest blocked cell centre
            (inf everywhere when nothing is blocked).
        spec: where the grid lies.
        dim: 2 or 3 (3: columns, z ignored).
    """

    def __init__(self, dist_m: FloatArray, spec: GridSpec, dim: int) -> None:
        self.dim = dim
        self.spec = spec
        self.dist_m = dist_m
        self.empty = bool(np.all(np.isinf(dist_m)))
        if self.empty:
            self._gx = self._gy = np.zeros_like(dist_m)
        else:
            gx, gy = np.gradient(dist_m, spec.cell_m) if min(dist_m.shape) > 1 else (
                np.zeros_like(dist_m), np.zeros_like(dist_m))
            self._gx, self._gy = np.asarray(gx), np.asarray(gy)

    @staticmethod
    def from_blocked(blocked: npt.NDArray[np.bool_], spec: GridSpec, dim: int) -> GridWorld:
        """The world of a blocked-cell mask."""
        if not blocked.any():
            return GridWorld(np.full(blocked.shape, np.inf), spec, dim)
        dist = ndimage.distance_transform_edt(~blocked) * spec.cell_m
        return GridWorld(np.asarray(dist, dtype=np.float64), spec, dim)

    def _interp(self, f: FloatArray, xy: FloatArray) -> FloatArray:
        s = self.spec
        return bilinear(f, s.x0_m, s.y0_m, s.cell_m, np.ascontiguousarray(xy[:, 0]),
                        np.ascontiguousarray(xy[:, 1]))

    def clearance(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """See :class:`mavpost.planning.world.World` (z and t are ignored)."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        if self.empty:
            return np.full(len(p), np.inf)
        return self._interp(self.dist_m, p[:, :2]) - 0.5 * self.spec.cell_m

    def gradient(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """See :class:`mavpost.planning.world.World` (horizontal in 3-D)."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        g = np.zeros_like(p)
        g[:, 0] = self._interp(self._gx, p[:, :2])
        g[:, 1] = self._interp(self._gy, p[:, :2])
        n = np.linalg.norm(g, axis=1, keepdims=True)
        return np.asarray(np.where(n > 1e-12, g / np.maximum(n, 1e-12), 0.0))

    def blocked_mask(self) -> npt.NDArray[np.bool_]:
        """(nx, ny) the blocked cells (distance zero)."""
        return np.asarray(self.dist_m == 0.0)
