"""The command-line shell: version, help, the error boundary and --debug."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from mavpost import __version__
from mavpost.cli.main import cli


def test_version_and_help() -> None:
    r = CliRunner().invoke(cli, ["--version"])
    assert r.exit_code == 0 and __version__ in r.output
    r = CliRunner().invoke(cli, ["--help"])
    assert r.exit_code == 0
    for group in ("process", "compare", "report", "plan", "simulate", "inspect", "demo"):
        assert group in r.output


def test_error_is_one_line_and_debug_shows_the_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "garbage.bin"
    bad.write_bytes(b"\x00\x01 not a log at all\n" * 10)
    r = CliRunner().invoke(cli, ["inspect", str(bad)])
    assert r.exit_code != 0
    lines = [ln for ln in r.output.splitlines() if ln]
    assert len(lines) == 1 and lines[0].startswith("mavpost: error: ") and str(bad) in lines[0]
    r = CliRunner().invoke(cli, ["--debug", "inspect", str(bad)])
    assert r.exception is not None and r.exit_code != 0


def test_python_dash_m_runs_the_cli() -> None:
    p = subprocess.run([sys.executable, "-m", "mavpost", "--version"], capture_output=True,
                       text=True, check=False, timeout=60)
    assert p.returncode == 0 and __version__ in p.stdout
