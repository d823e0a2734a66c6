"""``mavpost simulate flight`` end to end on a short flight: files, reproducibility, seeds,
the configuration echo, the figure, and errors that name the key and the file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.fileio import jsonable
from mavpost.formats.mcap import read_mcap
from mavpost.formats.rinex import read_obs
from mavpost.sim.config import config_to_dict, load_config

SHORT = """\
[profile]
rate_hz = 200.0
static_s = 10.0
takeoff_climb_s = 40.0
large_turns_end_s = 110.0
tight_turns_s = 40.0
accel_decel_s = 30.0
s_turns_s = 30.0
final_s = 10.0
[world]
moving_cross_time_s = 150.0
n_trees = 2
[gnss]
code_sigma_zenith_m = 2.0
"""
FILES = ("flight.mcap", "flight.obs", "flight.nav", "reference.csv", "truth.npz",
         "truth.json", "config.toml")


def simulate(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(cli, ["simulate", "flight", *args])
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def short_cfg(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("cfg") / "short.toml"
    p.write_text(SHORT)
    return p


@pytest.fixture(scope="module")
def runs(short_cfg: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = {}
    for name, seed in (("a", "7"), ("b", "7"), ("c", "8")):
        d = tmp_path_factory.mktemp(name)
        args = [str(d / "out"), "--seed", seed, "--config", str(short_cfg), "--no-progress"]
        if name == "a":
            args += ["--figure", str(d / "fig.png")]
        code, stdout, stderr = simulate(*args)
        assert code == 0, stderr
        for f in FILES:
            assert f"{f}  (" in stdout
        out[name] = d
    return out


def test_writes_every_file_and_the_figure(runs: dict[str, Path]):
    d = runs["a"] / "out"
    for f in FILES:
        assert (d / f).stat().st_size > 0
    assert not list(d.glob(".*"))                      # no temporary files left
    assert (runs["a"] / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    log, _ = read_mcap(d / "flight.mcap")
    assert log.imu is not None and log.laser is not None and log.reference is not None
    assert log.imu["temp_degc"].notna().all()
    assert log.meta.lever_arm_ba_b_m == (0.1, 0.0, -0.15)
    assert log.meta.C_br is not None and log.meta.sensor_specs["imu.gyro_noise_dps_rthz"] == 0.1
    assert "simulation" not in log.meta.extra         # the seed is in the truth only
    assert json.loads((d / "truth.json").read_text())["seed"] == 7
    obs = read_obs(d / "flight.obs").gnss_obs
    assert obs is not None and set(obs["signal"]) == {"1C"}


def test_same_seed_gives_identical_bytes_another_seed_other_noise(runs: dict[str, Path]):
    a, b, c = (runs[k] / "out" for k in "abc")
    for f in FILES:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    assert (a / "flight.obs").read_bytes() != (c / "flight.obs").read_bytes()
    # nothing of the machine or the moment leaks into the files
    for f in FILES:
        text = (a / f).read_bytes()
        assert str(a).encode() not in text and b"/tmp" not in text, f


def test_configuration_is_echoed_and_reloads(runs: dict[str, Path], short_cfg: Path):
    d = runs["a"] / "out"
    echoed = load_config(d / "config.toml")
    assert jsonable(config_to_dict(echoed)) == jsonable(config_to_dict(load_config(short_cfg)))
    assert echoed.gnss.code_sigma_zenith_m == 2.0 and echoed.profile.static_s == 10.0
    tj = json.loads((d / "truth.json").read_text())
    assert tj["config"]["gnss"]["code_sigma_zenith_m"] == 2.0 and tj["seed"] == 7
    assert "truth_npz" in tj and tj["world"]["moving"]
    with np.load(d / "truth.npz") as z:
        assert z["traj_t_gps_s"][0] == pytest.approx(echoed.profile.start_gps_s)


def test_unknown_key_is_one_line_naming_key_and_file(tmp_path: Path):
    p = tmp_path / "typo.toml"
    p.write_text("[laser]\nmax_range = 500.0\n")
    code, out, err = simulate(str(tmp_path / "out"), "--config", str(p))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "typo.toml" in lines[0] and "laser.max_range" in lines[0]
    assert "Traceback" not in out + err
    assert not (tmp_path / "out").exists()


def test_missing_navigation_file_says_what_to_do(tmp_path: Path):
    p = tmp_path / "nav.toml"
    p.write_text('[gnss]\nnav_path = "no/such/file.rnx"\n')
    code, _, err = simulate(str(tmp_path / "out"), "--config", str(p), "--no-progress")
    assert code == 2 and "gnss.nav_path" in err and "no/such/file.rnx" in err
