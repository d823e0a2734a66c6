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
quantisation could fake is *moving* (:meth:`Tracker._classify`); any other is *static*,
and its returns go into the static map from then on.  A track not seen for
``max_age_s`` is dropped.

The planners see each moving track as a capsule: the segment swept by its centre from
now to now + horizon at its estimated velocity, with the radius estimated from the
cluster's extent (see :meth:`Tracker.update`) plus ``radius_pad_m`` — replanning at every
scan against the predicted positions.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from mavpost.planning.world import AnalyticWorld

FloatArray = npt.NDArray[np.float64]


def split_clusters(points: FloatArray, ok: npt.NDArray[np.bool_], ranges: FloatArray,
                   dalpha_rad: float, gap_min_m: float, gap_beams: float = 3.0
                   ) -> list[npt.NDArray[np.int64]]:
    """Beam indices of each cluster of returns in one scan (beams in angle order)."""
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return []
    out: list[npt.NDArray[np.int64]] = []
    cur = [int(idx[0])]
    for a, b in itertools.pairwise(idx):
        gap = max(gap_min_m, gap_beams * float(ranges[b]) * dalpha_rad)
        if b - a <= 2 and float(np.linalg.norm(points[b] - points[a])) <= gap:
            cur.append(int(b))
        else:
            out.append(np.array(cur, dtype=np.int64))
            cur = [int(b)]
    out.append(np.array(cur, dtype=np.int64))
    return out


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
                tr.status = self._classify(tr, origin)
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

    def swept_world(self, t0: float, horizon_s: float, dim: int) -> AnalyticWorld | None:
        """Capsules swept by the active tracks from t0 to t0 + horizon (None if none)."""
        act = self.active()
        if not act:
            return None
        caps = np.empty((len(act), 2, dim))
        rad = np.empty(len(act))
        for k, s in enumerate(act):
            a = s.centre_m + s.velocity_mps * (t0 - s.t_gps_s)
            caps[k, 0] = a
            caps[k, 1] = a + s.velocity_mps * horizon_s
            rad[k] = s.radius_m + self.cfg.radius_pad_m
        return AnalyticWorld(dim=dim, capsules=caps, capsule_radius_m=rad)
