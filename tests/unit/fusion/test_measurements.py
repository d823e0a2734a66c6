"""Pseudorange, TDCP and range-rate rows on the error state against finite differences
of the full nonlinear model (lever arm, attitude, clock at both epochs)."""

from __future__ import annotations

import math

import numpy as np

from mavpost.fusion.measurements import add_clone_rows, antenna_rows, velocity_rows
from mavpost.fusion.states import ATT, CLK, DRIFT, POS, VEL, StateLayout
from mavpost.geo.frames import C_ne, ecef_from_lla
from mavpost.geo.rotations import C_from_euler, C_from_rotvec
from mavpost.geo.wgs84 import meridian_radius, transverse_radius
from mavpost.gnss.ephemeris import geometric_range
from mavpost.gnss.models import range_kernel

LEVER = np.array([0.10, 0.0, -0.15])
SATS = np.array([[15.6e6, 5.2e6, 20.1e6], [-4.1e6, 18.0e6, 18.5e6], [20.0e6, -8.0e6, 14.0e6]])


def _state(lat: float, lon: float, h: float, v: np.ndarray, C: np.ndarray, clk: float,
           drift: float) -> dict:
    return {"p": np.array([lat, lon, h]), "v": v, "C": C, "clk": clk, "drift": drift}


def _perturb(x: dict, dx: np.ndarray) -> dict:
    """The truth of estimate x missed by the error dx (the filter's definitions)."""
    lat, _, h = x["p"]
    rn = float(meridian_radius(lat)) + h
    re = float(transverse_radius(lat)) + h
    p = x["p"] + np.array([dx[0] / rn, dx[1] / (re * math.cos(lat)), -dx[2]])
    return {"p": p, "v": x["v"] + dx[VEL], "C": C_from_rotvec(dx[ATT]) @ x["C"],
            "clk": x["clk"] + dx[CLK], "drift": x["drift"] + dx[DRIFT]}


def _antenna(x: dict, dt_x: float) -> np.ndarray:
    lat, lon, h = x["p"]
    cne = C_ne(lat, lon)
    return (np.asarray(ecef_from_lla(lat, lon, h)) + cne.T @ (x["v"] * dt_x)
            + cne.T @ (x["C"] @ LEVER))


def _pr(x: dict, dt_x: float) -> np.ndarray:
    return geometric_range(SATS, _antenna(x, dt_x)) + x["clk"]


def _rows(x: dict, dt_x: float, lay: StateLayout) -> np.ndarray:
    r_a = _antenna(x, dt_x)
    g_e = range_kernel(SATS, np.broadcast_to(r_a, SATS.shape).copy())[1]
    lat, lon, _ = x["p"]
    return antenna_rows(g_e, C_ne(lat, lon), x["C"] @ LEVER, dt_x, lay)


X0 = _state(math.radians(52.3), math.radians(10.55), 180.0, np.array([20.0, -9.0, 1.0]),
            C_from_euler(math.radians(50.0), math.radians(8.0), math.radians(140.0)), 3.1e4,
            12.0)
X1 = _state(math.radians(52.30004), math.radians(10.54991), 179.7, np.array([17.0, -13.0, 1.2]),
            C_from_euler(math.radians(55.0), math.radians(7.0), math.radians(150.0)),
            3.1e4 + 3.0, 12.0)


def _fd(fun, x: dict, idx: range, m: int, step: np.ndarray) -> np.ndarray:
    J = np.zeros((3, m))
    for i in idx:
        d = np.zeros(m)
        d[i] = step[i]
        J[:, i] = (fun(_perturb(x, d)) - fun(_perturb(x, -d))) / (2 * step[i])
    return J


def _steps(m: int) -> np.ndarray:
    s = np.ones(m)
    s[POS] = 0.5
    s[VEL] = 0.05
    s[ATT] = 3e-3  # range rounding (2e7 m × 2.2e-16 ≈ 4e-9 m) over 2 steps: < 1e-6
    s[CLK] = 0.5
    return s


def test_pseudorange_rows_match_finite_differences() -> None:
    lay = StateLayout(17)
    dt_x = 0.004
    H = _rows(X1, dt_x, lay)
    J = _fd(lambda x: _pr(x, dt_x), X1, range(0, 9), lay.n_aug, _steps(lay.n_aug))
    J[:, CLK] = 1.0
    for blk in (POS, VEL, ATT):
        np.testing.assert_allclose(H[:, blk], J[:, blk], rtol=1e-5, atol=2e-6)
    assert np.all(H[:, CLK] == 1.0)
    # the lever arm matters: |l| = 0.18 m
    assert np.abs(H[:, ATT]).max() > 0.05


def test_tdcp_rows_with_the_clone_match_finite_differences() -> None:
    """TDCP = (ρ_k + c δt_k) − (ρ_{k−1} + c δt_{k−1}): derivatives w.r.t. the current
    errors and the clone's (previous position, attitude, clock)."""
    lay = StateLayout(20)
    m = lay.n_aug
    dt_x = 0.002
    H = _rows(X1, dt_x, lay)
    # previous epoch's rows, for the clone
    r_a0 = _antenna(X0, 0.0)
    g0 = range_kernel(SATS, np.broadcast_to(r_a0, SATS.shape).copy())[1]
    add_clone_rows(H, g0, C_ne(*X0["p"][:2]), X0["C"] @ LEVER, lay)

    def tdcp(xk: dict, xkm1: dict) -> np.ndarray:
        return _pr(xk, dt_x) - _pr(xkm1, 0.0)

    st = _steps(m)
    Jk = _fd(lambda x: tdcp(x, X0), X1, range(0, 9), m, st)
    Jk[:, CLK] = (tdcp({**X1, "clk": X1["clk"] + 1}, X0) - tdcp(X1, X0))
    for blk in (POS, VEL, ATT):
        np.testing.assert_allclose(H[:, blk], Jk[:, blk], rtol=1e-5, atol=2e-6)
    np.testing.assert_allclose(H[:, CLK], Jk[:, CLK], atol=1e-6)
    # clone: the same perturbation applied to the previous epoch's state
    Jc = _fd(lambda x: tdcp(X1, x), X0, range(0, 9), m, st)
    np.testing.assert_allclose(H[:, lay.cpos], Jc[:, POS], rtol=1e-5, atol=2e-6)
    np.testing.assert_allclose(H[:, lay.catt], Jc[:, ATT], rtol=1e-5, atol=2e-6)
    assert np.all(H[:, lay.cclk] == -1.0)
    # a pure clock drift over the interval: the TDCP changes by the clock difference
    dclk = tdcp({**X1, "clk": X1["clk"] + 0.25 * 2.0}, X0) - tdcp(X1, X0)
    np.testing.assert_allclose(dclk, 0.5, atol=1e-6)
    # lever-arm change between the epochs: attitude rows at k and k−1 differ
    assert np.abs(H[:, ATT] + H[:, lay.catt]).max() > 1e-3


def test_range_rate_rows_match_finite_differences() -> None:
    lay = StateLayout(17)
    vs = np.array([[1200.0, -2500.0, 800.0], [-3000.0, 400.0, 1000.0], [500.0, 2000.0, -2600.0]])
    w_b = np.array([0.3, -0.1, 0.7])

    def rr(x: dict) -> np.ndarray:
        lat, lon, _ = x["p"]
        cne = C_ne(lat, lon)
        v_a = cne.T @ (x["v"] + x["C"] @ np.cross(w_b, LEVER))
        r_a = _antenna(x, 0.0)
        d = SATS - r_a
        u = d / np.linalg.norm(d, axis=1)[:, None]
        return np.einsum("ij,ij->i", u, vs - v_a) + x["drift"]

    lat, lon, _ = X1["p"]
    r_a = _antenna(X1, 0.0)
    d = SATS - r_a
    u = d / np.linalg.norm(d, axis=1)[:, None]
    assert np.abs(velocity_rows(u, C_ne(lat, lon), np.zeros(3), lay)[:, POS]).max() == 0
    cne = C_ne(lat, lon)
    v_lev = X1["C"] @ np.cross(w_b, LEVER)
    dv = vs - cne.T @ (X1["v"] + v_lev)
    rho = np.linalg.norm(d, axis=1)
    g_pos = -(dv - u * np.einsum("ij,ij->i", u, dv)[:, None]) / rho[:, None]
    H = velocity_rows(u, cne, v_lev, lay, g_pos, X1["C"] @ LEVER)
    J = _fd(rr, X1, range(0, 9), lay.n_aug, _steps(lay.n_aug))
    # left out: the rotation of the NED frame with position turns v_n in ECEF by
    # |v| / R per metre (22 m/s / 6.4e6 m ≈ 3.4e-6 per m)
    np.testing.assert_allclose(H[:, POS], J[:, POS], rtol=0,
                               atol=1.5 * np.linalg.norm(X1["v"]) / 6.37e6)
    np.testing.assert_allclose(H[:, VEL], J[:, VEL], rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(H[:, ATT], J[:, ATT], rtol=1e-4, atol=1e-8)
    assert np.all(H[:, DRIFT] == 1.0)


def test_filter_mapping_of_the_shared_tdcp_model() -> None:
    """The rows the filter builds from :func:`mavpost.gnss.models.tdcp_model` (as in
    run_filter) equal finite differences of that model through the error state."""
    from mavpost.gnss.models import TdcpRows, tdcp_model

    lay = StateLayout(20)
    n = SATS.shape[0]
    rows = TdcpRows(row0=np.arange(n), row1=np.arange(n), sat=np.arange(n),
                    sys=np.zeros(n, dtype=np.int64), z_m=np.zeros(n),
                    r_s0_e_m=SATS - 5.0, r_s1_e_m=SATS.copy(), ddts_m=np.zeros(n),
                    ddelay_m=np.zeros(n), sigma_m=np.full(n, 0.005))

    def z(xk: dict, xkm1: dict) -> np.ndarray:
        return tdcp_model(_antenna(xkm1, 0.0), _antenna(xk, 0.0), xk["clk"] - xkm1["clk"],
                          rows)[0]

    _, Ht, _ = tdcp_model(_antenna(X0, 0.0), _antenna(X1, 0.0), X1["clk"] - X0["clk"], rows)
    H = antenna_rows(Ht[:, 3:6], C_ne(*X1["p"][:2]), X1["C"] @ LEVER, 0.0, lay)
    add_clone_rows(H, -Ht[:, 0:3], C_ne(*X0["p"][:2]), X0["C"] @ LEVER, lay)
    st = _steps(lay.n_aug)
    Jk = _fd(lambda x: z(x, X0), X1, range(0, 9), lay.n_aug, st)
    Jc = _fd(lambda x: z(X1, x), X0, range(0, 9), lay.n_aug, st)
    for blk in (POS, ATT):
        np.testing.assert_allclose(H[:, blk], Jk[:, blk], rtol=1e-5, atol=2e-6)
    np.testing.assert_allclose(H[:, lay.cpos], Jc[:, POS], rtol=1e-5, atol=2e-6)
    np.testing.assert_allclose(H[:, lay.catt], Jc[:, ATT], rtol=1e-5, atol=2e-6)


def test_compiled_windup_change_equals_the_gnss_layer_model() -> None:
    """The kernel the filter's epoch loop calls, at a turning airframe's two attitudes."""
    from mavpost.geo.rotations import C_from_euler
    from mavpost.gnss.windup import (
        C_BA_UP,
        satellite_axes,
        sun_position_e,
        windup_change_cycles,
        windup_change_kernel,
    )

    rng = np.random.default_rng(4)
    t0, t1 = 1.4e9, 1.4e9 + 0.25
    r_a0 = np.array([3.9e6, 0.7e6, 4.95e6])
    r_a1 = r_a0 + np.array([4.0, -3.0, 1.0])
    u = rng.normal(size=(6, 3))
    r_s0 = r_a0 + 2.2e7 * u / np.linalg.norm(u, axis=1)[:, None]
    r_s1 = r_s0 + rng.normal(size=(6, 3)) * 800.0
    # a banked, turning airframe: yaw changes by 12° in the interval
    C_ne = np.array([[-0.6, -0.1, 0.79], [-0.18, 0.98, 0.0], [-0.78, -0.14, -0.61]])
    C_ne = np.linalg.qr(C_ne)[0]
    C_ea0 = C_ne.T @ C_from_euler(np.radians(55.0), 0.05, 0.3) @ C_BA_UP
    C_ea1 = C_ne.T @ C_from_euler(np.radians(57.0), 0.04, 0.3 + np.radians(12.0)) @ C_BA_UP
    x0, y0 = satellite_axes(r_s0, sun_position_e(np.full(6, t0)))
    x1, y1 = satellite_axes(r_s1, sun_position_e(np.full(6, t1)))
    got = windup_change_kernel(r_a0, np.ascontiguousarray(C_ea0), r_a1,
                               np.ascontiguousarray(C_ea1), r_s0, x0, y0, r_s1, x1, y1)
    want = windup_change_cycles(r_a0, C_ea0, r_s0, t0, r_a1, C_ea1, r_s1, t1)
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.abs(got).max() > 0.01  # the turn winds the phase measurably
