"""The API reference covers the package: every public module has an automodule directive, every guide a link.

Sphinx itself (the ``docs`` extra) builds the pages in CI with warnings as errors; these checks need no
Sphinx, so that a new module or guide left out of docs/ fails the ordinary test suite.
"""

from __future__ import annotations

import pkgutil
import re
from pathlib import Path

import nldob

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _documented_modules() -> list[str]:
    pages = sorted((DOCS / "api").glob("*.rst"))
    return [name for page in pages for name in re.findall(r"^\.\. automodule:: (\S+)", page.read_text(), re.M)]


def _public_modules() -> set[str]:
    names = {"nldob"}
    for module in pkgutil.walk_packages(nldob.__path__, "nldob."):
        if not any(part.startswith("_") for part in module.name.split(".")):
            names.add(module.name)
    return names


def test_every_public_module_documented_once():
    """The automodule directives name each public module of nldob exactly once, and nothing else."""
    documented = _documented_modules()
    assert sorted(documented) == sorted(set(documented)), "a module is documented twice"
    assert set(documented) == _public_modules()


def test_every_public_name_has_a_documented_home():
    """Each object in nldob.__all__ is defined in a module the reference documents (the summary links there)."""
    documented = set(_documented_modules())
    homes = {name: getattr(getattr(nldob, name), "__module__", "nldob") for name in nldob.__all__}
    homes = {name: home for name, home in homes.items() if not isinstance(getattr(nldob, name), str)}
    assert {name: home for name, home in homes.items() if home not in documented} == {}


def test_index_links_every_guide():
    """docs/index.rst's Guides toctree lists every Markdown guide in docs/ (rendered by MyST), and only those."""
    index = (DOCS / "index.rst").read_text()
    guides = index.split(":caption: Guides", 1)[1].split("\n\n", 2)[1]
    listed = {line.strip() + ".md" for line in guides.splitlines() if line.strip()}
    assert listed == {path.name for path in DOCS.glob("*.md")}
