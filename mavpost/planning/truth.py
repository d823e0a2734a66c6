"""The simulator's obstacle world, read from a flight's truth file — for checking paths only.

The truth file (``truth.json`` beside a simulated flight, key ``world``) describes vertical
cylinders, oriented boxes and moving spheres in the world frame w: the north-east-down
tangent plane at its ``origin``, ground z_w = 0 (see :mod:`mavpost.sim.world`).  The
replay never plans in it; it measures the true clearance of the paths the planners found.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mavpost.errors import FormatError
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.planning.world import AnalyticWorld

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TruthWorld:
    """The analytic truth world and where its frame lies.

    Attributes:
        world: obstacles in w (3-D, ids in :meth:`AnalyticWorld.clearance_each` order).
        origin_lla: (lat_rad, lon_rad, h_m) of w's origin.
        kinds: (K,) label of each obstacle (mast, tree, building, balloon, ...).
        path: the file.
    """

    world: AnalyticWorld
    origin_lla: tuple[float, float, float]
    kinds: tuple[str, ...]
    path: str

    def moving_only(self) -> AnalyticWorld | None:
        """The moving obstacles alone (None when there are none)."""
        w = self.world
        if w.sph_p0_m is None or len(w.sph_radius_m) == 0:
            return None
        return AnalyticWorld(dim=w.dim, sph_p0_m=w.sph_p0_m, sph_v_mps=w.sph_v_mps,
                             sph_radius_m=w.sph_radius_m, sph_t_ref_s=w.sph_t_ref_s)

    def from_ecef(self, r_e_m: FloatArray) -> FloatArray:
        """(N, 3) positions in w of ECEF points."""
        lat0, lon0, h0 = self.origin_lla
        r0 = np.asarray(ecef_from_lla(lat0, lon0, h0))
        return np.asarray((np.asarray(r_e_m) - r0) @ np.asarray(C_ne(lat0, lon0)).T)


def parse_world(w: dict[str, Any], path: str = "") -> TruthWorld:
    """A :class:`TruthWorld` from the ``world`` dictionary of a truth file."""
    cyl = w.get("cylinders", [])
    box = w.get("boxes", [])
    mov = w.get("moving", [])
    o = w["origin"]

    def arr(rows: list[dict[str, Any]], keys: tuple[str, ...]) -> FloatArray:
        return np.array([[float(r[k]) for k in keys] for r in rows],
                        dtype=np.float64).reshape(len(rows), len(keys))

    world = AnalyticWorld(
        dim=3,
        cyl_xy_m=arr(cyl, ("north_m", "east_m")),
        cyl_radius_m=arr(cyl, ("radius_m",))[:, 0],
        cyl_height_m=arr(cyl, ("height_m",))[:, 0],
        box_xy_m=arr(box, ("north_m", "east_m")),
        box_half_m=arr(box, ("half_length_m", "half_width_m")),
        box_yaw_rad=np.deg2rad(arr(box, ("yaw_deg",))[:, 0]),
        box_height_m=arr(box, ("height_m",))[:, 0],
        sph_p0_m=np.array([m["p0_w_m"] for m in mov], dtype=np.float64).reshape(len(mov), 3),
        sph_v_mps=np.array([m["v_w_mps"] for m in mov], dtype=np.float64).reshape(len(mov), 3),
        sph_radius_m=arr(mov, ("radius_m",))[:, 0],
        sph_t_ref_s=arr(mov, ("t_ref_gps_s",))[:, 0],
    )
    kinds = tuple(str(r.get("kind", "")) for r in (*cyl, *box, *mov))
    return TruthWorld(world, (float(np.deg2rad(o["lat_deg"])), float(np.deg2rad(o["lon_deg"])),
                              float(o["h_m"])), kinds, path)


def truth_world(path: str | Path) -> TruthWorld:
    """Read the obstacle world of a truth file.

    Raises:
        FormatError: not JSON, or no obstacle world in it.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FormatError(p, "", f"cannot read it as a truth file ({err}); give the "
                          "truth.json written beside a simulated flight") from err
    if not isinstance(doc, dict) or not isinstance(doc.get("world"), dict):
        raise FormatError(p, "key 'world'", "no obstacle world in this file; give the "
                          "truth.json written beside a simulated flight")
    try:
        return parse_world(doc["world"], str(p))
    except (KeyError, TypeError, ValueError) as err:
        raise FormatError(p, "key 'world'", f"obstacle world incomplete ({err})") from err


class TruthLabeller:
    """Which true obstacle a sensed cell or a tracked obstacle is — for checking only.

    A sensed (occupied) cell belongs to the true obstacle whose footprint is nearest to its
    centre, when that is within ``tol_m`` (default: one cell plus 1 m); a tracked moving
    obstacle to the true moving obstacle nearest (horizontally) to its centre at the same
    time, when within the two radii plus ``track_tol_m``.

    Args:
        truth: the truth world.
        beams: the replay's beams (their frame's place on the Earth).
        r_safe_m: the safety radius of the planners.
        cell_m: the sensed map's cell size.
    """

    def __init__(self, truth: TruthWorld, beams: Any, r_safe_m: float, cell_m: float,
                 tol_m: float | None = None, track_tol_m: float = 10.0) -> None:
        import dataclasses

        self.truth = truth
        self.beams = beams
        self.r_safe_m = float(r_safe_m)
        self.cell_m = float(cell_m)
        self.tol_m = float(tol_m if tol_m is not None else cell_m + 1.0)
        self.track_tol_m = float(track_tol_m)
        self.foot = dataclasses.replace(truth.world, dim=2)
        w = truth.world
        self.n_static = len(w.cyl_radius_m) + len(w.box_half_m)

    def to_w(self, p_m: FloatArray, z_m: float) -> FloatArray:
        """(N, 3) truth-frame positions of planning-frame points (N, 2 or 3); 2-D points
        take the height ``z_m``."""
        p = np.atleast_2d(np.asarray(p_m, dtype=np.float64))
        if p.shape[1] == 2:
            p = np.column_stack([p, np.full(len(p), z_m)])
        return self.truth.from_ecef(self.beams.to_ecef(p))

    def label_cells(self, xy_m: FloatArray, z_m: float, t_s: float) -> npt.NDArray[np.int64]:
        """(N,) the true obstacle id of each sensed cell centre (N, 2), −1 for none."""
        if len(xy_m) == 0:
            return np.zeros(0, dtype=np.int64)
        pw = self.to_w(xy_m, z_m)[:, :2]
        ce = self.foot.clearance_each(pw, np.full(len(pw), t_s))
        if ce.shape[1] == 0:
            return np.full(len(pw), -1, dtype=np.int64)
        j = np.argmin(ce, axis=1)
        return np.where(ce[np.arange(len(j)), j] <= self.tol_m, j, -1).astype(np.int64)

    def label_track(self, centre_m: FloatArray, radius_m: float, t_s: float) -> int | None:
        """The id of the true moving obstacle a tracked one follows, or None."""
        w = self.truth.world
        if w.sph_p0_m is None or len(w.sph_radius_m) == 0:
            return None
        pw = self.to_w(np.asarray(centre_m)[None], 0.0)
        c = w.sphere_centres(np.array([t_s]), 1)[0]
        d = np.linalg.norm(c[:, :2] - pw[0, :2], axis=1) - w.sph_radius_m - radius_m
        s = int(np.argmin(d))
        return self.n_static + s if float(d[s]) <= self.track_tol_m else None

    def label_target(self, pick: Any, start_m: FloatArray, active: list[Any],
                     t_s: float) -> int | None:
        """The true obstacle a goal's target is (a :class:`~mavpost.planning.goals.GoalPick`)."""
        key = pick.target_key or ""
        if key.startswith("track "):
            tid = int(key.split()[1])
            for a in active:
                if a.id == tid:
                    return self.label_track(a.centre_m + a.velocity_mps * (t_s - a.t_gps_s),
                                            a.radius_m, t_s)
            return None
        lab = self.label_cells(np.asarray(pick.aim_m)[None], float(start_m[-1]), t_s)
        return int(lab[0]) if lab[0] >= 0 else None

    def blocking(self, grid: Any, start_m: FloatArray, goal_m: FloatArray, active: list[Any],
                 swept: Any, t_s: float) -> tuple[int, ...]:
        """The true obstacles whose sensed cells (or tracked capsules) the straight line
        start → goal passes within the safety radius of (checked every 0.5 m)."""
        from scipy.spatial import cKDTree

        s = grid.spec
        n = max(2, int(np.ceil(float(np.linalg.norm(goal_m - start_m)) / 0.5)) + 1)
        line = start_m[None] + np.linspace(0.0, 1.0, n)[:, None] * (goal_m - start_m)[None]
        reach = self.r_safe_m + s.cell_m
        i0, i1, j0, j1 = grid.window(line[:, :2].min(axis=0) - reach,
                                     line[:, :2].max(axis=0) + reach)
        ii, jj = np.nonzero(grid.hits[i0:i1, j0:j1] >= grid.min_hits)
        out: set[int] = set()
        if len(ii):
            xy = np.stack([s.x0_m + (i0 + ii + 0.5) * s.cell_m,
                           s.y0_m + (j0 + jj + 0.5) * s.cell_m], axis=1)
            near = cKDTree(xy).query_ball_point(line[:, :2], self.r_safe_m + 0.5 * s.cell_m)
            idx = sorted({int(q) for row in near for q in row})
            if idx:
                lab = self.label_cells(xy[idx], float(start_m[-1]), t_s)
                out |= {int(v) for v in lab if v >= 0}
        if swept is not None and active:
            ce = swept.clearance_each(line)
            for k, a in enumerate(active):
                if float(ce[:, k].min()) < self.r_safe_m:
                    lab_t = self.label_track(a.centre_m + a.velocity_mps * (t_s - a.t_gps_s),
                                             a.radius_m, t_s)
                    if lab_t is not None:
                        out.add(lab_t)
        return tuple(sorted(out))

    def detected(self, occupied: npt.NDArray[np.bool_], spec: Any, z_m: float, t_s: float,
                 tracks: Any) -> tuple[int, ...]:
        """The true obstacles the final map holds a cell of, or a moving track followed."""
        ii, jj = np.nonzero(occupied)
        xy = np.stack([spec.x0_m + (ii + 0.5) * spec.cell_m,
                       spec.y0_m + (jj + 0.5) * spec.cell_m], axis=1)
        out = {int(v) for v in self.label_cells(xy, z_m, t_s) if v >= 0 and v < self.n_static}
        for tr in tracks:
            if tr["status"] == "moving":
                lab = self.label_track(np.asarray(tr["centre_m"]), tr["radius_m"],
                                       tr["t_gps_s"])
                if lab is not None:
                    out.add(lab)
        return tuple(sorted(out))
