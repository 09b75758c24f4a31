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


@pytest.mark.parametrize("form", ["csv", "bag"])
@pytest.mark.parametrize("seed", [0, 1])
def test_in_memory_and_streamed_logs_have_one_nominal_step(tmp_path, form, seed):
    """nominal_step of a log read in memory equals LogSource.nominal_step of the same file streamed.

    One rule serves both (nldob.estimation.source.timeline_step): the CLI's in-memory gain choice and the
    streamed one. The steps jitter (so the median is a real choice) and an even count of them makes the
    median an average of two; the bag's stamps are integer nanoseconds from 1e18 ns, the CSV's floats.
    """
    from _logs import joint_state_csv, messages_from, write_bag

    import nldob
    from nldob.estimation import nominal_step, pipeline
    from nldob.estimation.source import LogSource
    from nldob.streaming import scan_log

    assert not hasattr(pipeline, "nominal_step")  # the other copy of the rule is gone
    rng = np.random.default_rng(seed)
    slider = nldob.load_robot("slider")
    t = np.cumsum(np.r_[0.0, rng.uniform(0.8e-3, 1.3e-3, 400)])  # 400 steps: an even count
    if form == "bag":
        t = np.round(t * 1e9) * 1e-9  # what integer-nanosecond stamps can hold
    q = 0.05 * np.sin(3 * t)[:, None]
    v, tau = 0.15 * np.cos(3 * t)[:, None], np.zeros((len(t), 1))
    if form == "csv":
        path = joint_state_csv(tmp_path / "log.csv", t, slider.dof_names, q, v, tau)
    else:
        path = write_bag(tmp_path / "log", messages_from(t, slider.dof_names, q, v, tau, 10**18))
    log = nldob.read_log(path, slider)
    streamed = scan_log(path, slider).nominal_step
    assert nominal_step(log) == streamed == LogSource.of(log).nominal_step
    assert streamed == pytest.approx(float(np.median(np.diff(t))), rel=1e-9)
