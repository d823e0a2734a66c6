"""Alignment to a reference, proven on constructed flights with known answers:
heading across ±180°, a time offset, a boresight, lever arms, time scales."""

from __future__ import annotations

import numpy as np
import pytest

from mavpost.errors import ConfigError, DataError
from mavpost.evaluate.align import AlignConfig, align, estimate_boresight, euler_cov_body
from mavpost.geo.rotations import C_from_euler, C_from_rotvec, euler_from_C, rotvec_from_C
from mavpost.geo.time import utc_from_gps
from mavpost.geo.wgs84 import meridian_radius, transverse_radius
from mavpost.log import NavSolution
from tests.unit.evaluate.flights import H0, LAT0, T0, circle


def test_heading_error_across_180_degrees_is_small() -> None:
    t = T0 + np.arange(0.0, 20.0, 0.1)
    ref = circle(t, omega=0.0, name="ref")
    sol = circle(t, omega=0.0)
    ref.table["yaw_rad"] = np.radians(179.5)
    sol.table["yaw_rad"] = np.radians(-179.5)
    al = align(sol, ref)
    # -179.5° is 1° past 179.5°: +1°, not -359°
    np.testing.assert_allclose(np.degrees(al.errors["dyaw_rad"]), 1.0, atol=1e-9)
    # and the other way round
    al2 = align(ref, sol)
    np.testing.assert_allclose(np.degrees(al2.errors["dyaw_rad"]), -1.0, atol=1e-9)


def test_attitude_is_interpolated_on_so3_across_the_wrap() -> None:
    """Reference samples at yaw 179° and -179°: midway is ±180°, not 0°."""
    t_ref = T0 + np.array([0.0, 1.0])
    ref = circle(t_ref, omega=0.0, name="ref")
    ref.table["yaw_rad"] = np.radians([179.0, -179.0])
    ref.table["roll_rad"] = 0.0
    ref.table["pitch_rad"] = 0.0
    sol = circle(T0 + np.array([0.5]), omega=0.0)
    sol.table["yaw_rad"] = np.pi
    sol.table["roll_rad"] = 0.0
    sol.table["pitch_rad"] = 0.0
    al = align(sol, ref, AlignConfig(max_gap_s=2.0))
    assert abs(float(al.errors["dyaw_rad"].iloc[0])) < 1e-9


def test_time_offset_is_estimated_and_removed() -> None:
    t_ref = T0 + np.arange(0.0, 120.0, 0.02)
    ref = circle(t_ref, name="ref")
    t = T0 + np.arange(5.0, 110.0, 0.25)
    sol = circle(t, dt=0.137)  # the solution's stamps are 137 ms late
    plain = align(sol, ref)
    # 137 ms at 20 m/s: metres of along-track error without the offset
    assert np.nanmax(np.hypot(plain.errors["dn_m"], plain.errors["de_m"])) > 2.0
    al = align(sol, ref, AlignConfig(time_offset="estimate"))
    assert al.time_offset_source == "estimated"
    assert al.time_offset_s == pytest.approx(0.137, abs=1e-4)
    # circle interpolation between 50 Hz samples: sub-millimetre
    assert np.nanmax(np.abs(al.errors[["dn_m", "de_m", "dd_m"]].to_numpy())) < 5e-3
    given = align(sol, ref, AlignConfig(time_offset=0.137))
    assert given.time_offset_source == "given"
    assert np.nanmax(np.abs(given.errors["dyaw_rad"])) < 1e-4


def test_a_static_reference_refuses_a_time_offset() -> None:
    t = T0 + np.arange(0.0, 30.0, 0.1)
    with pytest.raises(DataError, match="not observable"):
        align(circle(t, omega=0.0, radius=0.0), circle(t, omega=0.0, radius=0.0, name="ref"),
              AlignConfig(time_offset="estimate"))


def test_boresight_is_estimated_given_or_assumed_zero() -> None:
    rng = np.random.default_rng(3)
    t = T0 + np.arange(0.0, 60.0, 0.1)
    b = np.radians([0.1, -0.1, 0.3])
    C_br = C_from_euler(*b)
    ref = circle(t, name="ref", C_br=C_br)  # reference reports C_nr = C_nb C_br
    # 0.02°/0.05° white noise on the reference attitude
    e = ref.table[["roll_rad", "pitch_rad", "yaw_rad"]].to_numpy()
    C = C_from_rotvec(rng.normal(0, np.radians([0.02, 0.02, 0.05]), (len(t), 3))) @ \
        C_from_euler(e[:, 0], e[:, 1], e[:, 2])
    r, p, y = euler_from_C(C)
    ref.table["roll_rad"], ref.table["pitch_rad"], ref.table["yaw_rad"] = r, p, y
    sol = circle(t)
    est = align(sol, ref, AlignConfig(boresight="estimate"))
    assert est.boresight.source == "estimated"
    # the noise averages down to ~0.05°/√600 ≈ 0.002°
    np.testing.assert_allclose(np.degrees(est.boresight.euler_rad), np.degrees(b), atol=0.01)
    assert np.nanmax(np.abs(np.degrees(est.errors["dyaw_rad"]))) < 0.3
    assert abs(np.nanmean(np.degrees(est.errors["dyaw_rad"]))) < 0.01
    none = align(sol, ref, AlignConfig(boresight="none"))
    # without it the boresight shows, as the Euler angles of C_nb C_br see it in a bank
    C_nb = C_from_euler(0.4, 0.05, 0.0)
    expect = np.degrees(np.subtract(euler_from_C(C_nb), euler_from_C(C_nb @ C_br)))
    mean = [np.nanmean(np.degrees(none.errors[c])) for c in ("droll_rad", "dpitch_rad",
                                                              "dyaw_rad")]
    np.testing.assert_allclose(mean, expect, atol=0.01)
    given = align(sol, ref, AlignConfig(boresight=tuple(b)))  # type: ignore[arg-type]
    assert abs(np.nanmean(np.degrees(given.errors["dyaw_rad"]))) < 0.01


def test_boresight_estimate_ignores_outliers() -> None:
    rng = np.random.default_rng(5)
    n = 400
    C_nb = C_from_euler(rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-3, 3, n))
    C_br = C_from_euler(*np.radians([0.2, 0.1, -0.4]))
    C_nr = C_nb @ C_br
    C_nr[:10] = C_from_euler(0.3, 0.0, 0.0) @ C_nr[:10]  # 10 diverged epochs, 17° off
    b = estimate_boresight(C_nb, C_nr)
    np.testing.assert_allclose(np.degrees(b.euler_rad), [0.2, 0.1, -0.4], atol=1e-9)
    assert b.n == n - 10


def test_lever_arms_carry_the_reference_to_the_compared_point() -> None:
    """A GNSS (antenna) solution against a body-point reference, and a body solution
    against an antenna track."""
    t = T0 + np.arange(0.0, 60.0, 0.02)
    l_b = (0.5, 0.2, -0.3)
    body = circle(t, name="ref")
    # the antenna's track: r + C_nb l, v + C_nb (ω × l)
    ant = circle(t, name="gnss", point="antenna")
    e = body.table[["roll_rad", "pitch_rad", "yaw_rad"]].to_numpy()
    C = C_from_euler(e[:, 0], e[:, 1], e[:, 2])
    d_n = C @ np.asarray(l_b)
    ant.table["lat_rad"] += d_n[:, 0] / (meridian_radius(LAT0) + H0)
    ant.table["lon_rad"] += d_n[:, 1] / ((transverse_radius(LAT0) + H0) * np.cos(LAT0))
    ant.table["h_m"] -= d_n[:, 2]
    v_add = np.gradient(d_n, t, axis=0)
    for k, c in enumerate(("vn_mps", "ve_mps", "vd_mps")):
        ant.table[c] += v_add[:, k]
    ant.table[["roll_rad", "pitch_rad", "yaw_rad"]] = np.nan
    sub = NavSolution(ant.table.iloc[100:-100:10].reset_index(drop=True), "gnss",
                      {"point": "antenna"})
    al = align(sub, body, AlignConfig(antenna_lever_arm_b_m=l_b))
    assert al.point == "antenna"
    assert np.nanmax(np.abs(al.errors[["dn_m", "de_m", "dd_m"]].to_numpy())) < 1e-3
    assert np.nanmax(np.abs(al.errors[["dvn_mps", "dve_mps", "dvd_mps"]].to_numpy())) < 2e-3
    assert not al.has_attitude
    assert any("position and velocity only" in n for n in al.notes)
    without = align(sub, body)
    assert any("no lever arm" in n for n in without.notes)
    assert np.nanmax(np.abs(without.errors["dn_m"])) > 0.3
    # a body solution against the antenna track (RTK-like, no attitude): carried with the
    # solution's own attitude
    body_sol = NavSolution(body.table.iloc[100:-100:10].reset_index(drop=True), "ins", {})
    al2 = align(body_sol, ant, AlignConfig(antenna_lever_arm_b_m=l_b,
                                           ref_lever_arm_b_m="antenna"))
    assert np.nanmax(np.abs(al2.errors[["dn_m", "de_m", "dd_m"]].to_numpy())) < 1e-3
    # velocity from the derivative at the solution's 5 Hz: ω²|l|Δt²/6-level, < 1 mm/s
    assert np.nanmax(np.abs(al2.errors[["dvn_mps", "dve_mps"]].to_numpy())) < 1e-3


def test_utc_reference_stamps_are_moved_to_gps() -> None:
    t = T0 + np.arange(0.0, 60.0, 0.1)
    ref = circle(t, name="ref")
    ref_utc = NavSolution(ref.table.assign(t_gps_s=utc_from_gps(t)), "ref", {})
    sol = circle(t[10:-300])
    assert np.nanmax(np.abs(align(sol, ref_utc).errors["dn_m"])) > 10  # 18 s late
    al = align(sol, ref_utc, AlignConfig(ref_time_scale="utc"))
    assert np.nanmax(np.abs(al.errors["dn_m"])) < 1e-6


def test_matching_tolerance_and_gaps() -> None:
    t_ref = T0 + np.array([0.0, 0.02, 0.04, 1.0, 1.02])
    ref = circle(t_ref, name="ref", omega=0.0)
    sol = circle(T0 + np.array([0.01, 0.5, 1.0004, 1.0203, 5.0]), omega=0.0)
    al = align(sol, ref)
    assert al.errors["matched"].tolist() == [True, False, True, True, False]
    assert al.n_matched == 3
    with pytest.raises(DataError, match="do not overlap"):
        align(circle(T0 + 100 + np.arange(3.0)), ref)
    with pytest.raises(ConfigError):
        AlignConfig(boresight="guess")
    with pytest.raises(ConfigError):
        AlignConfig(time_offset="later")


def test_body_frame_attitude_covariance_matches_finite_differences() -> None:
    """euler_cov_body: the body-frame rotation ε (C(e + δe) = C(e) exp([ε×])) of a
    3-2-1 Euler error δe, against finite differences, per axis and at a steep attitude."""
    e = np.array([[0.9, -0.6, 2.5], [-0.2, 1.2, -3.0]])
    h = 1e-6
    for k in range(3):
        sd = np.zeros((2, 3))
        sd[:, k] = 1.0
        cov = euler_cov_body(e, sd)  # = j jᵀ for the column j of axis k
        de = np.zeros(3)
        de[k] = h
        C0 = C_from_euler(e[:, 0], e[:, 1], e[:, 2])
        C1 = C_from_euler(e[:, 0] + de[0], e[:, 1] + de[1], e[:, 2] + de[2])
        j = rotvec_from_C(np.einsum("nji,njk->nik", C0, C1)) / h
        np.testing.assert_allclose(cov, np.einsum("ni,nj->nij", j, j), atol=1e-8)


def test_weighted_boresight_discounts_epochs_the_solution_says_are_poor() -> None:
    """A filter-like solution: 60 s of levelling with a 1.5° tilt error that it reports
    with a 1° 1σ, then 540 s with zero-mean 0.15° errors reported as 0.15°.  The 1σ
    weighting recovers the boresight to well under 0.05°; the plain rotation average is
    pulled by the levelling error (~0.15°)."""
    rng = np.random.default_rng(11)
    t = T0 + np.arange(0.0, 600.0, 0.1)
    b = np.radians([0.1, -0.1, 0.3])
    ref = circle(t, name="ref", C_br=C_from_euler(*b))
    sol = circle(t)
    e = sol.table[["roll_rad", "pitch_rad", "yaw_rad"]].to_numpy()
    lev = (t - T0) < 60.0
    err = rng.normal(0.0, np.radians(0.15), (len(t), 3))
    err[lev] = np.radians([1.5, -1.5, 0.0]) + rng.normal(0.0, np.radians(0.05), (lev.sum(), 3))
    e = e + err
    sd = np.where(lev[:, None], np.radians(1.0), np.radians(0.15)) * np.ones((1, 3))
    sol.table[["roll_rad", "pitch_rad", "yaw_rad"]] = e
    sol.table[["roll_sigma_rad", "pitch_sigma_rad", "yaw_sigma_rad"]] = sd
    w = align(sol, ref, AlignConfig(boresight="estimate")).boresight
    assert w.weighting == "1σ"
    assert np.max(np.abs(np.degrees(np.subtract(w.euler_rad, b)))) < 0.01
    plain = NavSolution(sol.table.drop(columns=["roll_sigma_rad", "pitch_sigma_rad",
                                                "yaw_sigma_rad"]), "sol", {})
    u = align(plain, ref, AlignConfig(boresight="estimate")).boresight
    assert u.weighting == "unweighted"
    assert np.max(np.abs(np.degrees(np.subtract(u.euler_rad, b)))) > 0.1
