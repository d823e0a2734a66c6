"""Filter profile: datasheet figures from the log or a TOML file, units, errors."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from mavpost.errors import ConfigError
from mavpost.fusion.config import load_config
from mavpost.gnss.config import GnssModelConfig

SPECS = {"imu.gyro_noise_dps_rthz": 0.1, "imu.acc_noise_ug_rthz": 150.0,
         "imu.gyro_bias_dps": 0.2, "imu.acc_bias_mg": 20.0, "imu.gyro_gm_sigma_dps": 0.01,
         "imu.gyro_gm_tau_s": 100.0, "imu.acc_gm_sigma_mg": 0.5, "imu.acc_gm_tau_s": 300.0,
         "imu.gyro_temp_coeff_dps_per_degc": 0.01, "imu.acc_temp_coeff_mg_per_degc": 0.2,
         "gnss.code_sigma_zenith_m": 1.0, "gnss.phase_sigma_m": 0.003,
         # environment figures a log may carry: never read
         "gnss.code_mp_sigma_m": 99.0, "gnss.iono_klobuchar_scale": 9.0}


def test_log_datasheet_in_si_units() -> None:
    c = load_config("tdcp20", SPECS)
    assert c.gyro_noise_rps_rthz == pytest.approx(math.radians(0.1))
    assert c.acc_noise_mps2_rthz == pytest.approx(150e-6 * 9.80665)
    assert c.acc_bias_mps2 == pytest.approx(0.02 * 9.80665)
    assert c.code_multipath_sigma_m == 1.0  # the profile default, not the log's 99
    assert c.n_states == 20 and load_config("tdcp17", SPECS).n_states == 17


def test_toml_overrides_and_unknown_keys(tmp_path: Path) -> None:
    p = tmp_path / "imu.toml"
    p.write_text("[imu]\ngyro_noise_dps_rthz = 0.05\n[filter]\ncode_multipath_sigma_m = 2.0\n")
    c = load_config("tdcp20", SPECS, p)
    assert c.gyro_noise_rps_rthz == pytest.approx(math.radians(0.05))
    assert c.code_multipath_sigma_m == 2.0
    p.write_text("[imu]\ngyro_noise = 0.05\n")
    with pytest.raises(ConfigError, match=r"unknown key imu\.gyro_noise"):
        load_config("tdcp20", SPECS, p)
    p.write_text("[receiver]\nx = 1\n")
    with pytest.raises(ConfigError, match="unknown section"):
        load_config("tdcp20", SPECS, p)
    p.write_text("[imu]\ngyro_noise_dps_rthz = 'high'\n")
    with pytest.raises(ConfigError, match="not a number"):
        load_config("tdcp20", SPECS, p)
    p.write_text("[imu\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config("tdcp20", SPECS, p)


def test_missing_datasheet_figures_are_named() -> None:
    specs = {k: v for k, v in SPECS.items() if k != "imu.gyro_bias_dps"}
    with pytest.raises(ConfigError, match=r"imu\.gyro_bias_dps"):
        load_config("tdcp20", specs)
    with pytest.raises(ConfigError, match="not known"):
        load_config("eskf", SPECS)


def test_range_bias_keys(tmp_path: Path) -> None:
    c = load_config("tdcp20", SPECS)
    assert c.code_multipath_from_log and c.orbit_error_tau_s == 7200.0
    assert c.iono_residual_tau_s == 1800.0
    assert c.iono_common_share == c.gnss.iono_common_share == GnssModelConfig().iono_common_share
    p = tmp_path / "f.toml"
    # giving the multipath σ means using it: the log's estimate is then not taken
    p.write_text("[filter]\ncode_multipath_sigma_m = 2.0\niono_residual_tau_s = 900\n")
    c = load_config("tdcp20", SPECS, p)
    assert not c.code_multipath_from_log and c.iono_residual_tau_s == 900.0
    p.write_text("[filter]\ncode_multipath_sigma_m = 2.0\ncode_multipath_from_log = true\n")
    assert load_config("tdcp20", SPECS, p).code_multipath_from_log
    p.write_text("[filter]\ncode_multipath_from_log = 1\n")
    with pytest.raises(ConfigError, match="true or false"):
        load_config("tdcp20", SPECS, p)
    p.write_text("[gnss]\niono_common_share = 1.5\n")
    with pytest.raises(ConfigError, match="between 0 and 1"):
        load_config("tdcp20", SPECS, p)
    p.write_text("[gnss]\niono_common_share = 0.25\n")
    c = load_config("tdcp20", SPECS, p)
    assert c.gnss.iono_common_share == 0.25 and c.iono_common_share == 0.25
    p.write_text("[filter]\niono_common_share = 0.25\n")
    with pytest.raises(ConfigError, match=r"move it into the \[gnss\] section"):
        load_config("tdcp20", SPECS, p)
    p.write_text("[filter]\norbit_error_tau_s = 0\n")
    with pytest.raises(ConfigError, match="positive number of seconds"):
        load_config("tdcp20", SPECS, p)
