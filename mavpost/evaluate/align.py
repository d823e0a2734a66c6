"""Alignment of a solution to a reference: in time, in space and in attitude (boresight).

Time
    Readers put every clock on GPS time; a reference whose stamps are UTC (a reader that
    could not tell) is moved with ``ref_time_scale="utc"``.  The reference is
    interpolated to each solution epoch — linearly for position, velocity and 1σ, by the
    shortest rotation (SO(3), :func:`slerp_euler`) for attitude — where it has samples
    on both sides at most ``max_gap_s`` apart, or one sample within ``tolerance_s``;
    other epochs are not compared.  A constant time offset ``dt`` (the solution's stamps
    are late by ``dt``: its value at tag t belongs to t − dt) can be given or estimated:
    to first order the position error is ``b − v_ref dt`` with a constant bias b, which
    is solved by least squares on the three axes and iterated.

Space
    Position is compared at the solution's point.  Points are given as lever arms from the
    IMU (body frame b, metres): the solution's point is the IMU (``config["point"] ==
    "body"``) or the antenna (``"antenna"``, lever arm ``antenna_lever_arm_b_m``), the
    reference's the IMU or its own point (``ref_lever_arm_b_m``, e.g. a reference IMU a
    few centimetres from the MEMS IMU, or ``"antenna"`` for an RTK track).  The reference
    is carried by ``r += C_nb (l_sol − l_ref)`` and ``v += d(C_nb)/dt (l_sol − l_ref)``
    with the reference's attitude (boresight removed), else the solution's own.

Boresight
    The reference reports ``C_nr`` of its own IMU frame r; the body attitude is
    ``C_nb = C_nr C_brᵀ``.  ``C_br`` is given (roll, pitch, yaw), assumed identity, or
    estimated from ``C_nb,solᵀ C_nr`` over the compared epochs: weighted by the
    attitude 1σ of the solution and the reference where the solution has them (so the
    levelling on the ground and the epochs before the heading is observed, which a
    filter reports with a large 1σ, hardly count), else the plain rotation average
    (chordal L2 mean, projected onto SO(3) by SVD).  The estimate is the rotation from
    the reference's frame to the *solution's attitude frame*, which a comparison cannot
    tell from the IMU's case: a solution integrated from gyros realises the gyro triad's
    sensing axes (the rotation part of its axis misalignment, a datasheet figure of about
    0.1°, which cannot be observed from the triad's own data), and the estimate also
    takes in any constant attitude error of the solution (e.g. an accelerometer
    misalignment the estimator does not model) — which is why it is reported, with
    :data:`BORESIGHT_FRAME` saying so.

Errors are solution minus reference, in the local NED frame of the reference:
``dn_m, de_m, dd_m``, ``dvn_mps, dve_mps, dvd_mps`` and the Euler-angle differences
``droll_rad, dpitch_rad, dyaw_rad`` wrapped to (−π, π] (a heading of 179° against −179°
is a 2° error).  Each has its combined 1σ (solution and reference, NaN when either is
unknown) in ``<name>_sigma`` columns (``dn_sigma_m`` …).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from mavpost.errors import ConfigError, DataError
from mavpost.geo.rotations import (
    C_from_euler,
    C_from_rotvec,
    angle_wrap,
    euler_from_C,
    euler_from_quat,
    quat_conj,
    quat_from_C,
    quat_from_rotvec,
    quat_mul,
    rotvec_from_quat,
)
from mavpost.geo.time import gps_from_utc
from mavpost.geo.wgs84 import meridian_radius, transverse_radius
from mavpost.log import NavSolution

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

POS_ERR = ("dn_m", "de_m", "dd_m")
VEL_ERR = ("dvn_mps", "dve_mps", "dvd_mps")
ATT_ERR = ("droll_rad", "dpitch_rad", "dyaw_rad")
EULER = ("roll_rad", "pitch_rad", "yaw_rad")
VEL = ("vn_mps", "ve_mps", "vd_mps")
POS_SIGMA = ("pn_sigma_m", "pe_sigma_m", "pd_sigma_m")
VEL_SIGMA = ("vn_sigma_mps", "ve_sigma_mps", "vd_sigma_mps")
ATT_SIGMA = ("roll_sigma_rad", "pitch_sigma_rad", "yaw_sigma_rad")


BORESIGHT_FRAME = ("the solution's attitude axes: for a MEMS IMU the sensing axes of its "
                   "gyros, not its case (their axis misalignment cannot be seen from the "
                   "data), and it takes in any constant attitude error of the solution")
"""What an estimated boresight is relative to (the comparison's notes and JSON say it)."""


def sigma_name(err_col: str) -> str:
    """The 1σ column of an error column: ``dn_m`` → ``dn_sigma_m``."""
    base, unit = err_col.split("_", 1)
    return f"{base}_sigma_{unit}"


@dataclass(frozen=True)
class AlignConfig:
    """How a solution is aligned to a reference (see the module docstring).

    Attributes:
        boresight: ``"estimate"``, ``"none"`` or (roll, pitch, yaw) of ``C_br`` in rad.
        time_offset: ``"none"``, ``"estimate"`` or the offset in s (solution late by it).
        ref_time_scale: ``"gps"`` or ``"utc"``: the scale of the reference's stamps.
        max_gap_s: reference samples further apart are not interpolated between.
        tolerance_s: an epoch this close to a reference sample takes it as it is.
        antenna_lever_arm_b_m: (3,) IMU-to-antenna lever arm, body frame, m, for
            solutions of the antenna (None: unknown — they are compared as they are,
            which a note says).
        ref_lever_arm_b_m: (3,) IMU-to-reference-point lever arm, or ``"antenna"``
            (the reference is an antenna track, e.g. RTK), body frame, m.
        max_time_offset_s: an estimated offset beyond this is refused (wrong flight?).
    """

    boresight: str | tuple[float, float, float] = "none"
    time_offset: str | float = "none"
    ref_time_scale: str = "gps"
    max_gap_s: float = 0.25
    tolerance_s: float = 1e-3
    antenna_lever_arm_b_m: tuple[float, float, float] | None = None
    ref_lever_arm_b_m: tuple[float, float, float] | str = (0.0, 0.0, 0.0)
    max_time_offset_s: float = 5.0

    def __post_init__(self) -> None:
        if isinstance(self.boresight, str) and self.boresight not in ("estimate", "none"):
            raise ConfigError(f"boresight {self.boresight!r}: use 'estimate', 'none' or "
                              "roll,pitch,yaw in degrees")
        if isinstance(self.time_offset, str) and self.time_offset not in ("estimate", "none"):
            raise ConfigError(f"time offset {self.time_offset!r}: use 'estimate', 'none' "
                              "or a number of seconds")
        if self.ref_time_scale not in ("gps", "utc"):
            raise ConfigError(f"reference time scale {self.ref_time_scale!r}: use gps or utc")
        if isinstance(self.ref_lever_arm_b_m, str) and self.ref_lever_arm_b_m != "antenna":
            raise ConfigError(f"reference lever arm {self.ref_lever_arm_b_m!r}: give x,y,z "
                              "in metres or 'antenna'")
        if not (self.max_gap_s > 0 and self.tolerance_s >= 0):
            raise ConfigError("the matching gap and tolerance must be positive")


@dataclass(frozen=True)
class Boresight:
    """The rotation ``C_br`` from the reference IMU frame r to the body frame b.

    Attributes:
        C_br: (3, 3).
        euler_rad: its (roll, pitch, yaw).
        source: ``"estimated"``, ``"given"``, ``"none"`` (identity) or ``"not estimated"``
            (asked for, but no attitude to estimate from; identity used).
        n: epochs the estimate used (0 unless estimated).
        spread_rad: RMS angle of the per-epoch rotations about the estimate (NaN unless
            estimated).
        weighting: ``"1σ"`` (each epoch weighted by the solution's and the reference's
            attitude 1σ), ``"unweighted"`` (no 1σ: rotation average) or ``""``.
        from_solution: the solution it was estimated against (``""`` unless estimated;
            several solutions compared together share one estimate, see
            :func:`mavpost.evaluate.compare.compare`).
    """

    C_br: FloatArray
    euler_rad: tuple[float, float, float]
    source: str
    n: int = 0
    spread_rad: float = float("nan")
    weighting: str = ""
    from_solution: str = ""


@dataclass(frozen=True)
class Aligned:
    """A solution aligned to a reference.

    Attributes:
        name: the solution's name.
        errors: one row per solution epoch: ``t_gps_s``, ``matched`` (compared: a reference
            value there and some quantity of the solution), the error columns and
            their ``_sigma`` columns (module docstring),
            and the reference's ``ref_speed_mps``, ``ref_course_rad`` at the epoch.
        has_attitude: the solution and the reference both carry attitude.
        point: the point compared (``"body (IMU)"``, ``"antenna"``, ...).
        boresight: the boresight used.
        time_offset_s: the time offset applied (0 when none).
        time_offset_source: ``"none"``, ``"given"`` or ``"estimated"``.
        time_offset_sigma_s: formal 1σ of an estimated offset (NaN otherwise; errors
            correlated in time make it optimistic).
        n_epochs: solution epochs; n_matched: compared (a reference value there and
            some quantity of the solution);
        n_no_position: solution epochs without a position.
        notes: what a reader of the numbers must know (in words).
    """

    name: str
    errors: pd.DataFrame
    has_attitude: bool
    point: str
    boresight: Boresight
    time_offset_s: float
    time_offset_source: str
    time_offset_sigma_s: float
    n_epochs: int
    n_matched: int
    n_no_position: int
    notes: tuple[str, ...] = field(default_factory=tuple)


# --- interpolation ------------------------------------------------------------------------


def bracket(t_ref: FloatArray, t: FloatArray, max_gap_s: float, tolerance_s: float = 0.0
            ) -> tuple[IntArray, FloatArray, BoolArray]:
    """Where each t falls among sorted reference times.

    Returns ``(i, w, ok)``: the index of the sample at or before t, the weight of sample
    i + 1, and whether t is between two samples at most ``max_gap_s`` apart or within
    ``tolerance_s`` of one (then the weight picks that sample).  Never ok with fewer
    than one sample.
    """
    n = len(t)
    if len(t_ref) == 0:
        return np.zeros(n, np.int64), np.zeros(n), np.zeros(n, bool)
    if len(t_ref) == 1:
        ok = np.abs(t - t_ref[0]) <= tolerance_s
        return np.zeros(n, np.int64), np.zeros(n), ok
    i = np.clip(np.searchsorted(t_ref, t, side="right") - 1, 0, len(t_ref) - 2)
    t0, t1 = t_ref[i], t_ref[i + 1]
    span = t1 - t0
    w = np.where(span > 0, (t - t0) / np.where(span > 0, span, 1.0), 0.0)
    inside = (t >= t0) & (t <= t1) & (span <= max_gap_s)
    near0 = np.abs(t - t0) <= tolerance_s
    near1 = np.abs(t - t1) <= tolerance_s
    w = np.where(inside, w, np.where(near1 & ~near0, 1.0, 0.0))
    ok = inside | near0 | near1
    return i, np.clip(w, 0.0, 1.0), ok


def slerp_euler(euler_rad: FloatArray, i: IntArray, w: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Attitude between samples i and i + 1 at weight w along the shortest rotation.

    ``euler_rad``: (N, 3) roll, pitch, yaw; returns the interpolated angles (rad).
    """
    e = np.nan_to_num(euler_rad)
    q = quat_from_C(C_from_euler(e[:, 0], e[:, 1], e[:, 2]))
    j = np.minimum(i + 1, len(q) - 1)
    dq = quat_mul(quat_conj(q[i]), q[j])  # body-side rotation from sample i to i+1
    return euler_from_quat(quat_mul(q[i], quat_from_rotvec(rotvec_from_quat(dq) * w[:, None])))


def _lerp(a: FloatArray, i: IntArray, w: FloatArray, ok: BoolArray) -> FloatArray:
    j = np.minimum(i + 1, len(a) - 1)
    return np.where(ok, a[i] * (1 - w) + a[j] * w, np.nan)


def _col(df: pd.DataFrame, name: str) -> FloatArray:
    if name in df.columns:
        return df[name].to_numpy(dtype=np.float64)
    return np.full(len(df), np.nan)


def _cols(df: pd.DataFrame, names: Sequence[str]) -> FloatArray:
    return np.column_stack([_col(df, c) for c in names]) if len(df) else np.zeros((0, 3))


def has_attitude(sol: NavSolution) -> bool:
    """True when the solution carries attitude (some finite Euler angles)."""
    return bool(np.isfinite(_cols(sol.table, EULER)).all(axis=1).any())


# --- boresight ----------------------------------------------------------------------------


def rotation_mean(C: FloatArray) -> FloatArray:
    """Chordal L2 mean of rotations (N, 3, 3): the SO(3) matrix nearest their sum."""
    U, _, Vt = np.linalg.svd(C.sum(axis=0))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    return np.asarray(U @ D @ Vt, dtype=np.float64)


def euler_cov_body(euler_rad: FloatArray, sigma_rad: FloatArray) -> FloatArray:
    """(N, 3, 3) covariance of the body-frame attitude error of (N, 3) roll, pitch, yaw
    with independent 1σ ``sigma_rad`` (N, 3).

    A 3-2-1 Euler error δe turns the attitude by ``δψ_n = J δe`` in NED, with
    ``J = [C_z(ψ) C_y(θ) x̂, C_z(ψ) ŷ, ẑ]``; in the body frame ``ε_b = C_bn δψ_n``.
    """
    r, p, y = euler_rad[:, 0], euler_rad[:, 1], euler_rad[:, 2]
    cy, sy, cp, sp = np.cos(y), np.sin(y), np.cos(p), np.sin(p)
    zero, one = np.zeros_like(y), np.ones_like(y)
    J = np.stack([np.stack([cy * cp, sy * cp, -sp], axis=1),
                  np.stack([-sy, cy, zero], axis=1),
                  np.stack([zero, zero, one], axis=1)], axis=2)  # columns: roll, pitch, yaw
    Jb = np.einsum("nji,njk->nik", _C(np.column_stack([r, p, y])), J)  # C_bn J
    return np.asarray(np.einsum("nij,nj,nkj->nik", Jb, sigma_rad ** 2, Jb), dtype=np.float64)


def _rotvec(C: FloatArray) -> FloatArray:
    return np.asarray(rotvec_from_quat(quat_from_C(C)), dtype=np.float64)


def estimate_boresight(C_nb: FloatArray, C_nr: FloatArray,
                       cov_b: FloatArray | None = None) -> Boresight:
    """The constant ``C_br`` with ``C_nr ≈ C_nb C_br`` from (N, 3, 3) pairs.

    Each pair gives ``R = C_nbᵀ C_nr = exp([ε×]) C_br`` with ε the body-frame attitude
    error of the pair.  Without ``cov_b``: the rotation average (chordal L2 mean) of the
    R.  With ``cov_b`` (N, 3, 3), the covariance of ε (the solution's and the
    reference's 1σ, :func:`euler_cov_body`): the weighted least-squares rotation,
    ``min Σ εᵀ cov⁻¹ ε`` by Gauss-Newton from the mean — epochs where the solution says
    its attitude is poor (levelling, heading not yet observed) weigh little.  Then once
    more without the pairs more than five RMS spreads from the first estimate (outliers
    such as a diverged epoch).  Raises DataError when no pair is given.
    """
    if len(C_nb) == 0:
        raise DataError("no epoch with both attitudes to estimate the boresight from")
    R = np.einsum("nji,njk->nik", C_nb, C_nr)
    W = None if cov_b is None else np.linalg.inv(cov_b)
    keep = np.ones(len(R), bool)
    for _ in range(2):
        C = rotation_mean(R[keep])
        if W is not None:
            info = W[keep].sum(axis=0)
            for _ in range(8):
                eps = _rotvec(np.einsum("nij,kj->nik", R[keep], C))  # R Cᵀ = exp([ε×])
                d = np.linalg.solve(info, np.einsum("nij,nj->i", W[keep], eps))
                C = np.asarray(C_from_rotvec(d), dtype=np.float64) @ C
                if float(np.linalg.norm(d)) < 1e-12:
                    break
        ang = np.linalg.norm(_rotvec(np.einsum("nij,kj->nik", R, C)), axis=1)
        rms = float(np.sqrt(np.mean(ang[keep] ** 2)))
        keep = ang <= max(5.0 * rms, 1e-9)
    r, p, y = euler_from_C(C)
    return Boresight(C, (float(r), float(p), float(y)), "estimated", int(keep.sum()), rms,
                     "unweighted" if W is None else "1σ")


def given_boresight(euler_rad: Sequence[float] | None, source: str = "given") -> Boresight:
    """A boresight from roll, pitch, yaw (rad), or the identity for None."""
    e = tuple(float(x) for x in (euler_rad if euler_rad is not None else (0.0, 0.0, 0.0)))
    return Boresight(np.asarray(C_from_euler(*e), dtype=np.float64), (e[0], e[1], e[2]),
                     source)


# --- space: lever arms --------------------------------------------------------------------


def _move_point(lat: FloatArray, lon: FloatArray, h: FloatArray, v_n: FloatArray,
                d_n: FloatArray, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray,
                                                         FloatArray]:
    """Positions and velocities carried by the NED offsets d_n (N, 3) (velocity by
    their time derivative)."""
    ok: BoolArray = np.asarray(np.isfinite(d_n).all(axis=1))
    d = np.where(ok[:, None], d_n, 0.0)
    dd = np.gradient(d, t, axis=0) if len(t) > 2 else np.zeros_like(d)
    lat2 = lat + d[:, 0] / (meridian_radius(lat) + h)
    lon2 = lon + d[:, 1] / ((transverse_radius(lat) + h) * np.cos(lat))
    bad = np.where(ok, 0.0, np.nan)
    return lat2 + bad, lon2 + bad, h - d[:, 2] + bad, v_n + dd + bad[:, None]


def _shift_table(r: pd.DataFrame, t_ref: FloatArray, bs: Boresight, d_b: FloatArray
                 ) -> pd.DataFrame:
    """The reference table carried by the body-frame offset d_b with its own attitude
    (boresight removed): ``r += C_nb d_b``, ``v += d(C_nb d_b)/dt``."""
    e = _cols(r, EULER)
    att_ok: BoolArray = np.asarray(np.isfinite(e).all(axis=1))
    C_nb = _C(np.nan_to_num(e)) @ bs.C_br.T
    d_n = np.where(att_ok[:, None], C_nb @ d_b, np.nan)
    lat, lon, h, v = _move_point(_col(r, "lat_rad"), _col(r, "lon_rad"), _col(r, "h_m"),
                                 _cols(r, VEL), d_n, t_ref)
    out = r.copy()
    out["lat_rad"], out["lon_rad"], out["h_m"] = lat, lon, h
    for k, c in enumerate(VEL):
        out[c] = v[:, k]
    return out


# --- the alignment ------------------------------------------------------------------------


def _sol_lever(sol: NavSolution, cfg: AlignConfig) -> tuple[FloatArray | None, str]:
    if sol.config.get("point") == "antenna":
        if cfg.antenna_lever_arm_b_m is None:
            return None, "antenna"
        return np.asarray(cfg.antenna_lever_arm_b_m, np.float64), "antenna"
    return np.zeros(3), "body (IMU)"


@dataclass(frozen=True)
class _Ref:
    """The reference interpolated to the solution epochs."""

    ok: BoolArray
    lat: FloatArray
    lon: FloatArray
    h: FloatArray
    v_n: FloatArray
    euler: FloatArray  # (N, 3) reference-IMU attitude C_nr, NaN where none
    pos_sd: FloatArray
    vel_sd: FloatArray
    att_sd: FloatArray


def _interp_ref(r: pd.DataFrame, t_ref: FloatArray, t: FloatArray, cfg: AlignConfig) -> _Ref:
    i, w, ok = bracket(t_ref, t, cfg.max_gap_s, cfg.tolerance_s)
    if len(t_ref) == 0:
        i = np.zeros(len(t), np.int64)
        r = pd.DataFrame({c: [np.nan] for c in r.columns})
    e_r = _cols(r, EULER)
    j = np.minimum(i + 1, len(r) - 1)
    att_ok = ok & np.isfinite(e_r[i]).all(axis=1) & np.isfinite(e_r[j]).all(axis=1)
    eul = np.full((len(t), 3), np.nan)
    if att_ok.any():
        ro, pi, ya = slerp_euler(e_r, i[att_ok], w[att_ok])
        eul[att_ok] = np.column_stack([ro, pi, ya])

    def lerp3(names: Sequence[str]) -> FloatArray:
        return np.column_stack([_lerp(_col(r, c), i, w, ok) for c in names])

    return _Ref(ok, _lerp(_col(r, "lat_rad"), i, w, ok), _lerp(_col(r, "lon_rad"), i, w, ok),
                _lerp(_col(r, "h_m"), i, w, ok), lerp3(VEL), eul, lerp3(POS_SIGMA),
                lerp3(VEL_SIGMA), lerp3(ATT_SIGMA))


def _C(euler: FloatArray) -> FloatArray:
    return np.asarray(C_from_euler(euler[:, 0], euler[:, 1], euler[:, 2]), dtype=np.float64)


def _raw_errors(s: pd.DataFrame, rf: _Ref, C_nb_ref: FloatArray | None
                ) -> dict[str, FloatArray]:
    out: dict[str, FloatArray] = {}
    lat_r, h_r = rf.lat, rf.h
    out["dn_m"] = (_col(s, "lat_rad") - lat_r) * (meridian_radius(lat_r) + h_r)
    out["de_m"] = (angle_wrap(_col(s, "lon_rad") - rf.lon)
                   * (transverse_radius(lat_r) + h_r) * np.cos(lat_r))
    out["dd_m"] = -(_col(s, "h_m") - h_r)
    for k, (c, e) in enumerate(zip(VEL, VEL_ERR, strict=True)):
        out[e] = _col(s, c) - rf.v_n[:, k]
    e_s = _cols(s, EULER)
    if C_nb_ref is not None:
        ro, pi, ya = euler_from_C(C_nb_ref)
        e_ref = np.column_stack([ro, pi, ya])
    else:
        e_ref = np.full((len(s), 3), np.nan)
    bad = ~np.isfinite(rf.euler).all(axis=1)
    for k, e in enumerate(ATT_ERR):
        out[e] = np.where(bad, np.nan, angle_wrap(e_s[:, k] - e_ref[:, k]))
    return out


def _offset_step(e: FloatArray, x: FloatArray) -> tuple[float, float, int]:
    """Least-squares dt of e ≈ b − x dt (constant b per axis) with its formal 1σ and the
    number of epochs; NaN when x hardly varies (dt not observable from it)."""
    ok = np.isfinite(e).all(axis=1) & np.isfinite(x).all(axis=1)
    n = int(ok.sum())
    if n < 10:
        return float("nan"), float("nan"), n
    ec = e[ok] - e[ok].mean(axis=0)
    xc = x[ok] - x[ok].mean(axis=0)
    den = float(np.sum(xc * xc))
    if den < 1e-6 * n:
        return float("nan"), float("nan"), n
    step = -float(np.sum(xc * ec)) / den
    res = ec + xc * step
    dof = max(3 * n - 3 - 1, 1)
    return step, float(np.sqrt(np.sum(res * res) / dof / den)), n


def _estimate_offset(s: pd.DataFrame, r: pd.DataFrame, t_ref: FloatArray, t: FloatArray,
                     cfg: AlignConfig, transport: Any) -> tuple[float, float]:
    """Constant offset dt (module docstring) and its formal 1σ: least squares on the
    position errors (e ≈ b − v dt) and on the velocity errors (e ≈ b − a dt, a from the
    reference's velocities), combined by their inverse variances, iterated."""
    dt, sd = 0.0, float("nan")
    for _ in range(5):
        rf = transport(_interp_ref(r, t_ref, t - dt, cfg))
        err = _raw_errors(s, rf, None)
        e_p = np.column_stack([err[c] for c in POS_ERR])
        e_v = np.column_stack([err[c] for c in VEL_ERR])
        fin = np.isfinite(rf.v_n).all(axis=1)
        a = np.full_like(rf.v_n, np.nan)
        if fin.sum() > 2:
            a[fin] = np.gradient(rf.v_n[fin], t[fin], axis=0)
        parts = [p for p in (_offset_step(e_p, rf.v_n), _offset_step(e_v, a))
                 if np.isfinite(p[0]) and p[1] > 0]
        if not parts:
            raise DataError("a time offset is not observable here (too few compared epochs, "
                            "or the reference hardly moves); give it (seconds) or use none")
        w = np.array([1.0 / p[1] ** 2 for p in parts])
        step = float(np.sum(w * np.array([p[0] for p in parts])) / w.sum())
        sd = float(1.0 / np.sqrt(w.sum()))
        dt += step
        if abs(dt) > cfg.max_time_offset_s:
            raise DataError(f"the estimated time offset {dt:.3f} s is beyond "
                            f"±{cfg.max_time_offset_s:g} s: is the reference of this "
                            "flight? Give the offset or use none")
        if abs(step) < 1e-6:
            break
    return dt, sd


def align(sol: NavSolution, ref: NavSolution, config: AlignConfig | None = None) -> Aligned:
    """Align ``sol`` to ``ref`` and compute solution-minus-reference errors.

    Args:
        sol: the solution to judge.
        ref: the reference (its attitude that of its own IMU frame r, see the module
            docstring; NaN attitude for a reference without).
        config: :class:`AlignConfig`.
    Returns:
        :class:`Aligned`.
    Raises:
        DataError: the two do not overlap in time, or an estimate is not possible.
    """
    cfg = config or AlignConfig()
    notes: list[str] = []
    r = ref.table.sort_values("t_gps_s", kind="stable").reset_index(drop=True)
    t_ref = r["t_gps_s"].to_numpy(dtype=np.float64)
    if cfg.ref_time_scale == "utc":
        t_ref = np.asarray(gps_from_utc(t_ref), dtype=np.float64)
    s = sol.table
    t = s["t_gps_s"].to_numpy(dtype=np.float64)
    ref_att = has_attitude(ref)
    sol_att = has_attitude(sol)
    l_sol, point = _sol_lever(sol, cfg)
    ref_is_antenna = isinstance(cfg.ref_lever_arm_b_m, str) or ref.config.get("point") == \
        "antenna"
    if l_sol is None and not ref_is_antenna:
        notes.append("the solution is the antenna's and no lever arm was given: positions "
                     "are compared as they are, off by the lever arm")
    if ref_is_antenna:
        l_ref = (np.asarray(cfg.antenna_lever_arm_b_m, np.float64)
                 if cfg.antenna_lever_arm_b_m is not None else None)
    else:
        l_ref = np.asarray(cfg.ref_lever_arm_b_m, np.float64)
    if ref_is_antenna and point == "antenna":
        d_b: FloatArray | None = np.zeros(3)  # antenna against antenna
    elif l_sol is None or l_ref is None:
        d_b = None
        if l_ref is None and l_sol is not None:
            notes.append("the reference is an antenna track and no lever arm was given: "
                         "positions are compared as they are")
    else:
        d_b = l_sol - l_ref

    # attitude of the body from the reference (boresight applied later) or the solution
    e_sol = _cols(s, EULER)
    sd_sol = _cols(s, ATT_SIGMA)
    if not bracket(t_ref, t, cfg.max_gap_s, cfg.tolerance_s)[2].any():
        span = (f"{t.min():.3f} .. {t.max():.3f}" if len(t) else "empty")
        rspan = (f"{t_ref.min():.3f} .. {t_ref.max():.3f}" if len(t_ref) else "empty")
        raise DataError(f"solution {sol.name!r} ({span} s GPS) and reference {ref.name!r} "
                        f"({rspan} s GPS) do not overlap: give the reference of the same "
                        "flight (or its time scale / offset)")

    def boresight_now(rf: _Ref) -> Boresight:
        if isinstance(cfg.boresight, tuple):
            return given_boresight(cfg.boresight)
        if cfg.boresight == "none":
            return given_boresight(None, "none")
        both = np.isfinite(rf.euler).all(axis=1) & np.isfinite(e_sol).all(axis=1)
        if not both.any():  # the notes below say which of the two lacks attitude
            return given_boresight(None, "not estimated")
        with_sd = both & (np.isfinite(sd_sol) & (sd_sol > 0)).all(axis=1)
        if not with_sd.any():
            return estimate_boresight(_C(e_sol[both]), _C(rf.euler[both]))
        # weighted by the 1σ of both (the reference's taken about the solution's angles)
        cov = (euler_cov_body(e_sol[with_sd], sd_sol[with_sd])
               + euler_cov_body(e_sol[with_sd], np.nan_to_num(rf.att_sd[with_sd])))
        return estimate_boresight(_C(e_sol[with_sd]), _C(rf.euler[with_sd]), cov)

    def sol_transport(rf: _Ref) -> _Ref:
        """A reference without attitude carried with the solution's attitude."""
        if ref_att or d_b is None or not np.any(d_b):
            return rf
        att_ok: BoolArray = np.asarray(np.isfinite(e_sol).all(axis=1))
        d_n = np.where(att_ok[:, None], _C(e_sol) @ d_b, np.nan)
        lat, lon, h, v = _move_point(rf.lat, rf.lon, rf.h, rf.v_n, d_n, t)
        return _Ref(rf.ok, lat, lon, h, v, rf.euler, rf.pos_sd, rf.vel_sd, rf.att_sd)

    rf0 = _interp_ref(r, t_ref, t, cfg)
    bs = boresight_now(rf0)
    if ref_att and d_b is not None and np.any(d_b):
        # carried at the reference's own rate, where its attitude rate is resolved
        r = _shift_table(r, t_ref, bs, d_b)
    dt_sd = float("nan")
    if isinstance(cfg.time_offset, str):
        if cfg.time_offset == "estimate":
            dt, dt_sd = _estimate_offset(s, r, t_ref, t, cfg, sol_transport)
            src = "estimated"
        else:
            dt, src = 0.0, "none"
    else:
        dt, src = float(cfg.time_offset), "given"
    rf0 = _interp_ref(r, t_ref, t - dt, cfg)
    if dt != 0.0 and cfg.boresight == "estimate":
        bs = boresight_now(rf0)
    rf = sol_transport(rf0)
    C_nb_ref = (_C(rf.euler) @ bs.C_br.T) if np.isfinite(rf.euler).any() else None
    err = _raw_errors(s, rf, C_nb_ref)
    if bs.source == "estimated":
        how = ("each epoch weighted by the attitude 1σ" if bs.weighting == "1σ"
               else "the solution has no attitude 1σ: every epoch weighs the same")
        notes.append(f"boresight estimated ({how}); it is relative to {BORESIGHT_FRAME}")
    if not (ref_att and sol_att):
        who = "reference" if not ref_att else "solution"
        extra = " (no boresight estimated)" if cfg.boresight == "estimate" else ""
        notes.append(f"the {who} has no attitude: position and velocity only{extra}")

    any_err = np.isfinite(np.column_stack(list(err.values()))).any(axis=1)
    out: dict[str, Any] = {"t_gps_s": t, "matched": rf.ok & any_err}
    out.update(err)
    sd_sets = ((POS_ERR, POS_SIGMA, rf.pos_sd), (VEL_ERR, VEL_SIGMA, rf.vel_sd),
               (ATT_ERR, ATT_SIGMA, rf.att_sd))
    for errs, sigs, ref_sd in sd_sets:
        for k, (e, sg) in enumerate(zip(errs, sigs, strict=True)):
            out[sigma_name(e)] = np.sqrt(_col(s, sg) ** 2 + ref_sd[:, k] ** 2)
    out["ref_speed_mps"] = np.linalg.norm(rf.v_n, axis=1)
    out["ref_course_rad"] = np.arctan2(rf.v_n[:, 1], rf.v_n[:, 0])
    n_no_pos = int((~np.isfinite(_cols(s, ("lat_rad", "lon_rad", "h_m"))).all(axis=1)).sum())
    shown_point = point if d_b is not None or point != "antenna" else "antenna (no lever arm)"
    if bs.source == "estimated" and not bs.from_solution:
        bs = replace(bs, from_solution=sol.name)
    return Aligned(name=sol.name, errors=pd.DataFrame(out), has_attitude=ref_att and sol_att,
                   point=shown_point, boresight=bs, time_offset_s=dt, time_offset_source=src,
                   time_offset_sigma_s=dt_sd,
                   n_epochs=len(t), n_matched=int((rf.ok & any_err).sum()), n_no_position=n_no_pos,
                   notes=tuple(dict.fromkeys(notes)))
