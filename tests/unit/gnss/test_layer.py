"""The GNSS measurement layer: model config, observation index, corrected table, per-epoch
models (against finite differences of the full nonlinear model) and phase wind-up."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from mavpost.errors import ConfigError
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.geo.rotations import C_from_rotvec
from mavpost.gnss import models, windup
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.corrected import corrected_observations
from mavpost.gnss.obsindex import observation_index
from mavpost.gnss.windup import C_BA_UP, windup_cycles, windup_track
from mavpost.log import GNSS_OBS
from tests.unit.gnss import synth

GPS = synth.constellation("G")
GAL = synth.constellation("E", planes=3, per_plane=8)
EPH = pd.concat([GPS, GAL], ignore_index=True)
T0 = float(GPS["t_toe_s"].iloc[0])
RNG = np.random.default_rng(7)


def _with_phase(obs: pd.DataFrame) -> pd.DataFrame:
    out = obs.copy()
    lam = 299792458.0 / out["freq_hz"].to_numpy()
    out["cp_cyc"] = out["pr_m"].to_numpy() / lam + 1234.0
    out["dop_hz"] = 100.0
    return out


def _table(systems: tuple[str, ...] = ("G", "E")):
    t = T0 + np.array([0.0, 1.0, 2.0])
    obs = pd.concat([synth.pseudoranges(GPS, t, min_el_deg=5.0),
                     synth.pseudoranges(GAL, t, min_el_deg=5.0)], ignore_index=True)
    obs = _with_phase(obs).sort_values(["t_gps_s", "sat"], kind="stable").reset_index(drop=True)
    cfg = GnssModelConfig(systems=systems, iono="klobuchar", elev_mask_deg=5.0)
    tab = corrected_observations(obs, EPH, synth.IONO, cfg)
    return obs, tab.with_receiver(synth.R_TRUE, 1.0e-4)


# --- configuration ----------------------------------------------------------------------


@pytest.mark.parametrize("kw, words", [
    ({"elev_mask_deg": 95.0}, "elevation mask 95"),
    ({"elev_mask_deg": -1.0}, "elevation mask"),
    ({"galileo": "xnav"}, "Galileo message"),
    ({"iono": "nequick"}, "ionosphere model"),
    ({"systems": ("R",)}, "not supported"),
    ({"systems": ()}, "no GNSS system"),
    ({"systems": ("C",), "signals": (("C", "1276", "IXQ"),)}, "no broadcast group delay"),
    ({"code_a_m": -0.1}, "must be zero or positive"),
])
def test_config_rejects_bad_values_in_user_words(kw: dict, words: str) -> None:
    with pytest.raises(ConfigError, match=words) as err:
        GnssModelConfig(**kw)
    assert "Config(" not in str(err.value) and "=" not in str(err.value)  # no code as advice


def test_default_beidou_signals_are_bands_with_a_group_delay() -> None:
    """The old default offered BeiDou 1I, which the group delay rejects: not any more."""
    cfg = GnssModelConfig(systems=("C",))
    assert cfg.bands("C") == "276" and "X" in cfg.attributes("C")


def test_iono_auto_decides_from_the_coefficients() -> None:
    cfg = GnssModelConfig()
    assert cfg.iono == "auto"
    on, note = cfg.resolve_iono(synth.IONO)
    assert on.iono == "klobuchar" and note == ""
    off, note = cfg.resolve_iono({})
    assert off.iono == "none" and "not modelled" in note
    with pytest.raises(ConfigError, match="choose the ionosphere model auto or none"):
        GnssModelConfig(iono="klobuchar").resolve_iono({})


# --- signal choice by band and attribute ------------------------------------------------


def test_beidou_combined_tracking_x_is_used_when_there_is_no_i() -> None:
    """NYA1 holds BeiDou C2X/C6X/C7X only: band 2 with attribute X must be chosen."""
    n = 4
    obs = GNSS_OBS.make({
        "t_gps_s": np.repeat([T0, T0 + 30.0], n), "sat": np.tile(["C11", "C11", "C12", "G05"], 2),
        "signal": np.tile(["2X", "6X", "7X", "1C"], 2), "pr_m": np.full(2 * n, 2.2e7),
        "cp_cyc": np.full(2 * n, np.nan), "dop_hz": np.full(2 * n, np.nan),
        "cn0_dbhz": np.full(2 * n, 45.0), "lli": np.zeros(2 * n, dtype=np.uint8),
        "freq_hz": np.full(2 * n, 1.56e9)})
    from mavpost.gnss.corrected import choose_signals
    idx = observation_index(obs)
    ch = choose_signals(idx, np.ones(len(obs), dtype=bool), GnssModelConfig(systems=("G", "C")))
    assert ch.band == {"G": "1", "C": "2"}
    assert obs.loc[ch.keep, "signal"].tolist() == ["2X", "1C", "2X", "1C"]


# --- observation index --------------------------------------------------------------------


def test_index_tracks_break_at_slips_and_gaps() -> None:
    t = T0 + np.array([0.0, 1.0, 2.0, 3.0, 10.0])
    obs = GNSS_OBS.make({
        "t_gps_s": t, "sat": ["G01"] * 5, "signal": ["1C"] * 5, "pr_m": np.full(5, 2e7),
        "cp_cyc": np.arange(5.0), "dop_hz": np.full(5, np.nan), "cn0_dbhz": np.full(5, 40.0),
        "lli": np.zeros(5, dtype=np.uint8), "freq_hz": np.full(5, 1575.42e6)})
    idx = observation_index(obs, slip_reasons=[0, 0, 1, 0, 0], max_gap_s=5.0)
    assert idx.epoch.tolist() == [0, 1, 2, 3, 4]
    assert idx.prev.tolist() == [-1, 0, -1, 2, -1]
    assert idx.track.tolist() == [0, 0, 1, 1, 2]
    assert idx.epoch_of([T0 + 1.0, T0 + 1.5]).tolist() == [1, -1]


def test_corrected_table_slices_and_intervals() -> None:
    _, tab = _table()
    assert tab.band == {"G": "1", "E": "1"}
    assert tab.n_epochs == 3 and np.all(np.diff(tab.epoch) >= 0)
    rows = tab.pseudorange_rows(1)
    assert rows.pr_m.size == np.sum(tab.epoch[tab.pr_idx] == 1) > 8
    iv = tab.tdcp_rows(2)
    assert np.all(tab.epoch[iv.row0] == 1) and np.all(tab.epoch[iv.row1] == 2)
    assert tab.tdcp_rows(0).z_m.size == 0
    # At the true position and clocks the pseudorange model reproduces the synthetic data.
    z, h, r = models.pseudorange_model(synth.R_TRUE, [1.0e-4 * 299792458.0] * 2, rows)
    np.testing.assert_allclose(z, rows.pr_m, atol=2e-3)
    assert h.shape == (rows.pr_m.size, 5) and r.shape == (rows.pr_m.size,) * 2


# --- finite differences of the full nonlinear models ------------------------------------


def _fd(f, x: np.ndarray, step: float) -> np.ndarray:
    cols = []
    for j in range(x.size):
        dx = np.zeros(x.size)
        dx[j] = step
        cols.append((f(x + dx) - f(x - dx)) / (2.0 * step))
    return np.column_stack(cols)


def test_pseudorange_h_matches_finite_differences() -> None:
    _, tab = _table()
    rows = tab.pseudorange_rows(1)
    x0 = np.concatenate([synth.R_TRUE + np.array([30.0, -20.0, 10.0]), [3.0e4, 3.0e4 + 9.0]])

    def f(x: np.ndarray) -> np.ndarray:
        return models.pseudorange_model(x[:3], x[3:], rows)[0]

    _, h, _ = models.pseudorange_model(x0[:3], x0[3:], rows)
    np.testing.assert_allclose(h, _fd(f, x0, 1.0), atol=1e-8)


def test_doppler_h_matches_finite_differences() -> None:
    _, tab = _table()
    rows = tab.doppler_rows(1)
    x0 = np.concatenate([synth.R_TRUE + np.array([30.0, -20.0, 10.0]), [12.0, -5.0, 2.0], [80.0]])

    def f(x: np.ndarray) -> np.ndarray:
        return models.doppler_model(x[:3], x[3:6], x[6], rows)[0]

    _, h, _ = models.doppler_model(x0[:3], x0[3:6], x0[6], rows)
    fd = np.column_stack([_fd(f, x0, 1.0)[:, :3], _fd(f, x0, 1e-3)[:, 3:]])
    np.testing.assert_allclose(h, fd, atol=1e-9)
    assert np.abs(h[:, :3]).max() > 1e-5  # the position sensitivity is really in it


def test_tdcp_h_matches_finite_differences_and_lever_arm_form() -> None:
    _, tab = _table()
    rows = tab.tdcp_rows(2)
    r0 = synth.R_TRUE + np.array([30.0, -20.0, 10.0])
    x0 = np.concatenate([r0, r0 + np.array([20.0, 3.0, -1.0]), [0.3]])

    def f(x: np.ndarray) -> np.ndarray:
        return models.tdcp_model(x[:3], x[3:6], x[6], rows)[0]

    _, h, r = models.tdcp_model(x0[:3], x0[3:6], x0[6], rows)
    np.testing.assert_allclose(h, _fd(f, x0, 1.0), atol=1e-8)
    assert np.all(np.diag(r) > 0)
    # Body form: lever arm at both epochs, attitude perturbed on the left.
    lever = np.array([0.4, -0.1, -0.3])
    c0 = C_from_rotvec(np.array([0.1, 0.2, -0.3]))
    c1 = C_from_rotvec(np.array([0.1, 0.25, 0.2]))

    def fb(x: np.ndarray) -> np.ndarray:
        return models.tdcp_model_body(x[:3], C_from_rotvec(x[3:6]) @ c0, x[6:9],
                                      C_from_rotvec(x[9:12]) @ c1, lever, x[12], rows)[0]

    xb = np.concatenate([x0[:3], np.zeros(3), x0[3:6], np.zeros(3), [0.3]])
    _, hb, _ = models.tdcp_model_body(xb[:3], c0, xb[6:9], c1, lever, 0.3, rows)
    fd = _fd(fb, xb, 1e-3)
    np.testing.assert_allclose(hb[:, 3:6], fd[:, 3:6], atol=2e-5)
    np.testing.assert_allclose(hb[:, 9:12], fd[:, 9:12], atol=2e-5)
    np.testing.assert_allclose(hb[:, [0, 1, 2, 6, 7, 8, 12]], _fd(fb, xb, 1.0)[:, [
        0, 1, 2, 6, 7, 8, 12]], atol=1e-8)


def test_pseudorange_body_form_matches_finite_differences() -> None:
    _, tab = _table()
    rows = tab.pseudorange_rows(0)
    lever = np.array([0.4, -0.1, -0.3])
    c = C_from_rotvec(np.array([0.3, -0.2, 1.0]))

    def f(x: np.ndarray) -> np.ndarray:
        return models.pseudorange_model_body(x[:3], C_from_rotvec(x[3:6]) @ c, lever,
                                             x[6:], rows)[0]

    x0 = np.concatenate([synth.R_TRUE, np.zeros(3), [1.0, 2.0]])
    _, h, _ = models.pseudorange_model_body(x0[:3], c, lever, x0[6:], rows)
    np.testing.assert_allclose(h[:, 3:6], _fd(f, x0, 1e-3)[:, 3:6], atol=2e-5)


def test_doppler_body_form_matches_finite_differences() -> None:
    """Lever arm on a turning airframe: the attitude moves both the antenna position and
    its velocity C (ω × l); ω (the gyro's) is an input."""
    _, tab = _table()
    rows = tab.doppler_rows(1)
    lever = np.array([0.4, -0.1, -0.3])
    w = np.array([0.3, -0.5, 0.8])
    c = C_from_rotvec(np.array([0.3, -0.2, 1.0]))

    def f(x: np.ndarray) -> np.ndarray:
        return models.doppler_model_body(x[:3], x[3:6], C_from_rotvec(x[6:9]) @ c, lever, w,
                                         x[9], rows)[0]

    x0 = np.concatenate([synth.R_TRUE + np.array([30.0, -20.0, 10.0]), [12.0, -5.0, 2.0],
                         np.zeros(3), [80.0]])
    z, h, _ = models.doppler_model_body(x0[:3], x0[3:6], c, lever, w, x0[9], rows)
    fd = np.column_stack([_fd(f, x0, 1.0)[:, :3], _fd(f, x0, 1e-3)[:, 3:]])
    np.testing.assert_allclose(h, fd, atol=1e-7)
    assert np.abs(h[:, 6:9]).max() > 0.05  # the turn rate's lever-arm velocity is in it
    # the body point with zero lever arm is the antenna form
    z0, h0, _ = models.doppler_model(x0[:3], x0[3:6], x0[9], rows)
    zb, hb, _ = models.doppler_model_body(x0[:3], x0[3:6], c, np.zeros(3), w, x0[9], rows)
    np.testing.assert_array_equal(zb, z0)
    np.testing.assert_array_equal(hb[:, [0, 1, 2, 3, 4, 5, 9]], h0)
    np.testing.assert_array_equal(hb[:, 6:9], 0.0)
    assert not np.allclose(z, z0)


# --- wind-up ----------------------------------------------------------------------------


def _sky(el_deg: float, az_deg: float, r_a: np.ndarray) -> np.ndarray:
    lat, lon, _ = lla_from_ecef(r_a)
    el, az = np.deg2rad(el_deg), np.deg2rad(az_deg)
    u_n = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
    return r_a + 2.2e7 * (C_ne(lat, lon).reshape(3, 3).T @ u_n)


def test_windup_spinning_antenna_one_cycle_per_turn_for_every_satellite() -> None:
    r_a = np.asarray(synth.R_TRUE, dtype=np.float64).reshape(3)
    lat, lon, _ = lla_from_ecef(r_a)
    c_en = C_ne(lat, lon).reshape(3, 3).T
    sats = [_sky(e, a, r_a) for e, a in ((90.0, 0.0), (60.0, 30.0), (25.0, 200.0),
                                          (10.0, 300.0))]
    yaw = np.linspace(0.0, 2 * np.pi, 361)
    t = np.full(yaw.size, T0)  # the spin alone (the Sun turns with the Earth)
    for rs in sats:
        c_ea = np.stack([c_en @ C_from_rotvec(np.array([0.0, 0.0, y])) @ C_BA_UP
                         for y in yaw])
        w = windup_track(r_a, c_ea, np.tile(rs, (yaw.size, 1)), t)
        assert abs(abs(w[-1] - w[0]) - 1.0) < 1e-6
        assert np.all(np.abs(np.diff(w)) < 0.05)


def test_windup_differential_part_matches_closed_form_at_zenith() -> None:
    """Turning by α about the boresight changes a zenith satellite's phase by α/2π."""
    r_a = np.asarray(synth.R_TRUE, dtype=np.float64).reshape(3)
    lat, lon, _ = lla_from_ecef(r_a)
    c_en = C_ne(lat, lon).reshape(3, 3).T
    rs = _sky(90.0, 0.0, r_a)
    w0 = windup_cycles(r_a, c_en @ C_BA_UP, rs[None], T0)
    for a in (0.1, 0.7, 2.0, -1.3):
        c_ea = c_en @ C_from_rotvec(np.array([0.0, 0.0, a])) @ C_BA_UP
        w = windup_cycles(r_a, c_ea, rs[None], T0, previous_cyc=w0)
        # Yaw +α (clockwise seen from above: about +down) turns the antenna by −α about
        # its up-pointing boresight.
        assert abs((w - w0)[0] - a / (2 * np.pi)) < 1e-9 or abs((w - w0)[0] + a / (
            2 * np.pi)) < 1e-9
    c_ea = c_en @ C_from_rotvec(np.array([0.0, 0.0, 0.5])) @ C_BA_UP
    d_pos = windup_cycles(r_a, c_ea, rs[None], T0, previous_cyc=w0) - w0
    c_ea = c_en @ C_from_rotvec(np.array([0.0, 0.0, -0.5])) @ C_BA_UP
    d_neg = windup_cycles(r_a, c_ea, rs[None], T0, previous_cyc=w0) - w0
    np.testing.assert_allclose(d_pos, -d_neg, atol=1e-12)


def test_windup_change_kernel_is_the_interval_change_of_the_table_rows() -> None:
    """The compiled per-interval wind-up change (what a filter calls) from the table's
    satellite axes equals the change of the array functions along a turning track, and
    an antenna turned by α about its up-pointing boresight shifts a zenith satellite by
    α/2π (the closed form); a full turn in steps adds one cycle to every satellite."""
    _, tab = _table(("G",))
    iv = tab.tdcp_rows(1)
    assert len(iv.lam_m) == len(iv.z_m) > 4 and iv.x_s1_e.shape == (len(iv.z_m), 3)
    r_a = np.asarray(synth.R_TRUE, dtype=np.float64).reshape(3)
    lat, lon, _ = lla_from_ecef(r_a)
    c_ne = C_ne(lat, lon).reshape(3, 3)
    t0, t1 = tab.t_rx_s[iv.row0], tab.t_rx_s[iv.row1]
    att0 = C_from_rotvec(np.array([0.3, -0.2, 1.0]))
    att1 = C_from_rotvec(np.array([0.25, -0.1, 1.4]))
    c_ea0 = windup.antenna_axes_e(c_ne, att0, C_BA_UP)
    c_ea1 = windup.antenna_axes_e(c_ne, att1, C_BA_UP)
    np.testing.assert_allclose(c_ea0, c_ne.T @ att0 @ C_BA_UP, atol=1e-15)
    d = windup.windup_change_kernel(r_a, c_ea0, r_a, c_ea1, iv.r_s0_e_m, iv.x_s0_e,
                                    iv.y_s0_e, iv.r_s1_e_m, iv.x_s1_e, iv.y_s1_e)
    ref = windup.windup_change_cycles(r_a, c_ea0, iv.r_s0_e_m, t0, r_a, c_ea1, iv.r_s1_e_m,
                                      t1)
    np.testing.assert_allclose(d, ref, atol=1e-12)
    assert np.ptp(d) > 1e-3  # a tilted turn winds each satellite differently
    # Zenith satellite, pure turn about the boresight: exactly α/2π (sign: yaw about
    # +down turns the antenna about −boresight).
    rs = _sky(90.0, 0.0, r_a)[None]
    xs, ys = windup.satellite_axes(rs, windup.sun_position_e(T0))
    for a in (0.1, 1.2, -2.0):
        dz = windup.windup_change_kernel(
            r_a, c_ne.T @ C_BA_UP, r_a, c_ne.T @ C_from_rotvec(np.array([0, 0, a])) @ C_BA_UP,
            rs, xs, ys, rs, xs, ys)
        assert abs(abs(dz[0]) - abs(a) / (2 * np.pi)) < 1e-9
    sky = np.stack([_sky(e, az, r_a) for e, az in ((60.0, 30.0), (25.0, 200.0),
                                                   (10.0, 300.0))])
    xs, ys = windup.satellite_axes(sky, windup.sun_position_e(np.full(3, T0)))
    total = np.zeros(3)
    yaw = np.linspace(0.0, 2 * np.pi, 41)
    for y0, y1 in itertools.pairwise(yaw):
        total += windup.windup_change_kernel(
            r_a, c_ne.T @ C_from_rotvec(np.array([0, 0, y0])) @ C_BA_UP, r_a,
            c_ne.T @ C_from_rotvec(np.array([0, 0, y1])) @ C_BA_UP, sky, xs, ys, sky, xs, ys)
    np.testing.assert_allclose(np.abs(total), 1.0, atol=1e-9)
