"""Moving obstacles: clusters of returns that appear where the map saw free space, tracked
between scans with a velocity estimate, kept apart from the static map.

Per scan, the returns are split into clusters (neighbouring beams whose end points lie
within ``gap`` of each other, ``gap = max(gap_min_m, gap_beams · r · Δα)``).  A cluster
is a *candidate* when most of its points fall in cells the evidence grid has seen free
and never hit (:meth:`mavpost.planning.grid.EvidenceGrid.prior_free`): something is
there now that was not before.  Candidates are associated with the nearest track (gate
``gate_m`` plus the track's predicted motion); a track's velocity is the least-squares
slope of its last ``window`` centroids against time.  A track with at least ``min_hits``
observations, a speed of at least ``min_speed_mps`` and a motion larger than beam
quantisation could fake is *moving* (:meth:`Tracker._classify`) and stays so while its
speed is at least half that; any other is *static*, and its returns go into the static map
from then on.  A track not seen for
``max_age_s`` is dropped.

The planners see the moving tracks through :class:`MovingObstacles`
(:meth:`Tracker.moving_world`), replanning at every cycle against the predicted positions:

* a planner that plans in time (the kinodynamic RRT: each node carries its time, and every
  check along an arc asks for the obstacles at the time the vehicle is there) sees each
  track as a sphere (3-D) or disc (2-D) moving at its estimated velocity from its latest
  position, its radius the one estimated from the cluster's extent (see
  :meth:`Tracker.update`) plus ``radius_pad_m``, grown by ``growth_mps`` per second of
  prediction for the velocity's error;
* a geometric planner (no time) sees each track as the capsule its centre sweeps from now
  to now + horizon, at the radius grown to the horizon: wherever it may be in that time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from mavpost.planning.world import AnalyticWorld, numeric_gradient

FloatArray = npt.NDArray[np.float64]


def split_clusters(points: FloatArray, ok: npt.NDArray[np.bool_], ranges: FloatArray,
                   dalpha_rad: float, gap_min_m: float, gap_beams: float = 3.0
                   ) -> list[npt.NDArray[np.int64]]:
    """Beam indices of each cluster of returns in one scan (beams in angle order)."""
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return []
    a, b = idx[:-1], idx[1:]
    gap = np.maximum(gap_min_m, gap_beams * np.asarray(ranges, dtype=np.float64)[b] * dalpha_rad)
    step = np.linalg.norm(points[b] - points[a], axis=1)
    cut = np.flatnonzero(~((b - a <= 2) & (step <= gap))) + 1
    return [np.asarray(c, dtype=np.int64) for c in np.split(idx, cut)]


@dataclass
class Track:
    """One tracked cluster (mutable while tracking; reported as :class:`TrackState`)."""

    id: int
    t: list[float] = field(default_factory=list)
    c: list[FloatArray] = field(default_factory=list)
    radius_m: float = 0.0
    status: str = "tentative"

    def velocity(self, window: int) -> FloatArray:
        """Least-squares velocity over the last ``window`` centroids."""
        if len(self.t) < 2:
            return np.zeros(len(self.c[0]))
        t = np.asarray(self.t[-window:])
        c = np.asarray(self.c[-window:])
        tt = t - t.mean()
        den = float(np.sum(tt * tt))
        if den <= 0:
            return np.zeros(c.shape[1])
        return np.asarray((tt[:, None] * (c - c.mean(axis=0))).sum(axis=0) / den)

    def predict(self, t: float, window: int) -> FloatArray:
        """Centroid predicted at time t."""
        return np.asarray(self.c[-1] + self.velocity(window) * (t - self.t[-1]))


@dataclass(frozen=True)
class TrackState:
    """A track at one time: centre, velocity, radius, status ('moving', 'static',
    'tentative') and the number of scans it was seen in."""

    id: int
    t_gps_s: float
    centre_m: FloatArray
    velocity_mps: FloatArray
    radius_m: float
    status: str
    n_seen: int


@dataclass(frozen=True)
class TrackerConfig:
    """Figures of the tracker (see module docstring)."""

    gap_min_m: float = 3.0
    gate_m: float = 15.0
    window: int = 20
    min_hits: int = 4
    min_speed_mps: float = 1.0
    max_age_s: float = 3.0
    prior_free_share: float = 0.5
    radius_pad_m: float = 2.0
    growth_mps: float = 0.3
    dalpha_rad: float = float(np.deg2rad(1.0))
    max_radius_m: float = 20.0


class Tracker:
    """Tracks moving clusters across scans (see module docstring)."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self.tracks: list[Track] = []
        self._next = 0
        self.history: list[TrackState] = []

    def update(self, t: float, points: FloatArray, clusters: list[npt.NDArray[np.int64]],
               prior_free: npt.NDArray[np.bool_],
               origin: FloatArray | None = None) -> npt.NDArray[np.bool_]:
        """Feed one scan; return (M,) which beams' returns belong to the static map.

        Args:
            t: scan time.
            points: (M, dim) beam end points.
            clusters: beam indices of each cluster (:func:`split_clusters`).
            prior_free: (M,) whether each point's cell was seen free before.
            origin: (dim,) the laser's position: a cluster's centre is taken behind its
                centroid, 0.62 × its extent along the line of sight (the centre of a
                round body whose near face the returns are: its centroid lies π/4 R in
                front of the centre and its extent is 1.27 R), so that the changing
                viewpoint of a passing vehicle does not move the centre.
        """
        cfg = self.cfg
        static = np.ones(len(points), dtype=bool)
        self.tracks = [tr for tr in self.tracks if t - tr.t[-1] <= cfg.max_age_s]
        used: set[int] = set()
        for cl in clusters:
            cand = float(np.mean(prior_free[cl])) >= cfg.prior_free_share
            c = points[cl].mean(axis=0)
            ext = float(np.max(np.linalg.norm(points[cl] - c, axis=1))) if len(cl) > 1 else 0.0
            if origin is not None:
                los = c - origin
                c = c + 0.62 * ext * los / max(float(np.linalg.norm(los)), 1e-9)
            best, best_d = None, np.inf
            for tr in self.tracks:
                if tr.id in used:
                    continue
                dist = float(np.linalg.norm(tr.predict(t, cfg.window) - c))
                if dist < best_d:
                    best, best_d = tr, dist
            if best is not None and best_d <= cfg.gate_m:
                tr = best
            elif cand:
                tr = Track(self._next)
                self._next += 1
                self.tracks.append(tr)
            else:
                continue
            used.add(tr.id)
            tr.t.append(t)
            tr.c.append(c)
            tr.radius_m = max(tr.radius_m, ext / 1.27)
            if len(tr.t) >= cfg.min_hits:
                new = self._classify(tr, origin)
                # a track once moving stays moving while it keeps half the moving speed:
                # the line-fit test flickers as the viewpoint changes, and a moving body
                # put into the static map for a scan leaves the planners blind to it
                keep = tr.status == "moving" and float(np.linalg.norm(
                    tr.velocity(cfg.window))) >= 0.5 * cfg.min_speed_mps
                tr.status = "moving" if keep else new
            if tr.status != "static":
                static[cl] = False
            self.history.append(self.state(tr))
        return static

    def _classify(self, tr: Track, origin: FloatArray | None) -> str:
        """'moving' when the speed is at least ``min_speed_mps`` and the motion is real:
        the centroids moved farther than the beam spacing at the track's range could fake
        (a far tree hit by one beam, then the next, jumps by r·Δα), and they lie on a
        line (residual rms below the beam spacing)."""
        cfg = self.cfg
        v = tr.velocity(cfg.window)
        if float(np.linalg.norm(v)) < cfg.min_speed_mps:
            return "static"
        t = np.asarray(tr.t[-cfg.window:])
        c = np.asarray(tr.c[-cfg.window:])
        rng_m = float(np.linalg.norm(c[-1] - origin)) if origin is not None else 0.0
        quant = max(0.5 * cfg.gap_min_m, rng_m * cfg.dalpha_rad)
        moved = float(np.linalg.norm(c[-1] - c[0]))
        fit = c.mean(axis=0) + (t - t.mean())[:, None] * v
        rms = float(np.sqrt(np.mean(np.sum((c - fit) ** 2, axis=1))))
        if moved >= 2.0 * quant and rms <= quant and tr.radius_m <= cfg.max_radius_m:
            return "moving"
        return "static"

    def state(self, tr: Track) -> TrackState:
        """The current state of a track."""
        return TrackState(tr.id, tr.t[-1], np.asarray(tr.c[-1]),
                          tr.velocity(self.cfg.window), tr.radius_m, tr.status, len(tr.t))

    def active(self) -> list[TrackState]:
        """The tracks that are not static (moving and tentative)."""
        return [self.state(tr) for tr in self.tracks if tr.status != "static"]

    def moving_world(self, t0: float, horizon_s: float, dim: int) -> MovingObstacles | None:
        """The active tracks (in :meth:`active` order) predicted from t0 (None if none)."""
        act = self.active()
        if not act:
            return None
        c = np.array([s.centre_m + s.velocity_mps * (t0 - s.t_gps_s) for s in act])
        v = np.array([s.velocity_mps for s in act])
        r = np.array([s.radius_m + self.cfg.radius_pad_m for s in act])
        return MovingObstacles(dim, c.reshape(len(act), dim), v.reshape(len(act), dim), r,
                               float(t0), float(horizon_s), self.cfg.growth_mps)

    def swept_world(self, t0: float, horizon_s: float, dim: int) -> AnalyticWorld | None:
        """Capsules swept by the active tracks from t0 to t0 + horizon (None if none)."""
        w = self.moving_world(t0, horizon_s, dim)
        return None if w is None else w.swept()


@dataclass(frozen=True)
class MovingObstacles:
    """Tracked moving obstacles as a world (see module docstring).

    Attributes:
        dim: 2 or 3.
        centre_m: (K, dim) centres at ``t0_s``; velocity_mps (K, dim); radius_m (K,)
            (padded) at ``t0_s``.
        t0_s: the prediction's start (GPS s).
        horizon_s: how far ahead the capsules of time-less queries reach.
        growth_mps: radius growth per second of prediction.
    """

    dim: int
    centre_m: FloatArray
    velocity_mps: FloatArray
    radius_m: FloatArray
    t0_s: float
    horizon_s: float
    growth_mps: float = 0.3

    def swept(self) -> AnalyticWorld:
        """The capsules swept over the horizon (what a time-less query sees)."""
        caps = np.stack([self.centre_m, self.centre_m + self.velocity_mps * self.horizon_s],
                        axis=1)
        return AnalyticWorld(dim=self.dim, capsules=caps, capsule_radius_m=self.radius_m
                             + self.growth_mps * self.horizon_s)

    def clearance_each(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """(N, K) clearance to each obstacle: at the times ``t`` (N,), or swept when None."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        if t is None:
            return self.swept().clearance_each(p)
        dt = np.maximum(np.asarray(t, dtype=np.float64).reshape(-1) - self.t0_s, 0.0)
        c = self.centre_m[None] + dt[:, None, None] * self.velocity_mps[None]
        d = np.linalg.norm(p[:, None, :] - c, axis=-1)
        return np.asarray(d - self.radius_m[None] - self.growth_mps * dt[:, None])

    def clearance(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """See :class:`mavpost.planning.world.World`."""
        c = self.clearance_each(p, t)
        return np.asarray(c.min(axis=1)) if c.shape[1] else np.full(len(c), np.inf)

    def gradient(self, p: FloatArray, t: FloatArray | None = None) -> FloatArray:
        """See :class:`mavpost.planning.world.World` (central differences)."""
        return numeric_gradient(self, p, t)
