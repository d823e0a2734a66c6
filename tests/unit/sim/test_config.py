"""SimConfig: spec defaults, TOML overrides, error messages, round trip."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from mavpost.errors import ConfigError
from mavpost.geo.time import gps_seconds
from mavpost.sim.config import (
    SAMPLE_START_GPS_S,
    SimConfig,
    config_from_dict,
    config_to_dict,
    config_to_toml,
    load_config,
)


def test_defaults_are_the_spec_figures():
    c = SimConfig()
    assert c.profile.start_gps_s == SAMPLE_START_GPS_S == gps_seconds(2024, 5, 3, 13, 34)
    assert c.gnss.lever_arm_ba_b_m == (0.10, 0.00, -0.15)
    assert (c.gnss.rate_hz, c.gnss.code_sigma_zenith_m, c.gnss.phase_sigma_m) == (4.0, 1.0, 0.003)
    assert (c.gnss.code_mp_sigma_m, c.gnss.code_mp_tau_s) == (1.5, 30.0)
    assert (c.gnss.phase_mp_sigma_m, c.gnss.phase_mp_tau_s) == (0.005, 10.0)
    assert c.gnss.doppler_sigma_mps == 0.05 and c.gnss.lli_probability == 0.8
    assert c.gnss.slip_rate_per_s == pytest.approx(1 / 600)
    assert (c.gnss.elev_mask_antenna_deg, c.gnss.elev_mask_local_deg) == (10.0, 5.0)
    assert c.gnss.reacq_delay_s == 1.0 and c.gnss.iono_klobuchar_scale == 1.3
    assert c.gnss.tropo_scale == 1.05
    assert (c.gnss.sisre_sigma_m, c.gnss.sisre_tau_s) == (0.6, 3600.0)
    assert (c.gnss.cn0_fading_sigma_db, c.gnss.cn0_fading_tau_s, c.gnss.cn0_sigma_dbhz) == (
        2.0, 5.0, 0.5)
    assert c.gnss.phase_windup and c.gnss.forced_slips == ()
    assert (c.imu.temp_noise_degc, c.imu.temp_resolution_degc) == (0.1, 0.0625)
    assert (c.clock.bias_init_max_s, c.clock.freq_offset_max) == (1e-3, 1e-7)
    assert (c.clock.h0, c.clock.h_minus2, c.clock.steer_step_s) == (2e-19, 2e-20, 1e-3)
    assert (c.reference.rate_hz, c.reference.pos_sigma_m, c.reference.vel_sigma_mps) == (
        50.0, 0.02, 0.01)
    assert (c.reference.roll_pitch_sigma_deg, c.reference.yaw_sigma_deg) == (0.02, 0.05)
    assert c.reference.boresight_deg == (0.1, -0.1, 0.3)
    assert (c.laser.rate_hz, c.laser.fov_half_deg, c.laser.step_deg) == (10.0, 45.0, 1.0)
    assert (c.laser.max_range_m, c.laser.range_sigma_m) == (730.0, 0.1)
    assert c.imu.rate_hz == 100.0


def test_toml_overrides_a_subset(tmp_path: Path):
    p = tmp_path / "my.toml"
    p.write_text('[gnss]\ncode_sigma_zenith_m = 2\nlever_arm_ba_b_m = [0.2, 0.0, -0.3]\n'
                 '[profile]\ntight_bank_deg = 45.0\n[clock]\nbias_init_s = 5e-4\n')
    c = load_config(p)
    assert c.gnss.code_sigma_zenith_m == 2.0 and isinstance(c.gnss.code_sigma_zenith_m, float)
    assert c.gnss.lever_arm_ba_b_m == (0.2, 0.0, -0.3)
    assert c.profile.tight_bank_deg == 45.0 and c.clock.bias_init_s == 5e-4
    assert c.gnss.phase_sigma_m == SimConfig().gnss.phase_sigma_m
    assert c.profile.start_gps_s == SAMPLE_START_GPS_S


@pytest.mark.parametrize(("text", "match"), [
    ("[gnss]\ncode_sigma = 2.0\n", r"bad\.toml: key 'gnss\.code_sigma': unknown key"),
    ("[gnns]\nx = 1\n", r"key 'gnns': unknown key; known keys in the top level"),
    ("[gnss]\nrate_hz = 'fast'\n", r"key 'gnss\.rate_hz': expected a number"),
    ("[gnss]\nlever_arm_ba_b_m = [1.0, 2.0]\n", r"gnss\.lever_arm_ba_b_m': expected an array of 3"),
    ("[world]\nn_masts = 2.5\n", r"world\.n_masts': expected an integer"),
    ("gnss = 3\n", r"key 'gnss': expected a table"),
    ("[gnss\n", r"bad\.toml: not valid TOML"),
    ("[gnss]\nrate_hz = -4.0\n", r"bad\.toml: gnss\.rate_hz must be > 0"),
    ("[gnss]\nlli_probability = 1.2\n", r"bad\.toml: gnss\.lli_probability must be within"),
    ("[laser]\nrange_sigma_m = -0.1\n", r"bad\.toml: laser\.range_sigma_m must be >= 0"),
    ("[imu]\nrate_hz = 0.0\n", r"bad\.toml: IMU rate_hz must be positive"),
    ("[output]\nmcap_compression = 'gzip'\n", r"bad\.toml: output\.mcap_compression"),
])
def test_bad_files_name_the_key_and_the_file(tmp_path: Path, text: str, match: str):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_config(p)


def test_full_config_round_trips_through_toml(tmp_path: Path):
    c = config_from_dict({"world": {"n_trees": 3}, "gnss": {"prns": [1, 2, 3]}})
    p = tmp_path / "all.toml"
    p.write_text(config_to_toml(c, "a header\nsecond line"))
    back = load_config(p)
    a, b = config_to_dict(c), config_to_dict(back)
    assert a.keys() == b.keys()
    for sec in a:
        for k, v in a[sec].items():
            w = b[sec][k]
            assert (isinstance(v, float) and math.isnan(v) and math.isnan(w)) or v == w, (sec, k)
    assert back.gnss.prns == (1, 2, 3) and back.world.n_trees == 3
    assert p.read_text().startswith("# a header\n# second line\n")


def test_config_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SimConfig().gnss.rate_hz = 1.0  # type: ignore[misc]
