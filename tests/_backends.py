"""The observers' backends to test: Python always, the compiled kernels when installed for this ``pin``.

``BACKENDS`` is a parametrize list: ``"compiled"`` is skipped with the reason when the kernels are
not usable (``pip install ./kernels``), so without them the suite costs what it did. With
``NLDOB_REQUIRE_KERNELS=1`` (CI, after building them) their absence is an error instead of a skip.
"""

from __future__ import annotations

import os

import pytest

from nldob.observers import backends

#: Why the compiled kernels cannot run here ("" when they can).
MISSING = backends.unavailable_reason()
if MISSING and os.environ.get("NLDOB_REQUIRE_KERNELS") == "1":
    raise RuntimeError(f"NLDOB_REQUIRE_KERNELS=1 but the compiled kernels cannot run: {MISSING}")
#: Skips a test when the compiled kernels are not usable, with the reason.
needs_compiled = pytest.mark.skipif(bool(MISSING), reason=f"compiled kernels: {MISSING} (pip install ./kernels)")
#: Parametrize values of ``backend``.
BACKENDS = ["python", pytest.param("compiled", marks=needs_compiled)]
