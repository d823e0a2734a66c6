"""Clearance worlds, the evidence grid and its distance field, the tracker."""

from __future__ import annotations

import numpy as np

from mavpost.planning.grid import EvidenceGrid, GridSpec
from mavpost.planning.tracking import Tracker, TrackerConfig, split_clusters
from mavpost.planning.world import AnalyticWorld, Checker, numeric_gradient, path_clearance


def test_analytic_clearance_shapes() -> None:
    w = AnalyticWorld(dim=3, cyl_xy_m=np.array([[0.0, 0.0]]), cyl_radius_m=np.array([2.0]),
                      cyl_height_m=np.array([10.0]),
                      box_xy_m=np.array([[50.0, 0.0]]), box_half_m=np.array([[5.0, 2.0]]),
                      box_yaw_rad=np.array([np.pi / 2]), box_height_m=np.array([20.0]))
    p = np.array([[5.0, 0.0, -5.0],      # 3 m beside the cylinder
                  [0.0, 0.0, -14.0],     # 4 m above its top
                  [50.0, 4.0, -5.0],     # inside the box turned by 90° (half 5 along y)
                  [50.0, 0.0, -25.0]])   # 5 m above the box
    c = w.clearance_each(p)
    np.testing.assert_allclose(c[:, 0], [3.0, 4.0, np.hypot(50.0, 4.0) - 2.0, np.hypot(48.0, 15.0)])
    np.testing.assert_allclose(c[2, 1], -1.0)
    np.testing.assert_allclose(c[3, 1], 5.0)


def test_moving_sphere_follows_time() -> None:
    w = AnalyticWorld(dim=3, sph_p0_m=np.array([[0.0, 0.0, -50.0]]),
                      sph_v_mps=np.array([[2.0, 0.0, 0.0]]), sph_radius_m=np.array([3.0]),
                      sph_t_ref_s=np.array([100.0]))
    p = np.array([[20.0, 0.0, -50.0]])
    np.testing.assert_allclose(w.clearance(p, np.array([100.0])), [17.0])
    np.testing.assert_allclose(w.clearance(p, np.array([110.0])), [-3.0])


def test_checker_edges_and_counts() -> None:
    w = AnalyticWorld(dim=2, capsules=np.array([[[5.0, -5.0], [5.0, 5.0]]]),
                      capsule_radius_m=np.array([0.5]))
    ck = Checker(w, 1.0, [-10, -10], [10, 10])
    assert ck.resolution_m == 0.5
    assert not ck.edge_free(np.array([0.0, 0.0]), np.array([9.0, 0.0]))
    assert ck.edge_free(np.array([0.0, 0.0]), np.array([0.0, 9.0]))
    assert ck.n_checks > 0
    s = ck.free_prefix(np.array([0.0, 0.0]), np.array([9.0, 0.0]))
    assert 0.3 < s < 4.0 / 9.0  # stops before x = 5 − 0.5 − 1


def _one_beam_grid(shadow: float = 0.0) -> EvidenceGrid:
    g = EvidenceGrid(GridSpec.covering([-1, -1], [21, 21], 1.0), shadow_m=shadow)
    g.integrate(np.array([[0.5, 0.5]]), np.array([[1.0, 0.0]]), np.array([10.2]), 30.0)
    return g


def test_ray_casting_marks_free_then_hit_and_shadow() -> None:
    g = _one_beam_grid(shadow=3.0)
    i, j = g.spec.index(np.array([[10.7, 0.5]]))
    assert g.hits[i[0], j[0]] == 1 and g.hits.sum() == 1
    row = g.free[:, j[0]]
    assert np.all(row[g.spec.index(np.array([[x, 0.5] for x in np.arange(0.5, 10, 1)]))[0]] == 1)
    assert g.free[i[0], j[0]] == 0
    sh = g.shadow[:, j[0]]
    assert sh[i[0] + 1] == 1 and sh[i[0] + 3] == 1 and sh[i[0] + 5] == 0
    assert g.blocked()[i[0] + 2, j[0]] and not g.occupied()[i[0] + 2, j[0]]


def test_no_return_is_free_space_only() -> None:
    g = EvidenceGrid(GridSpec.covering([-1, -1], [21, 21], 1.0), shadow_m=3.0)
    g.integrate(np.array([[0.5, 0.5]]), np.array([[1.0, 0.0]]), np.array([np.nan]), 15.0)
    assert g.hits.sum() == 0 and g.shadow.sum() == 0
    assert g.free.sum() == 16


def test_free_band_keeps_beams_over_obstacles_from_erasing_them() -> None:
    g = EvidenceGrid(GridSpec.covering([-1, -1], [201, 21], 1.0), free_band_m=10.0)
    d = np.array([[np.cos(0.2), 0.0, np.sin(0.2)]])     # descending beam, z down
    g.integrate(np.array([[0.5, 0.5, -100.0]]), d, np.array([np.nan]), 150.0)
    assert g.free.sum() == int(np.ceil(10.0 / np.tan(0.2)))  # the band's horizontal length


def test_distance_field_clearance_and_gradient() -> None:
    g = _one_beam_grid()
    w = g.world([-1, -1], [21, 21], 2)
    p = np.array([[10.5, 6.5], [15.5, 0.5]])
    np.testing.assert_allclose(w.clearance(p), [6.0 - 0.5, 5.0 - 0.5], atol=1e-9)
    gr = w.gradient(np.array([[10.5, 6.0]]))
    np.testing.assert_allclose(gr, numeric_gradient(w, np.array([[10.5, 6.0]]), h=0.5)
                               / np.linalg.norm(numeric_gradient(w, np.array([[10.5, 6.0]]),
                                                                 h=0.5)), atol=0.05)


def test_path_clearance_dense() -> None:
    w = AnalyticWorld(dim=2, cyl_xy_m=np.array([[5.0, 1.0]]), cyl_radius_m=np.array([0.5]),
                      cyl_height_m=np.array([np.inf]))
    s, c = path_clearance(w, np.array([[0.0, 0.0], [10.0, 0.0]]), 0.5)
    assert np.max(np.diff(s)) <= 0.5 + 1e-12
    np.testing.assert_allclose(c.min(), 0.5, atol=1e-9)


def test_tracker_tells_moving_from_static() -> None:
    g = EvidenceGrid(GridSpec.covering([-50, -50], [50, 50], 1.0))
    # the area was seen free by beams along x at many y
    for y in np.arange(-20, 20, 0.5):
        g.integrate(np.array([[-40.0, y]]), np.array([[1.0, 0.0]]), np.array([np.nan]), 80.0)
    tr = Tracker(TrackerConfig(gap_min_m=1.0, min_hits=4, min_speed_mps=1.0))
    for k in range(8):
        t = 0.1 * k
        blob = np.array([[10.0, -1.0 + 0.5 * t * 10], [10.0, -0.5 + 0.5 * t * 10],
                         [10.0, 0.5 * t * 10]])   # moving +y at 5 m/s
        ok = np.ones(3, dtype=bool)
        cl = split_clusters(blob, ok, np.full(3, 50.0), 0.01, 1.0)
        static = tr.update(t, blob, cl, g.prior_free(blob))
        assert not static.any()
    (st,) = tr.active()
    assert st.status == "moving"
    np.testing.assert_allclose(st.velocity_mps, [0.0, 5.0], atol=1e-9)
    w = tr.swept_world(0.7, 2.0, 2)
    assert w is not None and w.clearance(np.array([[10.0, 13.5]]))[0] < 0


def test_a_moving_track_stays_moving_through_a_bad_fit() -> None:
    g = EvidenceGrid(GridSpec.covering([-50, -50], [50, 50], 1.0))
    for y in np.arange(-20, 20, 0.5):
        g.integrate(np.array([[-40.0, y]]), np.array([[1.0, 0.0]]), np.array([np.nan]), 80.0)
    tr = Tracker(TrackerConfig(gap_min_m=1.0, min_hits=4, min_speed_mps=1.0))
    ok = np.ones(3, dtype=bool)
    for k in range(10):
        t = 0.1 * k
        y0 = 0.5 * t * 10 + (3.0 if k == 9 else 0.0)    # the last centroid jumps 3 m aside
        x0 = 10.0 + (3.0 if k == 9 else 0.0)
        blob = np.array([[x0, y0 - 1.0], [x0, y0 - 0.5], [x0, y0]])
        cl = split_clusters(blob, ok, np.full(3, 50.0), 0.01, 1.0)
        static = tr.update(t, blob, cl, g.prior_free(blob))
        if k == 8:
            assert tr.active()[0].status == "moving"
    # the line fit alone would call it static now; it keeps moving, out of the static map
    assert not static.any()
    assert tr.active()[0].status == "moving"
