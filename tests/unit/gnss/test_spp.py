"""Single-point positioning: model consistency, no-solution cases, RAIM, real data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mavpost.errors import ConfigError, DataError
from mavpost.formats.rtklib_pos import read_pos
from mavpost.geo.frames import C_ne, lla_from_ecef
from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.config import GnssModelConfig
from mavpost.gnss.spp import SppConfig, SppFlag, spp, spp_log
from tests.datapaths import shared_data
from tests.unit.gnss import synth

GPS = synth.constellation("G")
GE = SppConfig(model=GnssModelConfig(systems=("G", "E")))
T0 = float(GPS["t_toe_s"].iloc[0])
T = T0 + np.arange(-60, 60) * 60.0  # ±1 h about toe, 120 epochs


def _err(res: object, truth: np.ndarray = synth.R_TRUE) -> np.ndarray:
    return np.linalg.norm(res.r_e_m - truth, axis=1)  # type: ignore[attr-defined]


# --- synthetic: the model is consistent with the forward model -----------------------------


def test_noise_free_pseudoranges_give_the_true_position_and_clock() -> None:
    """Same delays, group delay, Earth rotation as the simulator ⇒ sub-cm (float64 time)."""
    obs = synth.pseudoranges(GPS, T, rcv_clk_s=1.0e-4)
    res = spp(obs, GPS, synth.IONO)
    assert len(res) == T.size and np.all(res.ok)
    assert _err(res).max() < 0.01
    np.testing.assert_allclose(res.clk_s[:, 0], 1.0e-4, atol=0.01 / C_MPS)
    assert np.all(res.flags == 0)
    assert np.all(res.n_sat >= 5)
    np.testing.assert_allclose(res.residuals.loc[res.residuals["used"], "resid_m"], 0.0,
                               atol=0.01)


@pytest.mark.parametrize("what", ["iono", "tropo", "tgd"])
def test_each_model_term_matters(what: str) -> None:
    """Leaving out one term of the model moves the solution by metres (it is really used)."""
    obs = synth.pseudoranges(GPS, T[:20])
    eph = GPS
    cfg = SppConfig()
    if what == "iono":
        cfg = SppConfig(model=GnssModelConfig(iono="none"))
    elif what == "tropo":
        cfg = SppConfig(model=GnssModelConfig(tropo="none"))
    else:
        eph = GPS.assign(tgd_s=0.0)
    res = spp(obs, eph, synth.IONO, cfg)
    assert np.median(_err(res)) > 1.0


def test_noisy_solution_error_and_covariance_are_consistent() -> None:
    rng = np.random.default_rng(7)
    sig = 0.5
    obs = synth.pseudoranges(GPS, T, sigma_m=sig, rng=rng)
    # With the true σ and no model-error terms: NEES ≈ 3 on average.
    cfg = SppConfig(model=GnssModelConfig(code_sigma="equal", code_a_m=sig, iono_frac=0.0,
                                          tropo_frac=0.0, sisre_m=()))
    res = spp(obs, GPS, synth.IONO, cfg)
    d = res.r_e_m - synth.R_TRUE
    nees = np.einsum("ei,eij,ej->e", d, np.linalg.inv(res.cov_e_m2), d)
    assert 2.0 < nees.mean() < 4.2  # χ²(3) mean 3; 120 epochs (correlated only via noise)
    omega = res.chi2 / np.maximum(res.dof, 1)
    assert 0.6 < omega.mean() < 1.5  # the post-fit residuals match the a-priori σ
    assert (res.flags & SppFlag.EXCLUDED).sum() <= 3  # α = 1e-3: few false alarms


def test_dops_match_the_geometry() -> None:
    obs = synth.pseudoranges(GPS, T[:3])
    res = spp(obs, GPS, synth.IONO)
    r = res.residuals
    r0 = r[(r["t_gps_s"] == r["t_gps_s"].iloc[0]) & r["used"]]
    lat, lon, _ = lla_from_ecef(res.r_e_m[0])
    el, az = r0["el_rad"].to_numpy(), r0["az_rad"].to_numpy()
    u_n = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)], axis=1)
    g = np.hstack([-u_n, np.ones((len(el), 1))])
    q = np.linalg.inv(g.T @ g)
    assert res.gdop[0] == pytest.approx(np.sqrt(np.trace(q)), rel=1e-6)
    assert res.pdop[0] == pytest.approx(np.sqrt(np.trace(q[:3, :3])), rel=1e-6)
    assert res.hdop[0] == pytest.approx(np.sqrt(q[0, 0] + q[1, 1]), rel=1e-6)
    assert res.vdop[0] == pytest.approx(np.sqrt(q[2, 2]), rel=1e-6)
    assert C_ne(lat, lon).shape == (3, 3)


# --- no wild solutions ----------------------------------------------------------------------


def test_fewer_than_four_satellites_gives_no_solution() -> None:
    obs = synth.pseudoranges(GPS, T[:6], min_el_deg=12.0)
    keep = np.ones(len(obs), dtype=bool)
    # epoch 1: only 3 satellites; epoch 2: exactly 4 (no redundancy); epoch 3: none left
    for k, n in ((1, 3), (2, 4), (3, 0)):
        rows = np.flatnonzero(obs["t_gps_s"].to_numpy() == T[k])
        keep[rows[n:]] = False
    res = spp(obs[keep], GPS, synth.IONO)
    t = list(res.t_gps_s)
    i1, i2 = t.index(T[1]), t.index(T[2])
    assert T[3] not in t  # an epoch without observations is simply absent
    assert np.all(np.isnan(res.r_e_m[i1])) and np.isnan(res.clk_s[i1, 0])
    assert res.flags[i1] & SppFlag.NO_SOLUTION and res.flags[i1] & SppFlag.TOO_FEW_SATS
    assert res.n_sat[i1] == 0 and not res.ok[i1]
    assert res.ok[i2] and res.flags[i2] & SppFlag.UNCHECKED
    assert _err(res)[i2] < 0.01
    assert not res.residuals.loc[res.residuals["t_gps_s"] == T[1], "used"].any()


def test_epoch_without_ephemeris_is_a_nan_row() -> None:
    obs = synth.pseudoranges(GPS, T[:3])
    e1 = obs["t_gps_s"].to_numpy() == T[1]
    obs.loc[e1, "sat"] = [f"G{40 + i}" for i in range(int(e1.sum()))]  # not broadcast
    res = spp(obs, GPS, synth.IONO)
    assert len(res) == 3 and res.ok[0] and res.ok[2]
    assert res.flags[1] & SppFlag.TOO_FEW_SATS and np.all(np.isnan(res.r_e_m[1]))
    assert res.n_no_ephemeris == int(e1.sum())


def test_two_constellations_need_one_more_satellite() -> None:
    gal = synth.constellation("E", planes=3, per_plane=8)
    eph = pd.concat([GPS, gal], ignore_index=True)
    obs = pd.concat([synth.pseudoranges(GPS, T[:10], min_el_deg=12.0),
                     synth.pseudoranges(gal, T[:10], isb_s={"E": 30e-9}, min_el_deg=12.0)],
                    ignore_index=True)
    res = spp(obs, eph, synth.IONO, GE)
    assert res.systems == ("G", "E")
    assert _err(res).max() < 0.01
    np.testing.assert_allclose(res.clk_s[:, 1] - res.clk_s[:, 0], 30e-9, atol=1e-11)
    # 3 GPS + 1 Galileo: 5 unknowns, 4 observations → no solution; 4 GPS alone → solution.
    t = obs["t_gps_s"].to_numpy()
    sysc = obs["sat"].str[0].to_numpy()
    e0 = t == T[0]
    g_rows, e_rows = np.flatnonzero(e0 & (sysc == "G")), np.flatnonzero(e0 & (sysc == "E"))
    drop = np.concatenate([g_rows[3:], e_rows[1:]])
    res = spp(obs.drop(index=drop), eph, synth.IONO, GE)
    assert res.flags[0] & SppFlag.TOO_FEW_SATS
    drop = np.concatenate([g_rows[4:], e_rows])
    res = spp(obs.drop(index=drop), eph, synth.IONO, GE)
    assert res.ok[0] and np.isnan(res.clk_s[0, 1])


# --- RAIM -------------------------------------------------------------------------------------


def test_raim_excludes_a_50_m_fault() -> None:
    rng = np.random.default_rng(3)
    obs = synth.pseudoranges(GPS, T, sigma_m=0.3, rng=rng, min_el_deg=10.5)
    counts = obs["sat"].value_counts()
    bad = counts.index[0]
    assert counts.iloc[0] == T.size  # a satellite seen in every epoch
    obs_f = obs.copy()
    obs_f.loc[obs_f["sat"] == bad, "pr_m"] += 50.0
    clean = spp(obs, GPS, synth.IONO)
    res = spp(obs_f, GPS, synth.IONO)
    n_vis = obs.groupby("t_gps_s").size().to_numpy()
    redundant = n_vis >= 6  # ≥ 2 redundant observations: the fault can be identified
    assert redundant.sum() > 80
    r = res.residuals
    bad_excl = r.loc[r["sat"] == bad, "excluded"].to_numpy()
    assert np.all(bad_excl[redundant])
    assert r.loc[r["sat"] != bad, "excluded"].mean() < 0.01
    assert np.all(res.ok[redundant]) and np.all(res.flags[redundant] & SppFlag.EXCLUDED)
    e_res, e_clean = _err(res)[redundant], _err(clean)[redundant]
    assert np.sqrt(np.mean(e_res**2)) < 1.3 * np.sqrt(np.mean(e_clean**2)) + 0.2
    # Without RAIM the faulty solution is off by metres (and the test sees it).
    off = spp(obs_f, GPS, synth.IONO, SppConfig(raim=False, reject_failed=False))
    assert np.median(_err(off)) > 5.0
    assert np.mean(off.flags[redundant] & SppFlag.CHI2_FAILED > 0) > 0.9


def test_no_wild_solution_from_an_unidentifiable_fault() -> None:
    """With 5 satellites a fault on a weakly observed one can hide (80 m error, χ² fine);
    the protection level sees the weak geometry and an alert limit rejects it."""
    rng = np.random.default_rng(3)
    obs = synth.pseudoranges(GPS, T, sigma_m=0.3, rng=rng, min_el_deg=10.5)
    bad = obs["sat"].value_counts().index[0]
    obs.loc[obs["sat"] == bad, "pr_m"] += 50.0
    n_vis = obs.groupby("t_gps_s").size().to_numpy()
    blind = spp(obs, GPS, synth.IONO)  # default: no alert limit
    five = n_vis == 5
    assert five.sum() >= 5
    hidden = five & blind.ok
    assert hidden.any() and _err(blind)[hidden].min() > 30.0  # passed the χ² test, wrong
    assert np.all(blind.pl_m[hidden] > _err(blind)[hidden])  # PL bounds the hidden error
    res = spp(obs, GPS, synth.IONO, SppConfig(max_pl_m=100.0))
    assert not res.ok[five].any()
    assert np.all(res.flags[hidden] & SppFlag.PL_HIGH)
    assert _err(res)[res.ok].max() < 5.0


# --- bad input ------------------------------------------------------------------------------------


def test_navigation_of_another_day_is_a_clear_error() -> None:
    obs = synth.pseudoranges(GPS, T[:5])
    four_years = 4 * 52 * 604800.0
    eph = GPS.assign(t_toe_s=GPS["t_toe_s"] - four_years, t_toc_s=GPS["t_toc_s"] - four_years)
    with pytest.raises(DataError, match="navigation file of that day") as ei:
        spp(obs, eph, synth.IONO, source="x.nav")
    assert "2020-" in str(ei.value) and "2024-05-03" in str(ei.value)
    with pytest.raises(DataError, match="no broadcast ephemeris"):
        spp(obs, None, synth.IONO)


def test_missing_inputs_are_clear_errors() -> None:
    obs = synth.pseudoranges(GPS, T[:5])
    with pytest.raises(ConfigError, match="ionosphere coefficients"):
        spp(obs, GPS, {}, SppConfig(model=GnssModelConfig(iono="klobuchar")))
    spp(obs, GPS, {}, SppConfig(model=GnssModelConfig(iono="none")))  # fine without coefficients
    assert spp(obs, GPS, {}).config.model.iono == "none"  # auto: decided from the log
    with pytest.raises(DataError, match="systems present"):
        spp(obs, GPS, synth.IONO, SppConfig(model=GnssModelConfig(systems=("E",))))
    with pytest.raises(ConfigError):
        GnssModelConfig(systems=("R",))
    with pytest.raises(ConfigError):
        SppConfig(raim_alpha=0.0)


# --- real data: NYA1, first hour ----------------------------------------------------------

NYA1_SINEX = np.array([1202433.7713, 252632.3291, 6237772.6456])


@pytest.fixture(scope="module")
def nya1_hour() -> tuple[object, object]:
    from mavpost.formats.rinex import read_nav, read_obs
    from mavpost.log import merge_logs

    d = shared_data("igs_nya1_2024124")
    obs = read_obs(d / "NYA100NOR_S_20241240000_01D_30S_MO.crx.gz")
    nav = read_nav(d / "NYA100NOR_S_20241240000_01D_GN.rnx.gz")
    assert obs.gnss_obs is not None
    t = obs.gnss_obs["t_gps_s"]
    hour = obs.gnss_obs[(t < t.min() + 3600.0) & (obs.gnss_obs["sat"].str[0] == "G")]
    log = merge_logs([obs.replace(gnss_obs=hour.reset_index(drop=True)), nav])
    rt = read_pos(d / "rtklib_reference" / "nya1_spp_gps_rtklib.pos")
    return log, rt.r_eb_e()[:120]


def test_nya1_first_hour_accuracy(nya1_hour: tuple[object, object]) -> None:
    log, _ = nya1_hour
    res = spp_log(log)  # type: ignore[arg-type]
    assert len(res) == 120 and np.all(res.ok)
    rms = np.sqrt(np.mean(_err(res, NYA1_SINEX) ** 2))
    assert rms < 2.0  # measured 1.3 m (RTKLIB: 1.3 m over the same hour)
    # Without the broadcast ionosphere the height is off by metres: the bound bites.
    no_iono = spp_log(log, SppConfig(model=GnssModelConfig(iono="none")))  # type: ignore
    assert np.sqrt(np.mean(_err(no_iono, NYA1_SINEX) ** 2)) > 2.0
    no_tropo = spp_log(log, SppConfig(model=GnssModelConfig(tropo="none")))  # type: ignore
    assert np.sqrt(np.mean(_err(no_tropo, NYA1_SINEX) ** 2)) > 2.0


def test_nya1_first_hour_matches_rtklib_epoch_by_epoch(nya1_hour: tuple[object, object]) -> None:
    """With RTKLIB's models (1/sin tropo mapping, the broadcast URA in the weights) the
    epochs agree to decimetres."""
    log, rt = nya1_hour
    rtklib = GnssModelConfig(tropo_mapping="sin", ura_scale=1.0)
    res = spp_log(log, SppConfig(model=rtklib))  # type: ignore
    d = np.linalg.norm(res.r_e_m - rt, axis=1)  # type: ignore[operator]
    assert np.median(d) < 0.15
    assert np.percentile(d, 95) < 0.4
