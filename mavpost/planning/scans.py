"""Laser scans to beams in the planning frame, with the vehicle's state at each scan.

Two pose sources:

* a navigation solution (the log's reference — its attitude is the reference IMU's, turned
  into the body's with the boresight ``C_br`` of the metadata — or a mavpost solution of
  the body): the planning frame
  m is the local north-east-down tangent plane at the solution's first sample (3-D).  For
  scan k at time t_k the body pose is interpolated from the solution (position linearly in
  ECEF, Euler angles on unwrapped yaw) and a beam at angle α goes along
  ``d_m = C_mn C_nb C_bl [cos α, −sin α, 0]`` from ``r_m + C_mn C_nb l_bl_b``, with the
  laser mounting ``C_bl`` and lever arm ``l_bl_b`` from the log's metadata;
* the planar poses logged with the scans (CARMEN, :attr:`LaserScans.poses`, which are the
  laser's poses): the frame is the log's own x, y plane with yaw counter-clockwise from x,
  and a beam at angle α goes along ``[cos(yaw + α), sin(yaw + α)]`` (2-D).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mavpost.errors import DataError
from mavpost.geo.frames import C_en, C_ne, ecef_from_lla, lla_from_ecef
from mavpost.geo.rotations import C_from_euler
from mavpost.log import FlightLog, LaserScans, NavSolution

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ScanBeams:
    """Every scan's beams and the vehicle's state, in the planning frame.

    Attributes:
        dim: 2 (planar log) or 3 (NED tangent plane).
        t_gps_s: (N,) scan times (GPS s; line order for logs without usable times).
        origin_m: (N, dim) laser position at each scan.
        dir_m: (N, M, dim) unit beam directions.
        range_m: (N, M) ranges, NaN: no return.
        max_range_m: the sensor's maximum range.
        pos_m: (N, dim) vehicle (body) position.
        vel_mps: (N, dim) vehicle velocity (finite differences for planar logs).
        heading_rad: (N,) course over ground (from x towards y).
        frame: words for the frame (said in outputs).
        origin_lla: (lat_rad, lon_rad, h_m) of the frame's origin (3-D), else None.
        pose_source: what gave the poses (said in outputs).
    """

    dim: int
    t_gps_s: FloatArray
    origin_m: FloatArray
    dir_m: FloatArray
    range_m: FloatArray
    max_range_m: float
    pos_m: FloatArray
    vel_mps: FloatArray
    heading_rad: FloatArray
    frame: str
    origin_lla: tuple[float, float, float] | None
    pose_source: str

    def __len__(self) -> int:
        return len(self.t_gps_s)

    def select(self, keep: npt.ArrayLike) -> ScanBeams:
        """The scans picked by a boolean mask or an index array (same frame)."""
        import dataclasses

        k = np.asarray(keep)
        return dataclasses.replace(
            self, t_gps_s=self.t_gps_s[k], origin_m=self.origin_m[k], dir_m=self.dir_m[k],
            range_m=self.range_m[k], pos_m=self.pos_m[k], vel_mps=self.vel_mps[k],
            heading_rad=self.heading_rad[k])

    def hit_points(self, k: int) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
        """(M, dim) end points of scan k's beams and (M,) which beams returned."""
        r = self.range_m[k]
        ok = np.isfinite(r) & (r < self.max_range_m)
        pts = self.origin_m[k][None] + np.where(ok, r, 0.0)[:, None] * self.dir_m[k]
        return pts, ok

    def to_ecef(self, p_m: FloatArray) -> FloatArray:
        """(N, 3) ECEF of planning-frame points (3-D frames only)."""
        if self.origin_lla is None:
            raise DataError("a planar log's frame has no place on the Earth")
        lat0, lon0, h0 = self.origin_lla
        r0 = np.asarray(ecef_from_lla(lat0, lon0, h0))
        return np.asarray(r0 + np.asarray(p_m, dtype=np.float64) @ np.asarray(C_ne(lat0, lon0)))


def _interp_rows(t: FloatArray, tq: FloatArray, y: FloatArray) -> FloatArray:
    return np.stack([np.interp(tq, t, y[:, k]) for k in range(y.shape[1])], axis=1)


def beams_from_solution(scans: LaserScans, sol: NavSolution, C_bl: npt.ArrayLike | None,
                        lever_bl_b_m: npt.ArrayLike | None, source: str,
                        C_br: npt.ArrayLike | None = None) -> ScanBeams:
    """Beams of the scans with the body pose of a navigation solution (see module docstring).

    Scans outside the solution's time span are dropped.  ``C_br`` (reference IMU r → body
    b) is given for a reference system's solution, whose attitude is that of r:
    ``C_nb = C_nr C_brᵀ``.

    Raises:
        DataError: no scan lies within the solution's time span.
    """
    tab = sol.table.sort_values("t_gps_s")
    ts = tab["t_gps_s"].to_numpy(np.float64)
    keep = (scans.t_gps_s >= ts[0] - 1e-6) & (scans.t_gps_s <= ts[-1] + 1e-6)
    if not keep.any():
        raise DataError(f"no laser scan lies within the {source} solution's time span "
                        f"({ts[0]:.1f}–{ts[-1]:.1f} GPS s); give a solution of this flight")
    t = scans.t_gps_s[keep]
    lat, lon, h = (tab[c].to_numpy(np.float64) for c in ("lat_rad", "lon_rad", "h_m"))
    r_e = np.asarray(ecef_from_lla(lat, lon, h))
    lat0, lon0, h0 = float(lat[0]), float(lon[0]), float(h[0])
    r0 = r_e[0]
    C_m_e = np.asarray(C_ne(lat0, lon0))
    r_q = _interp_rows(ts, t, r_e)
    pos = (r_q - r0) @ C_m_e.T
    lat_q, lon_q, _ = lla_from_ecef(r_q)
    C_mn = np.einsum("ij,njk->nik", C_m_e, np.asarray(C_en(lat_q, lon_q)))
    att = np.stack([tab["roll_rad"].to_numpy(np.float64), tab["pitch_rad"].to_numpy(np.float64),
                    np.unwrap(tab["yaw_rad"].to_numpy(np.float64))], axis=1)
    if not np.all(np.isfinite(att)):
        raise DataError(f"the {source} solution has no attitude at some epochs; the laser "
                        "beams need roll, pitch and yaw")
    a_q = _interp_rows(ts, t, att)
    C_nb = np.asarray(C_from_euler(a_q[:, 0], a_q[:, 1], a_q[:, 2]))
    if C_br is not None:
        C_nb = np.einsum("nij,kj->nik", C_nb, np.asarray(C_br, dtype=np.float64))
    Cbl = np.eye(3) if C_bl is None else np.asarray(C_bl, dtype=np.float64)
    lever = np.zeros(3) if lever_bl_b_m is None else np.asarray(lever_bl_b_m, dtype=np.float64)
    C_ml = np.einsum("nij,njk,kl->nil", C_mn, C_nb, Cbl)
    a = np.asarray(scans.angles_rad, dtype=np.float64)
    d_l = np.stack([np.cos(a), -np.sin(a), np.zeros_like(a)], axis=1)
    dirs = np.einsum("nij,mj->nmi", C_ml, d_l)
    origin = pos + np.einsum("nij,njk,k->ni", C_mn, C_nb, lever)
    v_n = _interp_rows(ts, t, tab[["vn_mps", "ve_mps", "vd_mps"]].to_numpy(np.float64))
    vel = np.einsum("nij,nj->ni", C_mn, v_n)
    return ScanBeams(
        dim=3, t_gps_s=t, origin_m=origin, dir_m=dirs, range_m=scans.ranges_m[keep],
        max_range_m=float(scans.max_range_m), pos_m=pos, vel_mps=vel,
        heading_rad=np.arctan2(vel[:, 1], vel[:, 0]),
        frame=(f"north-east-down tangent plane at {np.rad2deg(lat0):.6f}°, "
               f"{np.rad2deg(lon0):.6f}°, {h0:.1f} m (the {source}'s first sample)"),
        origin_lla=(lat0, lon0, h0), pose_source=source)


def beams_from_poses(scans: LaserScans, source: str = "the poses logged with the scans"
                     ) -> ScanBeams:
    """Beams of a planar log from its own laser poses (see module docstring)."""
    if scans.poses is None:
        raise DataError("these laser scans carry no poses; give a navigation solution "
                        "(--solution) of the same flight")
    p = np.asarray(scans.poses, dtype=np.float64)
    t = np.asarray(scans.t_gps_s, dtype=np.float64)
    a = np.asarray(scans.angles_rad, dtype=np.float64)
    th = p[:, 2:3] + a[None]
    dirs = np.stack([np.cos(th), np.sin(th)], axis=-1)
    pos = p[:, :2].copy()
    # velocity by differences along the log; times may be coarse or zero (CARMEN %g
    # stamps), so a scan's time step falls back to 1 s where it is not positive
    dt = np.diff(t)
    dt = np.where(dt > 1e-6, dt, 1.0)
    vel = np.zeros_like(pos)
    if len(pos) > 1:
        v = np.diff(pos, axis=0) / dt[:, None]
        vel[1:] = v
        vel[0] = v[0]
    return ScanBeams(
        dim=2, t_gps_s=t, origin_m=pos, dir_m=dirs, range_m=scans.ranges_m,
        max_range_m=float(scans.max_range_m), pos_m=pos, vel_mps=vel,
        heading_rad=p[:, 2].copy(), frame="the log's own planar x-y frame (yaw from x "
        "towards y)", origin_lla=None, pose_source=source)


def match_scans(scans: LaserScans, iterations: int = 30, max_pair_m: float = 0.3,
                max_range_m: float | None = None) -> FloatArray:
    """Planar poses (N, 3) of pose-less scans by scan matching: each scan is aligned to the
    previous one by point-to-point ICP (nearest neighbours by ``scipy.spatial.cKDTree``,
    the rigid motion by the SVD of the cross-covariance, pairs farther than ``max_pair_m``
    left out), starting from the previous step's motion; the poses chain the motions from
    (0, 0, 0).  Written here because scipy has no ICP; it drifts slowly, as odometry does.
    """
    from scipy.spatial import cKDTree

    a = np.asarray(scans.angles_rad, dtype=np.float64)
    rmax = scans.max_range_m if max_range_m is None else max_range_m
    pts = []
    for r in scans.ranges_m:
        ok = np.isfinite(r) & (r < rmax)
        pts.append(np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1))
    poses = np.zeros((len(pts), 3))
    step = np.zeros(3)
    for k in range(1, len(pts)):
        ref, cur = pts[k - 1], pts[k]
        if len(ref) < 10 or len(cur) < 10:
            poses[k] = _compose(poses[k - 1], step)
            continue
        tree = cKDTree(ref)
        th, t = step[2], step[:2].copy()
        for _ in range(iterations):
            R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
            q = cur @ R.T + t
            d, i = tree.query(q)
            m = d < max_pair_m
            if m.sum() < 10:
                break
            src, dst = cur[m], ref[i[m]]
            cs, cd = src.mean(axis=0), dst.mean(axis=0)
            u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
            Rn = (u @ vt).T
            if np.linalg.det(Rn) < 0:
                vt[-1] *= -1
                Rn = (u @ vt).T
            th_new = float(np.arctan2(Rn[1, 0], Rn[0, 0]))
            t_new = cd - Rn @ cs
            done = abs(th_new - th) < 1e-5 and float(np.linalg.norm(t_new - t)) < 1e-5
            th, t = th_new, t_new
            if done:
                break
        step = np.array([t[0], t[1], th])
        poses[k] = _compose(poses[k - 1], step)
    return poses


def _compose(p: FloatArray, d: FloatArray) -> FloatArray:
    """Pose p followed by the motion d given in p's frame."""
    c, s = np.cos(p[2]), np.sin(p[2])
    return np.array([p[0] + c * d[0] - s * d[1], p[1] + s * d[0] + c * d[1],
                     float(np.angle(np.exp(1j * (p[2] + d[2]))))])


def scan_beams(log: FlightLog, solution: NavSolution | None = None,
               solution_name: str = "") -> ScanBeams:
    """The beams of a log's laser scans with the best pose source it offers.

    Order: the given ``solution``; else the log's reference channel; else the planar poses
    logged with the scans; else poses from matching consecutive scans (:func:`match_scans`,
    2-D).

    Raises:
        DataError: the log has no laser scans.
    """
    if log.laser is None or len(log.laser) == 0:
        raise DataError("the log holds no laser scans; plan replay needs a laser channel "
                        "(MCAP /laser/scan, CARMEN FLASER/ROBOTLASER1 lines or a ROS "
                        "sensor_msgs/LaserScan topic)")
    if solution is not None:
        return beams_from_solution(log.laser, solution, log.meta.C_bl, log.meta.lever_arm_bl_b_m,
                                   solution_name or f"solution '{solution.name}'")
    if log.reference is not None:
        return beams_from_solution(log.laser, log.reference, log.meta.C_bl,
                                   log.meta.lever_arm_bl_b_m, "log's reference channel",
                                   C_br=log.meta.C_br)
    if log.laser.poses is not None:
        return beams_from_poses(log.laser)
    import dataclasses

    matched = dataclasses.replace(log.laser, poses=match_scans(log.laser))
    return beams_from_poses(matched, "scan matching of consecutive scans (ICP): the log has "
                            "no poses")
