"""`mavpost demo` runs the main job on the bundled sample flight and writes its results."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli
from mavpost.formats.rinex import read_obs
from mavpost.formats.solution_csv import read_solution_csv
from mavpost.sample_data import sample_data_dir


def test_demo_writes_solutions_comparison_and_report(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    res = CliRunner().invoke(cli, ["demo", str(out), "--estimator", "gnss", "--progress"])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    # ends with the Table-1 numbers and the report's path
    assert lines[-1] == f"report: {out / 'report.html'}"
    assert any(ln.startswith("Position north RMS [m]") for ln in lines)
    assert any("without a position, point compared: antenna" in ln for ln in lines)
    assert "[1/" in res.output  # progress
    sol = read_solution_csv(out / "gnss_solution.csv")
    t = sol.table["t_gps_s"].to_numpy()
    # one row per observation epoch of the sample flight's RINEX file (4 Hz)
    epochs = read_obs(sample_data_dir() / "flight.obs").gnss_epochs
    assert epochs is not None
    np.testing.assert_allclose(t, epochs["t_gps_s"].to_numpy(), atol=1e-6)
    assert np.allclose(np.diff(t).min(), 0.25)
    summary = json.loads((out / "demo_summary.json").read_text())
    comp = json.loads((out / "compare.json").read_text())
    assert summary["comparison"] == comp
    g = comp["solutions"][0]
    assert g["name"] == "gnss" and g["point_compared"] == "antenna"
    n_pos = summary["solutions"]["gnss"]["epochs"] - summary["solutions"]["gnss"][
        "epochs_without_position"]
    assert g["position_m"]["north"]["n"] == n_pos == g["epochs_compared"]
    # no attitude: no empty entries
    assert "attitude_deg" not in g
    # single-frequency SPP with 30 % of the ionosphere unmodelled: metres, not tens
    assert g["position_m"]["north"]["p50"] < 5 and g["position_m"]["east"]["p50"] < 5
    assert g["position_m"]["down"]["p50"] < 10
    # TDCP velocities: centimetres per second
    for axis in ("north", "east", "down"):
        assert g["velocity_mps"][axis]["p50"] < 0.05
    text = (out / "report.html").read_text()
    assert '<table class="table1">' in text and 'id="fig-sky-plot"' in text
    assert not any(p.name.endswith(".tmp") or p.name.startswith(".") for p in out.iterdir())


def test_demo_names_the_estimators_it_knows(tmp_path: Path) -> None:
    res = CliRunner().invoke(cli, ["demo", str(tmp_path / "d"), "--estimator", "kalman"])
    assert res.exit_code == 2
    assert "unknown estimator kalman: choose from tdcp17, tdcp20, smoother, gnss" in res.output
    assert not (tmp_path / "d").exists()


def test_the_sample_flight_is_found_where_pip_installs_it(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """A plain (not editable) install has no source tree beside the package: the sample
    flight is then under <prefix>/share/mavpost/sample_data (pyproject data-files)."""
    import sys

    import mavpost.sample_data as sd
    from mavpost.errors import DataError

    monkeypatch.delenv("MAVPOST_SAMPLE_DATA", raising=False)
    monkeypatch.setattr(sd, "__file__", str(tmp_path / "site" / "mavpost" / "sample_data.py"))
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "venv"))
    with pytest.raises(DataError, match="share/mavpost/sample_data"):
        sd.sample_data_dir()
    inst = tmp_path / "venv" / "share" / "mavpost" / "sample_data"
    inst.mkdir(parents=True)
    (inst / "flight.mcap").write_bytes(b"")
    assert sd.sample_data_dir() == inst
