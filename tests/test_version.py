"""The version lives in one place: ``aero_env.__version__`` (pyproject reads it)."""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
from pathlib import Path

import pytest

import aero_env

ROOT = Path(__file__).resolve().parent.parent


def test_pyproject_reads_the_package_version():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in project["project"], "pyproject.toml must not repeat the version"
    assert "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "aero_env.__version__"}


def test_version_is_pep440_and_in_the_changelog():
    assert re.fullmatch(r"\d+\.\d+\.\d+((a|b|rc)\d+)?(\.dev\d+)?", aero_env.__version__)
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert f"## [{aero_env.__version__}]" in changelog


def test_installed_metadata_agrees():
    try:
        installed = importlib.metadata.version("aero-env")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("aero-env is not installed (source checkout on PYTHONPATH)")
    assert installed == aero_env.__version__
