"""The filter's alignment velocities come from a span of the log, not all of it: the
velocities it computes must be the whole log's, bit for bit, on every epoch it holds,
and it must hold the epochs the alignment reads (the heading epoch outside outages)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavpost.formats.registry import open_log
from mavpost.fusion import filter as flt
from mavpost.fusion.config import load_config
from mavpost.gnss.pipeline import GnssConfig, velocity_at_epochs
from mavpost.gnss.spp import SppConfig
from mavpost.gnss.tdcp import velocity_tdcp

SAMPLE = Path(__file__).resolve().parents[3] / "sample_data"


@pytest.fixture(scope="module")
def prepared():  # type: ignore[no-untyped-def]
    log = open_log([SAMPLE / "flight.mcap", SAMPLE / "flight.obs", SAMPLE / "flight.nav"],
                   {"mcap": {"skip": ("reference", "laser")}})
    cfg = load_config("tdcp20", log.meta.sensor_specs, None)
    pos = flt._gnss_spp(log, cfg)
    vcfg = GnssConfig(spp=SppConfig(model=cfg.gnss)).velocity_config()
    vel = velocity_tdcp(log.gnss_obs, log.ephemeris, pos.r_e_m, vcfg, iono=log.iono,
                        t_pos_gps_s=pos.t_gps_s)
    v_all, _, drift_all, _ = velocity_at_epochs(vel, pos.t_gps_s)
    return log, cfg, pos, v_all, drift_all


@pytest.mark.parametrize("outage_s", [None, (0.0, 300.0)])
def test_span_velocities_are_the_whole_logs(prepared, outage_s):  # type: ignore[no-untyped-def]
    log, cfg, pos, v_all, drift_all = prepared
    t = pos.t_gps_s
    t_imu0 = float(log.imu["t_gps_s"].iloc[0])
    windows = [] if outage_s is None else [(t[0] + outage_s[0], t[0] + outage_s[1])]
    gi = flt._gnss_init(log, cfg, pos, t_imu0, t, windows)
    held = np.flatnonzero(np.isfinite(gi.v_n[:, 0]))
    assert held.size > 0
    k = held[-1] + 1
    assert k < t.size, "the velocities of the whole log were computed"
    np.testing.assert_array_equal(gi.v_n[:k], v_all[:k])
    np.testing.assert_array_equal(gi.drift_mps[:k], drift_all[:k])
    assert np.all(np.isnan(gi.v_n[k:]))
    # the heading epoch (first fast epoch with a position outside the outage) is held
    speed = np.hypot(v_all[:, 0], v_all[:, 1])
    fast = (speed > cfg.heading_speed_mps) & np.all(np.isfinite(pos.r_e_m), axis=1)
    if windows:
        fast &= ~((t >= windows[0][0]) & (t < windows[0][1]))
    first = int(np.flatnonzero(fast)[0])
    assert first < k - 4
    if windows:
        assert t[first] >= windows[0][1]
