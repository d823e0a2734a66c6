"""Help texts and the README speak the user's language: no internal plan names, no
Python code as advice."""

from __future__ import annotations

import re
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from mavpost.cli.main import cli

PLAN_NAMES = re.compile(r"the [a-z -]+ issue|issue [0-9]+|issue-[0-9]+", re.IGNORECASE)
PYTHON_ADVICE = re.compile(r"\b[A-Z][A-Za-z]+Config\(|\w+=['\"]\w+['\"]\)")
README = Path(__file__).resolve().parents[2] / "README.md"


def every_command(group: click.Group, prefix: tuple[str, ...] = ()):
    yield prefix
    for name, cmd in group.commands.items():
        if isinstance(cmd, click.Group):
            yield from every_command(cmd, (*prefix, name))
        else:
            yield (*prefix, name)


@pytest.mark.parametrize("argv", list(every_command(cli)), ids=" ".join)
def test_help_has_no_plan_names_or_code(argv: tuple[str, ...]) -> None:
    r = CliRunner().invoke(cli, [*argv, "--help"])
    assert r.exit_code == 0, r.output
    assert not PLAN_NAMES.search(r.output), r.output
    assert not PYTHON_ADVICE.search(r.output), r.output


def test_readme_has_no_plan_names() -> None:
    text = README.read_text()
    assert not PLAN_NAMES.search(text), PLAN_NAMES.search(text)


def test_readme_examples_write_into_a_scratch_folder() -> None:
    """No example writes into the clone (or wherever the reader happens to be)."""
    blocks = re.findall(r"```bash\n(.*?)```", README.read_text(), flags=re.S)
    lines = [ln for b in blocks for ln in b.splitlines() if ln.startswith("mavpost ")]
    outputs = [m.group(1) for ln in lines for m in re.finditer(r"(?:-o|flight) (\S+)", ln)]
    assert outputs, lines
    for out in outputs:
        assert out.startswith('"$scratch/'), out
    assert any("scratch=$(mktemp -d)" in b for b in blocks)
