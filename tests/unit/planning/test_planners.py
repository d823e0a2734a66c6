"""Planners on constructed worlds: the U-shaped trap, limits, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from mavpost.planning.apf import PotentialField
from mavpost.planning.base import STUCK, SUCCESS, Problem, VehicleLimits, polyline_turns
from mavpost.planning.kino import KinoRRT, propagate
from mavpost.planning.rrt import RRT, LinearScanRRT, RRTConnect, Tree
from mavpost.planning.tracking import MovingObstacles
from mavpost.planning.world import Checker, path_clearance, u_trap

R_SAFE = 1.0


def _problem(dim: int) -> tuple[Problem, object]:
    world, start, goal, lo, hi = u_trap(dim)
    ck = Checker(world, R_SAFE, lo, hi)
    return Problem(ck, start, goal, goal_tol_m=1.5, heading_rad=0.0, speed_mps=5.0), world


def _valid_dense(world: object, path: np.ndarray) -> float:
    # checked every 0.5 m; edges were checked at r_safe/2, so between two check points the
    # clearance can dip by at most a quarter of the safety radius (distance is 1-Lipschitz)
    return float(path_clearance(world, path, 0.5)[1].min())  # type: ignore[arg-type]


@pytest.mark.parametrize("dim", [2, 3])
def test_potential_field_reports_the_trap(dim: int) -> None:
    prob, _ = _problem(dim)
    res = PotentialField(step_m=1.0, rho0_m=5.0, max_escapes=0).plan(prob, np.random.default_rng(0))
    assert res.status == STUCK and res.trapped and len(res.path) == 0
    # the descent went into the cup: it stopped short of the bottom wall, inside the arms
    end = np.asarray(res.extra["end"])
    assert 10.0 < end[0] < 30.0 and abs(end[1]) < 12.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_potential_field_escape_is_never_a_false_success(seed: int) -> None:
    prob, world = _problem(2)
    res = PotentialField(step_m=1.0, rho0_m=5.0).plan(prob, np.random.default_rng(seed))
    assert res.trapped
    assert res.status in (SUCCESS, STUCK)
    if res.success:
        np.testing.assert_allclose(res.path[-1], prob.goal)
        assert _valid_dense(world, res.path) >= 0.75 * R_SAFE


@pytest.mark.parametrize(("dim", "planner"), [
    (2, RRT(goal_bias=0.05, name="rrt-goal")), (3, RRT(goal_bias=0.05, name="rrt-goal")),
    (2, RRTConnect()), (3, RRTConnect()), (2, RRT(goal_bias=0.0))])
def test_rrt_family_solves_the_trap(dim: int, planner: object) -> None:
    for seed in range(2):
        prob, world = _problem(dim)
        res = planner.plan(prob, np.random.default_rng(seed))  # type: ignore[attr-defined]
        assert res.success, res.status
        np.testing.assert_allclose(res.path[0], prob.start)
        np.testing.assert_allclose(res.path[-1], prob.goal)
        assert _valid_dense(world, res.path) >= 0.75 * R_SAFE
        assert res.n_checks > 0 and res.time_first_s <= res.time_s


def test_same_seed_same_path() -> None:
    for planner in (RRTConnect(), RRT(goal_bias=0.05), PotentialField(step_m=1.0, rho0_m=5.0)):
        a = planner.plan(_problem(2)[0], np.random.default_rng(7))
        b = planner.plan(_problem(2)[0], np.random.default_rng(7))
        assert a.status == b.status and a.n_checks == b.n_checks
        np.testing.assert_array_equal(a.path, b.path)


def test_kd_tree_nearest_matches_linear_scan() -> None:
    rng = np.random.default_rng(3)
    t_kd = Tree(np.zeros(3), 10, kd_threshold=50)
    pts = rng.random((3000, 3)) * 100
    for i, p in enumerate(pts):
        t_kd.add(p, i)
        if i % 97 == 0:
            q = rng.random(3) * 100
            d = t_kd.x[:t_kd.n] - q
            assert t_kd.nearest(q) == int(np.argmin(np.einsum("ij,ij->i", d, d)))


def test_linear_scan_baseline_solves() -> None:
    prob, world = _problem(2)
    res = LinearScanRRT().plan(prob, np.random.default_rng(0))
    assert res.success and _valid_dense(world, res.path) >= 0.75 * R_SAFE


def test_propagation_is_a_coordinated_turn() -> None:
    lim = VehicleLimits()
    v, w = 25.0, 0.2
    arc = propagate(np.zeros(3), 0.0, v, [w], [0.0], [0.0], 2 * np.pi / w, lim, 0.5)
    p = arc.pos[0]
    # a full circle of radius V/ω about (0, V/ω): back at the start, level
    np.testing.assert_allclose(p[-1], [0, 0, 0], atol=1e-3 * v / w)
    np.testing.assert_allclose(np.linalg.norm(p[:, :2] - [0, v / w], axis=1), v / w,
                               rtol=1e-4)
    climb = propagate(np.zeros(3), 0.0, v, [0.0], [3.0], [0.0], 10.0, lim, 0.5)
    np.testing.assert_allclose(climb.pos[0, -1, 2], -30.0, rtol=1e-9)


@pytest.mark.parametrize("dim", [2, 3])
def test_kinodynamic_paths_respect_limits(dim: int) -> None:
    lim = VehicleLimits(speed_mps=5.0, speed_range_mps=(4.0, 6.0), max_bank_rad=np.deg2rad(40),
                        max_climb_mps=1.0, max_accel_mps2=0.5)
    prob, world = _problem(dim)
    res = KinoRRT(limits=lim, dt_range_s=(0.5, 2.0)).plan(prob, np.random.default_rng(1))
    assert res.success, res.status
    c = res.controls
    assert np.all(np.abs(c["bank_rad"]) <= lim.max_bank_rad + 1e-12)
    assert np.all(np.abs(c["turn_rate_rps"]) <= lim.max_turn_rate_rps(c["speed_mps"]) + 1e-12)
    assert np.all(np.abs(c["climb_mps"]) <= lim.max_climb_mps + 1e-12)
    assert np.all((c["speed_mps"] >= 4.0 - 1e-12) & (c["speed_mps"] <= 6.0 + 1e-12))
    assert res.samples is not None
    steps = np.linalg.norm(np.diff(res.samples, axis=0), axis=1)
    assert steps.max() <= prob.checker.resolution_m + 1e-9      # dense checks along arcs
    assert float(path_clearance(world, res.samples, 0.5)[1].min()) >= 0.75 * R_SAFE
    assert np.linalg.norm(res.samples[-1] - prob.goal) <= 3.0 * R_SAFE


def test_polyline_turns() -> None:
    om, bank = polyline_turns(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), 10.0)
    np.testing.assert_allclose(om, [np.pi / 2 * 10.0 / 10.0])
    np.testing.assert_allclose(bank, np.arctan(om * 10.0 / 9.80665))


def test_moving_obstacles_in_time_and_swept() -> None:
    mo = MovingObstacles(2, np.array([[0.0, 0.0]]), np.array([[2.0, 0.0]]), np.array([1.0]),
                         t0_s=10.0, horizon_s=5.0, growth_mps=0.2)
    p = np.array([[6.0, 3.0]])
    # at t = 13 s the centre is at (6, 0), radius 1 + 0.6
    np.testing.assert_allclose(mo.clearance(p, np.array([13.0])), [3.0 - 1.6])
    # without a time: the capsule from (0, 0) to (10, 0), radius grown to the horizon
    np.testing.assert_allclose(mo.clearance(p), [3.0 - 2.0])


def test_kinodynamic_plan_in_time_passes_a_moving_obstacle() -> None:
    # a disc of radius 3 m crosses the straight line start → goal at 4 m/s: the swept
    # capsule walls off the whole width of the box, so only a plan in time can pass
    # (where the disc is not at the time the vehicle is there)
    t0 = 100.0
    mo = MovingObstacles(2, np.array([[40.0, -30.0]]), np.array([[0.0, 4.0]]),
                         np.array([3.0]), t0_s=t0, horizon_s=30.0, growth_mps=0.1)
    lo, hi = np.array([-10.0, -30.0]), np.array([90.0, 30.0])
    start, goal = np.array([0.0, 0.0]), np.array([80.0, 0.0])
    lim = VehicleLimits(speed_mps=5.0, speed_range_mps=(4.0, 6.0),
                        max_bank_rad=np.deg2rad(40), max_climb_mps=0.0, max_accel_mps2=0.5)
    swept = Checker(mo, R_SAFE, lo, hi)
    assert not swept.edge_free(start, goal)
    assert RRTConnect(max_iter=500).plan(Problem(swept, start, goal, 1.5),
                                         np.random.default_rng(0)).status != SUCCESS
    ck = Checker(mo, R_SAFE, lo, hi)
    prob = Problem(ck, start, goal, goal_tol_m=1.5, t0_s=t0, heading_rad=0.0, speed_mps=5.0)
    res = KinoRRT(limits=lim, dt_range_s=(0.5, 2.0), max_iter=3000).plan(
        prob, np.random.default_rng(2))
    assert res.success, res.status
    assert res.samples is not None and res.sample_t_s is not None
    # the true disc (no growth) at the times the vehicle is at each sample
    true = MovingObstacles(2, mo.centre_m, mo.velocity_mps, mo.radius_m, t0, 30.0, 0.0)
    c = true.clearance(res.samples, res.sample_t_s)
    assert float(c.min()) >= 0.75 * R_SAFE
