"""Cycle-slip and clock-jump detection on real static data with injected faults.

Slips are injected into GPS L1 C/A phases (all later epochs of the arc shifted by n
cycles, as a real slip does) with every LLI cleared, so the receiver's flag cannot
help; detection counts the slip tests and the TDCP residual test together.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mavpost.geo.wgs84 import C_MPS
from mavpost.gnss.obsindex import epoch_index, signal_codes
from mavpost.gnss.slips import (
    LIGHT_MS_M,
    SlipConfig,
    SlipReason,
    detect_clock_jumps,
    detect_slips,
    repair_clock_jumps,
)
from mavpost.gnss.tdcp import VelocityConfig, velocity_tdcp
from tests.unit.gnss.velocity_data import NYA1_R_E_M, R3040_E_M, nya1, s3040, without_lli


def _inject(obs: pd.DataFrame, rows: np.ndarray, n_cyc: float) -> pd.DataFrame:
    """Shift the phase of each of ``rows`` (obs row numbers) and all later epochs of
    its satellite and signal by ``n_cyc`` (epochs and ids from the observation index)."""
    ep, _ = epoch_index(obs["t_gps_s"])
    key = signal_codes(obs).key
    out = obs.copy()
    cp = out["cp_cyc"].to_numpy().copy()
    for r in np.asarray(rows, dtype=np.int64):
        cp[(key == key[r]) & (ep >= ep[r])] += n_cyc
    out["cp_cyc"] = cp
    return out


def _partner_rows(obs: pd.DataFrame, rows: np.ndarray, signal: str) -> np.ndarray:
    """The row of ``signal`` of the same satellite and epoch as each of ``rows`` (−1:
    none)."""
    ep, _ = epoch_index(obs["t_gps_s"])
    codes = signal_codes(obs)
    sig = int(np.searchsorted(codes.signals, signal))
    assert codes.signals[sig] == signal
    n_ep = int(ep.max()) + 1
    where = dict(zip((codes.sat * n_ep + ep)[codes.sig == sig].tolist(),
                     np.flatnonzero(codes.sig == sig).tolist(), strict=True))
    return np.array([where.get(int(codes.sat[r] * n_ep + ep[r]), -1) for r in rows])


def _epoch_jump(obs: pd.DataFrame, k: int) -> tuple[float, np.ndarray]:
    """The time tag of epoch ``k`` of the observation index, and the rows from it on."""
    ep, t_ep = epoch_index(obs["t_gps_s"])
    return float(t_ep[k]), ep >= k


def _picks(obs: pd.DataFrame, eph: pd.DataFrame, r: np.ndarray, iono: dict,
           n: int, seed: int) -> pd.DataFrame:
    """``n`` random L1 intervals that the clean TDCP solution uses (so visible)."""
    base = velocity_tdcp(obs, eph, r, iono=iono)
    used = base.residuals[base.residuals["used"]]
    rng = np.random.default_rng(seed)
    return used.iloc[rng.choice(len(used), n, replace=False)]


def _detected(obs: pd.DataFrame, eph: pd.DataFrame, r: np.ndarray, iono: dict,
              rows: np.ndarray, cfg: VelocityConfig | None = None) -> np.ndarray:
    cfg = cfg or VelocityConfig()
    slips = detect_slips(obs, cfg.slips) if cfg.slips is not None else None
    res = velocity_tdcp(obs, eph, r, cfg, iono=iono, slips=slips)
    excl = res.residuals.set_index("row")["excluded"].reindex(rows).fillna(False)
    flagged = slips.slip[rows] if slips is not None else np.zeros(rows.size, dtype=bool)
    v = res.v_n_mps[res.ok]
    assert np.sqrt(np.mean(v**2, axis=0)).max() < 5e-3  # the velocity survives the slips
    return flagged | excl.to_numpy(dtype=bool)


@pytest.mark.parametrize("n_cyc", [1, 10, -1])
def test_injected_slips_all_detected_nya1(n_cyc: int) -> None:
    obs, eph, iono = nya1()
    obs = without_lli(obs)
    picks = _picks(obs, eph, NYA1_R_E_M, iono, 30, seed=n_cyc + 100)
    bad = _inject(obs, picks["row"].to_numpy(), n_cyc)
    det = _detected(bad, eph, NYA1_R_E_M, iono, picks["row"].to_numpy())
    assert det.all(), picks[~det]


@pytest.mark.parametrize("n_cyc", [1, 10])
def test_injected_slips_all_detected_3040_without_doppler(n_cyc: int) -> None:
    obs, eph, iono = s3040()
    assert obs["dop_hz"].isna().all()
    obs = without_lli(obs)
    picks = _picks(obs, eph, R3040_E_M, iono, 30, seed=n_cyc)
    bad = _inject(obs, picks["row"].to_numpy(), n_cyc)
    det = _detected(bad, eph, R3040_E_M, iono, picks["row"].to_numpy())
    assert det.all(), picks[~det]


@pytest.mark.parametrize("n_cyc", [1, 10])
def test_tdcp_residual_test_alone(n_cyc: int) -> None:
    # Without the observation tests: every 10-cycle slip, and every 1-cycle slip above
    # 30° elevation (a low satellite's σ is several cm at 30 s; the GF test covers it).
    obs, eph, iono = nya1()
    obs = without_lli(obs)
    picks = _picks(obs, eph, NYA1_R_E_M, iono, 60, seed=1).drop_duplicates("t1_gps_s")
    picks = picks.head(30)  # one slip per epoch
    bad = _inject(obs, picks["row"].to_numpy(), n_cyc)
    det = _detected(bad, eph, NYA1_R_E_M, iono, picks["row"].to_numpy(),
                    VelocityConfig(slips=None))
    high = picks["el_rad"].to_numpy() > np.deg2rad(30.0)
    assert high.sum() >= 10
    assert det[high].all()
    assert det.mean() >= (1.0 if n_cyc == 10 else 0.85)


def test_each_observation_test_on_its_own() -> None:
    obs, eph, iono = nya1()
    obs = without_lli(obs)
    picks = _picks(obs, eph, NYA1_R_E_M, iono, 30, seed=3)
    rows = picks["row"].to_numpy()
    bad = _inject(obs, rows, 10)
    dop = detect_slips(bad, SlipConfig(geometry_free=False))
    # Doppler at 30 s: 10 cycles (1.9 m) stand out except on noisy low satellites
    high = picks["el_rad"].to_numpy() > np.deg2rad(20.0)
    hit = (dop.reasons[rows] & SlipReason.DOPPLER) != 0
    assert hit[high].all() and hit.mean() > 0.9
    bad1 = _inject(obs, rows, 1)
    gf = detect_slips(bad1, SlipConfig(doppler=False))
    assert ((gf.reasons[rows] & SlipReason.GEOMETRY_FREE) != 0).all()


def test_geometry_free_blames_the_signal_that_slipped() -> None:
    obs, eph, iono = nya1()
    obs = without_lli(obs)
    picks = _picks(obs, eph, NYA1_R_E_M, iono, 10, seed=5)
    rows_l2 = _partner_rows(obs, picks["row"].to_numpy(), "2W")
    assert (rows_l2 >= 0).all()
    bad = _inject(obs, rows_l2, 1)
    res = detect_slips(bad, SlipConfig(doppler=False))
    assert res.slip[rows_l2].all()
    # L1 of the same epochs is clean where the satellite has another partner signal
    # (2X or 5X) to tell which one slipped; with L2W alone both are flagged.
    ep, _ = epoch_index(obs["t_gps_s"])
    codes = signal_codes(obs)
    pair = (codes.sat * (int(ep.max()) + 1) + ep)[obs["cp_cyc"].notna().to_numpy()]
    n_pair = dict(zip(*np.unique(pair, return_counts=True), strict=True))
    rows = picks["row"].to_numpy()
    several = np.array([n_pair[codes.sat[r] * (int(ep.max()) + 1) + ep[r]] for r in rows]) >= 3
    assert several.sum() >= 5
    assert not res.slip[picks["row"].to_numpy()[several]].any()


def test_few_false_alarms_on_clean_data() -> None:
    obs, _, _ = nya1()
    res = detect_slips(without_lli(obs))
    assert res.tested.sum() > 4000
    assert res.slip.sum() / res.tested.sum() < 0.02
    assert len(res.clock_jumps) == 0


def _jump(obs: pd.DataFrame, m: np.ndarray, code: bool, phase: bool) -> pd.DataFrame:
    """A receiver clock jump of 1 ms in the rows ``m`` (code, phase or both)."""
    out = obs.copy()
    if code:
        out.loc[m, "pr_m"] += LIGHT_MS_M
    if phase:
        out.loc[m, "cp_cyc"] += LIGHT_MS_M * out.loc[m, "freq_hz"] / C_MPS
    return out


def test_clock_jump_with_doppler_detected_repaired_and_harmless() -> None:
    obs, eph, iono = nya1()
    t_jump, after = _epoch_jump(obs, 50)
    base = velocity_tdcp(obs, eph, NYA1_R_E_M, iono=iono)
    for code, phase in ((True, True), (True, False), (False, True)):
        bad = _jump(obs, after, code, phase)
        jumps = detect_clock_jumps(bad)
        assert len(jumps) == 1
        assert jumps["t_gps_s"].iloc[0] == pytest.approx(t_jump)
        assert (jumps["code_jump_ms"].iloc[0], jumps["phase_jump_ms"].iloc[0]) == (code, phase)
        fixed = repair_clock_jumps(bad, jumps)
        assert np.nanmax(np.abs(fixed["pr_m"] - obs["pr_m"])) < 1e-6
        assert np.nanmax(np.abs(fixed["cp_cyc"] - obs["cp_cyc"])) < 1e-5
        slips = detect_slips(bad)
        assert slips.slip.sum() == base.slips.slip.sum()  # no slip storm
        res = velocity_tdcp(bad, eph, NYA1_R_E_M, iono=iono, slips=slips)
        assert np.array_equal(res.ok, base.ok)
        assert np.nanmax(np.abs(res.v_n_mps - base.v_n_mps)) < 1e-3


def test_clock_jump_without_doppler_is_absorbed_by_tdcp() -> None:
    obs, eph, iono = s3040()
    t_jump, after = _epoch_jump(obs, 50)
    base = velocity_tdcp(obs, eph, R3040_E_M, iono=iono)
    bad = _jump(obs, after, True, True)
    assert len(detect_clock_jumps(bad)) == 0  # invisible without Doppler
    res = velocity_tdcp(bad, eph, R3040_E_M, iono=iono)
    i = np.flatnonzero(res.clock_jump_ms)
    assert i.size == 1 and res.t1_gps_s[i[0]] == pytest.approx(t_jump)
    assert np.nanmax(np.abs(res.v_n_mps - base.v_n_mps)) < 1e-3
    code_only = detect_clock_jumps(_jump(obs, after, True, False))
    assert code_only["code_jump_ms"].tolist() == [1]
