"""Tests of nldob.io.timeline: median step, equal steps and gaps in bounded memory, as numpy gives them."""

from __future__ import annotations

import numpy as np
import pytest

from nldob.io import timeline as timeline_module
from nldob.io.timeline import Timeline


def _blocks(t, size):
    return (t[k : k + size] for k in range(0, len(t), size))


def _logs(rng):
    jitter = np.cumsum(rng.uniform(0.9e-3, 1.1e-3, 4001))
    repeated = np.cumsum(rng.choice([1e-3, 1e-3, 2e-3, 0.5e-3], 3000))  # few distinct steps, many ties
    gappy = np.cumsum(np.concatenate([np.full(1000, 1e-3), [2.0], np.full(999, 1e-3), [0.5], np.full(500, 1e-3)]))
    spread = np.cumsum(10.0 ** rng.uniform(-9, 3, 2000))  # steps over 12 decades: many selection passes
    return {"jitter": jitter, "repeated": repeated, "gappy": gappy, "spread": spread, "even": jitter[:1000]}


@pytest.mark.slow
@pytest.mark.parametrize("small", [False, True], ids=["defaults", "tiny-bins"])
@pytest.mark.parametrize("block", [1, 7, 100000])
def test_median_is_numpy_median_bit_for_bit(monkeypatch, small, block):
    """The median step is numpy.median(numpy.diff(t)) exactly, for odd and even counts, ties and wide spreads."""
    if small:  # force several narrowing passes before the final in-memory selection
        monkeypatch.setattr(timeline_module, "BINS", 4)
        monkeypatch.setattr(timeline_module, "GATHER", 3)
        monkeypatch.setattr(timeline_module, "BLOCK", 5)
    for name, t in _logs(np.random.default_rng(5)).items():
        result = Timeline.of(_blocks(t, block), gap_factor=5.0)
        assert result.median_step == float(np.median(np.diff(t))), name
        assert (result.samples, result.start, result.end) == (len(t), t[0], t[-1])


def test_gaps_as_the_whole_log_reports_them():
    """Gaps: the count of steps above gap_factor medians, the first one's index, the time before it and its length."""
    t = _logs(np.random.default_rng(5))["gappy"]
    steps = np.diff(t)
    result = Timeline.of(_blocks(t, 333), gap_factor=5.0)
    long = np.flatnonzero(steps > 5.0 * np.median(steps))
    assert result.gap is not None
    k = int(long[0])
    assert (result.gap.count, result.gap.index, result.gap.before, result.gap.step) == (2, k, t[k], steps[k])
    assert steps[k] == pytest.approx(2.0)
    assert Timeline.of(_blocks(t[:900], 100), gap_factor=5.0).gap is None


def test_uniform_step_as_numpy_gradient_decides():
    """uniform_step is the common step only when every step is the same float (numpy.gradient's test)."""
    exact = 0.375 * np.arange(1000)
    assert Timeline.of(_blocks(exact, 64), 5.0).uniform_step == 0.375
    assert Timeline.of(_blocks(1e-3 * np.arange(1000), 64), 5.0).uniform_step is None  # steps differ in the last bit
    joined = np.concatenate([exact, exact[-1] + 0.5 + 0.375 * np.arange(10)])  # equal within blocks, not at a join
    assert Timeline.of(_blocks(joined, 1000), 5.0).uniform_step is None


def test_one_sample_and_no_sample():
    """One sample has no step (median None); no sample at all is an error."""
    single = Timeline.of([np.array([2.5])], 5.0)
    assert (single.samples, single.median_step, single.uniform_step, single.gap) == (1, None, None, None)
    with pytest.raises(ValueError, match="no samples"):
        Timeline.of([np.empty(0)], 5.0)
