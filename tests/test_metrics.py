"""Error measures."""

from __future__ import annotations

import numpy as np
import pytest

from nldob.exceptions import DimensionError
from nldob.metrics import lag, summarize


@pytest.mark.parametrize("delay", [0.0, 0.0037, 0.012, -0.004])
def test_lag_recovers_a_known_delay(delay):
    """A band-limited signal delayed by τ has lag τ, to well under a sample (parabolic refinement)."""
    t = np.arange(0, 4, 1e-3)
    signal = lambda s: np.sin(2 * np.pi * 1.3 * s) + 0.5 * np.sin(2 * np.pi * 3.1 * s + 1)  # noqa: E731
    assert lag(signal(t - delay), signal(t), 1e-3) == pytest.approx(delay, abs=2e-4)


def test_summary_of_known_errors():
    """RMS and peak of a known error sequence; relative figures use the truth's RMS."""
    truth = np.array([1.0, -1.0, 1.0, -1.0])
    estimate = truth + np.array([0.1, -0.1, 0.3, 0.1])
    s = summarize(estimate, truth, 1e-3)
    assert s.rms == pytest.approx(np.sqrt((0.01 + 0.01 + 0.09 + 0.01) / 4))
    assert s.peak == pytest.approx(0.3)
    assert s.truth_rms == pytest.approx(1.0)
    with pytest.raises(DimensionError):
        summarize(np.zeros(3), np.zeros(4), 1e-3)
