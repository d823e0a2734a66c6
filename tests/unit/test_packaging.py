"""pyproject.toml asks for a build backend that understands what it declares."""

from __future__ import annotations

import tomllib
from pathlib import Path

from packaging.requirements import Requirement

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def build_requirements() -> dict[str, Requirement]:
    doc = tomllib.loads(PYPROJECT.read_text())
    reqs = [Requirement(r) for r in doc["build-system"]["requires"]]
    return {r.name: r for r in reqs}


def test_the_spdx_license_string_has_a_setuptools_that_reads_it() -> None:
    doc = tomllib.loads(PYPROJECT.read_text())
    assert isinstance(doc["project"]["license"], str)  # PEP 639 SPDX expression form
    assert doc["build-system"]["build-backend"] == "setuptools.build_meta"
    reqs = build_requirements()
    # setuptools reads `license = "..."` from 77.0.0 on, with good errors from 77.0.3;
    # older ones (e.g. 65.5 with --no-build-isolation) fail on it
    spec = reqs["setuptools"].specifier
    for old in ("65.5.0", "69.0.0", "76.1.0", "77.0.2"):
        assert not spec.contains(old), old
    assert spec.contains("77.0.3") and spec.contains("80.9.0")
    # setuptools validates the expression with packaging.licenses (packaging 24.2 on)
    assert not reqs["packaging"].specifier.contains("24.1")
    assert reqs["packaging"].specifier.contains("24.2")
