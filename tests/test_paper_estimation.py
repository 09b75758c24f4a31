"""Tests of nldob.apps.paper.experiments.estimation: the logs and the observer-gain trade-off."""

import numpy as np
import pytest

from nldob.apps.paper.experiments import estimation
from nldob.apps.paper.parameters import Parameters


@pytest.mark.slow
def test_gain_tradeoff_trades_noise_for_tracking_and_picks_the_minimum():
    """Quantization noise rises with c and tracking error falls; the chosen gain brackets the grid's minimum.

    The chosen gain is the vertex of a parabola in ln c through the best grid point and its neighbours, so it lies
    between those neighbours.
    """
    p = Parameters()
    logs = estimation.logs(p, 3.0)
    tradeoff = estimation.gain_tradeoff(p, logs, 7)
    rows = tradeoff.rows
    noise = [r.noise_rms_n for r in rows]
    tracking = [r.tracking_rms_n for r in rows]
    assert np.all(np.diff(noise) > 0) and np.all(np.diff(tracking) < 0)
    best = int(np.argmin([r.total_rms_n for r in rows]))
    assert rows[max(best - 1, 0)].gain <= tradeoff.chosen <= rows[min(best + 1, len(rows) - 1)].gain


def test_estimation_compares_the_limited_estimate_with_the_sensor():
    """Both cases report the estimate limited to ±4 N, and its RMS error against the sensor and the true force."""
    p = Parameters()
    result = estimation.estimation(p, estimation.logs(p, 3.0), 15.0)
    for case in (result.free, result.wall):
        assert np.abs(case.estimate).max() <= p.control.observer_limit
        assert case.rms_n > 0 and case.rms_vs_true_n > 0 and case.t.size == case.estimate.size
    assert result.wall.sensed_rms_n > result.free.sensed_rms_n  # the wall's preload
