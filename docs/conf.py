"""Sphinx configuration of nldob's API reference.

Build: ``pip install ".[docs]"`` then ``sphinx-build -W -b html docs docs/_build/html``
(warnings are errors). The reference is generated from the Google-style
docstrings (autodoc + napoleon); math is rendered in the browser by MathJax,
so the build needs no network. The guides (``docs/*.md``) are rendered by
MyST (``myst-parser``, in the ``docs`` extra) and listed in the index's toctree.
The optional dependencies (the ``batch`` and ``validate`` extras) are mocked
where they are not installed, so that the ``docs`` extra alone builds the reference.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent / "src"))  # document this checkout, installed or not

import nldob  # noqa: E402

project = "nldob"
author = "nldob developers"
copyright = "nldob developers, BSD-3-Clause"  # noqa: A001
release = nldob.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
# The guides' links to a section (guide.md#a-heading) resolve to MyST's anchors of headings to this depth.
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath"]
# The guides open with a level-2 heading (their title on GitHub, under the repository's name): that is fine.
suppress_warnings = ["myst.header"]
#: Imports of the optional extras (batch: Dask, pyarrow; validate: MuJoCo), mocked when not installed.
OPTIONAL_IMPORTS = ("dask", "distributed", "pyarrow", "mujoco")
autodoc_mock_imports = [name for name in OPTIONAL_IMPORTS if importlib.util.find_spec(name) is None]

napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True  # "Attributes:" as fields, so a property is not described twice
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_type_aliases = {
    "Vector": "nldob.typing.Vector",
    "Matrix": "nldob.typing.Matrix",
    "ArrayLike": "nldob.typing.ArrayLike",
    # imported only for type checking (matplotlib is imported when a figure is drawn): named here for autodoc
    "Figure": "matplotlib.figure.Figure",
    # where dask is mocked (not installed) the batch's hints are evaluated with these names
    "Client": "distributed.Client",
    "BatchSummary": "nldob.batch.summary.BatchSummary",
}

html_theme = "alabaster"
html_title = f"nldob {release}"
autosummary_generate = False  # the summary only links to the module pages, it writes no stub pages

#: Where ``api/nldob.rst`` wants the table of the public names.
PUBLIC_NAMES = ".. nldob-public-names::"


def public_names_table() -> str:
    """An autosummary of every name in ``nldob.__all__``, each linked to the module that defines it.

    Built from ``nldob.__all__`` and each object's ``__module__`` at build time, so the table cannot
    fall behind the package; every module is documented (once) on the other API pages.
    """
    lines = [".. currentmodule:: None", "", ".. autosummary::", ""]
    for name in nldob.__all__:
        value = getattr(nldob, name)
        module = getattr(value, "__module__", None)
        if not isinstance(module, str) or not module.startswith("nldob") or isinstance(value, str):
            continue  # data such as __version__, listed in the page's text
        lines.append(f"   ~{module}.{value.__qualname__}")
    return "\n".join(lines) + "\n"


def _expand_public_names(app: object, docname: str, source: list[str]) -> None:
    if PUBLIC_NAMES in source[0]:
        source[0] = source[0].replace(PUBLIC_NAMES, public_names_table())


def setup(app: object) -> dict[str, bool]:
    """Register the expansion of the public-names placeholder."""
    app.connect("source-read", _expand_public_names)  # type: ignore[attr-defined]
    return {"parallel_read_safe": True}
