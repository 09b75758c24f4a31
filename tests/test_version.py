"""The version: nldob.__version__ from the package metadata, a clear fallback without it, ``nldob --version``."""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import pytest

import nldob
from nldob import _version
from nldob.apps import cli

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def test_version_is_the_installed_metadata():
    """With nldob installed, __version__ is what importlib.metadata reads for the distribution."""
    try:
        expected = importlib.metadata.version("nldob")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("nldob is not installed here (a bare source checkout)")
    assert nldob.__version__ == expected


def test_without_metadata_the_version_says_so(monkeypatch):
    """A checkout without metadata gets 0+unknown (PEP 440, below every release) and --version says why."""

    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", missing)
    assert _version.installed_version() == "0+unknown"
    monkeypatch.setattr(nldob, "__version__", _version.installed_version())
    assert "no package metadata" in cli.version_text() and "pip install -e ." in cli.version_text()


def test_version_option(capsys):
    """`nldob --version` prints the version and exits 0 (argparse's version action)."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == cli.version_text()


def test_project_metadata():
    """pyproject.toml declares a PEP 440 release version and puts docs/ in the source distribution."""
    tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from Python 3.11")
    project = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))
    assert re.fullmatch(r"\d+\.\d+\.\d+", project["project"]["version"])
    assert "docs" in project["tool"]["hatch"]["build"]["targets"]["sdist"]["include"]


def test_the_fast_extra_builds_this_trees_kernels():
    """`pip install ".[fast]"` installs the package kernels/ of the tree being built, and the sdist carries it.

    The extra is a direct reference through hatchling's ``{root:uri}`` (the tree's absolute file URL), which
    needs ``allow-direct-references``; it must name the project kernels/pyproject.toml declares, or pip would
    refuse the install (the name of a direct reference is checked against the built package's). .ci/run
    installs the extra itself, so the install is exercised there.
    """
    tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from Python 3.11")
    project = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))
    kernels = tomllib.loads((PYPROJECT.parent / "kernels" / "pyproject.toml").read_text(encoding="utf-8"))
    assert project["project"]["optional-dependencies"]["fast"] == [
        f"{kernels['project']['name']} @ {{root:uri}}/kernels"
    ]
    assert project["tool"]["hatch"]["metadata"]["allow-direct-references"] is True
    assert "kernels" in project["tool"]["hatch"]["build"]["targets"]["sdist"]["include"]
