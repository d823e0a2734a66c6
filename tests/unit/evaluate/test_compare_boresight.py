"""Several solutions compared together share one boresight, estimated against the one
with the smallest attitude 1σ, so a solution's own constant attitude error stays in its
errors (a per-solution estimate would absorb it)."""

from __future__ import annotations

import numpy as np

from mavpost.evaluate.align import AlignConfig, align
from mavpost.evaluate.compare import compare, comparison_json
from mavpost.geo.rotations import C_from_euler, euler_from_C
from tests.unit.evaluate.flights import T0, circle


def _with_sigma(sol, sd_deg: float):  # type: ignore[no-untyped-def]
    for c in ("roll_sigma_rad", "pitch_sigma_rad", "yaw_sigma_rad"):
        sol.table[c] = np.radians(sd_deg)
    return sol


def test_one_boresight_for_the_installation_keeps_each_solutions_constant_error() -> None:
    t = T0 + np.arange(0.0, 60.0, 0.1)
    b = np.radians([0.1, -0.1, 0.3])
    ref = circle(t, name="ref", C_br=C_from_euler(*b))
    good = _with_sigma(circle(t, name="good"), 0.05)
    # a solution 0.2° off in yaw (about the body z axis) that claims a larger 1σ
    biased = circle(t, name="biased", C_br=C_from_euler(0.0, 0.0, np.radians(0.2)))
    biased = _with_sigma(biased, 0.3)
    cfg = AlignConfig(boresight="estimate")

    c = compare([biased, good], ref, cfg)
    for sc in c.solutions:
        assert sc.aligned.boresight.source == "estimated"
        assert sc.aligned.boresight.from_solution == "good"
        np.testing.assert_allclose(np.degrees(sc.aligned.boresight.euler_rad),
                                   np.degrees(b), atol=1e-6)
    err = c.solutions[0].aligned.errors
    # the bias stays: its mean yaw error is the 0.2° it has (Euler yaw of C_nb·Rz in a
    # 0.4 rad bank, within 0.01°)
    C = C_from_euler(0.4, 0.05, 0.0)
    expect = np.degrees(euler_from_C(C @ C_from_euler(0.0, 0.0, np.radians(0.2)))[2]
                        - euler_from_C(C)[2])
    assert abs(float(np.nanmean(np.degrees(err["dyaw_rad"]))) - expect) < 0.01
    assert abs(expect) > 0.15
    # while a per-solution estimate takes it into the boresight and hides it
    alone = align(biased, ref, cfg)
    assert abs(float(np.nanmean(np.degrees(alone.errors["dyaw_rad"])))) < 0.01
    js = comparison_json(c)
    assert [s["boresight"]["from_solution"] for s in js["solutions"]] == ["good", "good"]
    assert "one boresight for the installation" in js["solutions"][0]["notes"][0]


def test_a_single_solution_is_its_own_estimate() -> None:
    t = T0 + np.arange(0.0, 30.0, 0.1)
    ref = circle(t, name="ref", C_br=C_from_euler(*np.radians([0.1, -0.1, 0.3])))
    c = compare([circle(t, name="only")], ref, AlignConfig(boresight="estimate"))
    bs = c.solutions[0].aligned.boresight
    assert bs.source == "estimated" and bs.from_solution == "only"
