"""The filter configuration embeds the one GNSS model configuration (``FilterConfig.gnss``)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.errors import ConfigError
from mavpost.fusion.config import FilterConfig, load_config
from mavpost.fusion.gnss_input import model_config
from mavpost.gnss.config import GnssModelConfig, systems_in

SPECS = {"imu.gyro_noise_dps_rthz": 0.1, "imu.acc_noise_ug_rthz": 150.0,
         "imu.gyro_bias_dps": 0.2, "imu.acc_bias_mg": 20.0, "imu.gyro_gm_sigma_dps": 0.01,
         "imu.gyro_gm_tau_s": 100.0, "imu.acc_gm_sigma_mg": 0.5, "imu.acc_gm_tau_s": 300.0,
         "imu.gyro_temp_coeff_dps_per_degc": 0.01, "imu.acc_temp_coeff_mg_per_degc": 0.2,
         "gnss.code_sigma_zenith_m": 1.2, "gnss.phase_sigma_m": 0.004}


def test_datasheet_noise_and_defaults_go_into_the_model() -> None:
    c = load_config("tdcp20", SPECS)
    g = c.gnss
    assert isinstance(g, GnssModelConfig) and model_config(c) is g
    assert g.systems == ("G",) and g.elev_mask_deg == 10.0 == c.elev_mask_deg
    assert (g.code_a_m, g.code_b_m) == (0.0, 1.2)
    assert (g.phase_a_m, g.phase_b_m) == (0.0, 0.004)
    assert g.doppler_a_mps == 0.0 and g.doppler_b_mps == 0.05  # no datasheet figure
    # the layer's other terms are the same as SPP's
    base = GnssModelConfig()
    assert (g.sisre_m, g.iono, g.tropo, g.signals) == (base.sisre_m, base.iono, base.tropo,
                                                      base.signals)
    json.dumps(c.echo())  # goes into the solution's sidecar


def test_command_line_beats_profile_beats_default(tmp_path: Path) -> None:
    p = tmp_path / "p.toml"
    p.write_text('[gnss]\nsystems = "E"\niono = "none"\n[filter]\nelev_mask_deg = 15.0\n')
    c = load_config("tdcp17", SPECS, p)
    assert (c.gnss.systems, c.gnss.iono, c.gnss.elev_mask_deg) == (("E",), "none", 15.0)
    c = load_config("tdcp17", SPECS, p, systems="G", elev_mask_deg=5.0, iono="klobuchar")
    assert (c.gnss.systems, c.gnss.iono, c.gnss.elev_mask_deg) == (("G",), "klobuchar", 5.0)
    p.write_text("[gnss]\nsystems = 1\n")
    with pytest.raises(ConfigError, match="not text"):
        load_config("tdcp17", SPECS, p)


def test_one_clock_filters_take_one_system() -> None:
    with pytest.raises(ConfigError, match="one receiver clock"):
        load_config("tdcp20", SPECS, systems="GE")
    with pytest.raises(ConfigError, match="one receiver clock"):
        FilterConfig(variant="doppler17", gnss=GnssModelConfig(systems=("G", "C")))
    with pytest.raises(ConfigError, match="elevation mask"):
        load_config("tdcp20", SPECS, elev_mask_deg=95.0)
    assert systems_in(["G01", "E11", "E12"], ("G", "E", "C")) == ("G", "E")


def test_cli_refuses_several_systems_for_the_filter_before_reading(tmp_path: Path) -> None:
    bad = tmp_path / "never_read.obs"
    bad.write_text("not a log\n")
    res = CliRunner().invoke(cli, ["process", "log", str(bad), "--filter", "tdcp20",
                                   "--systems", "GE", "-o", str(tmp_path / "s.csv")])
    assert res.exit_code == ConfigError.exit_code, res.output
    assert "one GNSS system" in res.stderr and "--systems G" in res.stderr
