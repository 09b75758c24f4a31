"""The observers' backends to test: Python always, the compiled kernels when installed for this ``pin``.

``BACKENDS`` is a parametrize list: ``"compiled"`` is skipped with the reason when the kernels are
not usable (``pip install ./kernels``), so without them the suite costs what it did. With
``NLDOB_REQUIRE_KERNELS=1`` (CI, after building them) their absence is an error instead of a skip.
"""

from __future__ import annotations

import itertools
import os

import numpy as np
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


def in_blocks(observer, Q, V, TAU, steps, cuts):
    """The observer's estimates of a log from a reset, by ``update_block`` in the blocks between ``cuts``.

    ``cuts``: the rows where a block ends and the next begins (``(1, 40)``: rows 0, 1-39, 40-end), so that
    uneven blocks, a block of one row and the block boundaries the carry must cross are all taken;
    ``steps[k]``: the step into row k (row 0's unused).
    """
    observer.reset()
    edges = [0, *cuts, len(Q)]
    return np.concatenate(
        [observer.update_block(Q[a:b], V[a:b], TAU[a:b], dt=steps[a:b]) for a, b in itertools.pairwise(edges)]
    )


def by_updates(observer, Q, V, TAU, steps):
    """The observer's estimates of a log from a reset, sample by sample by ``update`` (``dt=steps[k]`` after row 0)."""
    observer.reset()
    return np.array(
        [
            observer.update(q, v, tau, dt=None if k == 0 else float(steps[k]))
            for k, (q, v, tau) in enumerate(zip(Q, V, TAU, strict=True))
        ]
    )
