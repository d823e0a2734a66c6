"""Goals beyond detected obstacles: each detected obstacle gets its turn, the goal lies past
its far side, and the straight path to it is blocked; the compiled interpolation matches."""

from __future__ import annotations

import numpy as np

from mavpost.planning.goals import MapGoals, detected_obstacles
from mavpost.planning.grid import EvidenceGrid, GridSpec, GridWorld
from mavpost.planning.world import Checker


def _grid_with_two_walls() -> EvidenceGrid:
    g = EvidenceGrid(GridSpec.covering([-50, -50], [150, 150], 1.0))
    # two walls across the x axis, hit by beams fanned from the origin
    for x0, ys in ((40.0, np.arange(-6.0, 6.0, 0.5)), (70.0, np.arange(20.0, 30.0, 0.5))):
        pts = np.stack([np.full(len(ys), x0), ys], axis=1)
        r = np.linalg.norm(pts, axis=1)
        g.integrate(np.zeros((len(ys), 2)), pts / r[:, None], r, 200.0)
    return g


def test_detected_obstacles_are_the_connected_groups() -> None:
    g = _grid_with_two_walls()
    c = detected_obstacles(g, np.zeros(2), 100.0, 2.0)
    assert len(c) == 2
    assert sorted(round(float(k.centroid_m[0])) for k in c) == [40, 70]
    assert not detected_obstacles(g, np.zeros(2), 30.0, 2.0)     # both beyond 30 m


def test_goals_take_turns_and_lie_beyond_the_obstacle() -> None:
    g = _grid_with_two_walls()
    mg = MapGoals(beyond_m=20.0, max_range_m=100.0, min_range_m=2.0, r_safe_m=1.5,
                  min_alt_m=0.0)
    start = np.zeros(2)
    world = g.world([-50, -50], [150, 150], 2)
    aims = []
    for _ in range(4):
        p = mg.pick(g, start, [], lambda q: g.blocked_near(q, 1.5))
        assert p is not None
        aims.append(round(float(p.aim_m[0])))
        d = float(np.linalg.norm(p.goal_m - start))
        far = float(np.linalg.norm(p.aim_m - start))
        assert d > far + 15.0                       # past the far side, not at the wall
        ck = Checker(world, 1.5, [-50, -50], [150, 150])
        assert ck.valid(p.goal_m[None])[0]           # the goal itself is free
        assert not ck.edge_free(start, p.goal_m)     # the straight path is blocked
    # nearest first, then the other, then back: each obstacle gets its turn
    assert aims == [40, 70, 40, 70]


def test_compiled_interpolation_matches_numpy() -> None:
    rng = np.random.default_rng(3)
    blk = rng.random((30, 20)) > 0.9
    w = GridWorld.from_blocked(blk, GridSpec(-3.0, 2.0, 0.5, 30, 20), 2)
    p = rng.uniform([-5.0, 0.0], [15.0, 15.0], (500, 2))   # some off the grid
    s = w.spec
    u = np.clip((p[:, 0] - s.x0_m) / s.cell_m - 0.5, 0, s.nx - 1)
    v = np.clip((p[:, 1] - s.y0_m) / s.cell_m - 0.5, 0, s.ny - 1)
    i = np.minimum(np.floor(u).astype(int), s.nx - 2)
    j = np.minimum(np.floor(v).astype(int), s.ny - 2)
    fu, fv = u - i, v - j
    f = w.dist_m
    ref = ((1 - fu) * (1 - fv) * f[i, j] + fu * (1 - fv) * f[i + 1, j]
           + (1 - fu) * fv * f[i, j + 1] + fu * fv * f[i + 1, j + 1]) - 0.25
    np.testing.assert_allclose(w.clearance(p), ref, rtol=0, atol=1e-12)
