"""Motion features, quantile thresholds and the false-alarm calibration, on signals with known statistics."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.signal
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st

from nldob.contact.calibration import choose_scale, false_alarms
from nldob.contact.features import MotionFilter, motion_features
from nldob.contact.thresholds import FLOOR, Thresholds, quantile_shape
from nldob.contact.trigger import Rules
from nldob.exceptions import InvalidParameterError


def test_features_follow_a_first_order_low_pass() -> None:
    """A velocity step gives |v| rising as 1 - exp(-2 pi f t) and a constant acceleration ramp gives |a| -> a."""
    dt, f = 1e-3, 10.0
    t = dt * np.arange(400)
    step = np.where(t >= 0.1, 1.0, 0.0)[:, None]
    step[0] = 0.0
    speed, _ = motion_features(t, step, f)
    after = t >= 0.1
    expected = 1.0 - np.exp(-2 * math.pi * f * (t[after] - 0.1 + dt))
    assert np.allclose(speed[after, 0], expected, atol=1e-12)
    ramp = (3.0 * t)[:, None]
    _, acceleration = motion_features(t, ramp, f)
    assert acceleration[-1, 0] == pytest.approx(3.0, rel=1e-9)


def test_batch_features_equal_the_live_filter_bit_for_bit() -> None:
    """motion_features over irregular steps is MotionFilter.update sample by sample with the same dt."""
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 300))
    V = rng.normal(size=(300, 4))
    speed, acceleration = motion_features(t, V, 7.0)
    live = MotionFilter(4, 7.0, 1e-3)
    for k in range(300):
        s, a = live.update(V[k], None if k == 0 else float(t[k] - t[k - 1]))
        assert np.array_equal(s, speed[k]) and np.array_equal(a, acceleration[k])


def test_quantile_regression_recovers_a_known_conditional_quantile() -> None:
    """For y = |e| (a + b x1 + c x2), e ~ N(0, 1), the 0.99 quantile is z (a, b, c), z = 2.576, within 10 %.

    With 20,000 samples (the fit's cap) about 200 lie above the 99 % line; the coefficients' sampling
    error is then a few per cent (sparsity of the density at the 0.99 quantile), so 10 % is a wide margin.
    """
    rng = np.random.default_rng(2)
    n = 20_000
    x1, x2 = rng.uniform(0, 2, n), rng.uniform(0, 5, n)
    y = np.abs(rng.normal(size=n)) * (0.5 + 0.3 * x1 + 0.1 * x2)
    a, b, c = quantile_shape(y, x1, x2, 0.99)
    z = scipy.stats.halfnorm.ppf(0.99)
    assert (a, b, c) == pytest.approx((0.5 * z, 0.3 * z, 0.1 * z), rel=0.1)
    below = np.mean(y <= a + b * x1 + c * x2)
    assert abs(below - 0.99) < 3 * math.sqrt(0.99 * 0.01 / n)  # three binomial standard errors


def test_quantile_regression_keeps_the_floor_and_rejects_bad_input() -> None:
    """The intercept is at least FLOOR times the plain quantile; a zero residual or a bad quantile is refused."""
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, 5000)
    y = 2.0 * x * np.abs(rng.normal(size=5000))  # no intercept at all
    a, _, _ = quantile_shape(y, x, np.zeros(5000), 0.99)
    assert a >= FLOOR * np.quantile(y, 0.99) * (1 - 1e-9)
    with pytest.raises(InvalidParameterError, match="zero throughout"):
        quantile_shape(np.zeros(100), x[:100], x[:100], 0.99)
    with pytest.raises(InvalidParameterError, match="quantile"):
        quantile_shape(y, x, x, 1.0)
    with pytest.raises(InvalidParameterError, match="threshold offset"):
        Thresholds(("j",), np.array([0.0]), np.array([0.0]), np.array([0.0]))


def _ar1(rng: np.random.Generator, n: int, columns: int, pole: float) -> np.ndarray:
    """|x| of a unit-variance Gaussian AR(1) process, ``columns`` independent ones (scipy.signal.lfilter)."""
    noise = rng.normal(size=(n, columns)) * math.sqrt(1 - pole**2)
    return np.asarray(np.abs(scipy.signal.lfilter([1.0], [1.0, -pole], noise, axis=0)))


RULES = Rules(min_samples=3, release=0.5, release_samples=10)
SAMPLES_PER_MINUTE = 6000  # a 100 Hz "log": the rules count samples, the rate counts minutes


@pytest.mark.slow
def test_counted_rate_holds_on_held_out_data() -> None:
    """Calibrated on 10 min for 3 events/min, 60 independent minutes show a rate consistent with it.

    Calibration count n_c and held-out count n_h are compared by the exact conditional test of two Poisson
    rates (n_h | n_c + n_h is binomial with p = T_h / (T_c + T_h)); it fails with probability 0.1 % when the
    rates are equal, and it accounts for the calibration's own counting error.
    """
    rng = np.random.default_rng(4)
    calibration = [_ar1(rng, 10 * SAMPLES_PER_MINUTE, 3, 0.9) / 2.5]
    fit = choose_scale(calibration, 10.0, 3.0, RULES)
    assert fit.method == "counted" and fit.events <= 30
    held_out = [_ar1(rng, 60 * SAMPLES_PER_MINUTE, 3, 0.9) / 2.5]
    n_h, _ = false_alarms(held_out, fit.scale, RULES)
    p = scipy.stats.binomtest(n_h, n_h + fit.events, 60 / 70).pvalue
    assert p > 1e-3, (n_h, fit.events)


def test_extrapolated_rate_is_not_exceeded_on_held_out_data() -> None:
    """Calibrated on 10 min for 0.3 events/min (3 expected: extrapolated), 100 held-out minutes stay below it.

    The fitted tail is exponential or heavier, which errs towards fewer false alarms, so the test is one-sided:
    the held-out count must not exceed the Poisson 99.9 % quantile of 0.3 x 100 = 30 events (48).
    """
    rng = np.random.default_rng(5)
    fit = choose_scale([_ar1(rng, 10 * SAMPLES_PER_MINUTE, 3, 0.9)], 10.0, 0.3, RULES)
    assert fit.method == "extrapolated" and fit.base_events is not None and fit.base_events >= 10
    n_h, alarm = false_alarms([_ar1(rng, 100 * SAMPLES_PER_MINUTE, 3, 0.9)], fit.scale, RULES)
    assert n_h <= scipy.stats.poisson.ppf(0.999, 30)
    assert n_h >= 1  # and not absurdly conservative: at least one excursion in 100 minutes
    assert alarm < 0.01


def test_rate_must_be_positive_and_logs_long_enough() -> None:
    """A non-positive rate, or logs with too few excursions to fit a tail, are refused with a clear message."""
    rng = np.random.default_rng(6)
    ratios = [_ar1(rng, 2000, 2, 0.99)]
    with pytest.raises(InvalidParameterError, match="positive"):
        choose_scale(ratios, 1.0, 0.0, RULES)
    with pytest.raises(InvalidParameterError, match="record more"):
        choose_scale([np.full((2000, 2), 0.1)], 1.0, 0.01, RULES)


@given(n=st.integers(0, 400), settle=st.integers(0, 50), logs=st.integers(1, 4))
@settings(max_examples=60, deadline=None)
def test_calibration_pieces_hold_each_part_against_parts_apart_from_it(n: int, settle: int, logs: int) -> None:
    """Each part is tested against training rows that never touch it.

    With several logs: each whole log, trained on the other logs' settled rows only. With one log: spans that
    tile its settled rows, each trained on spans not next to it (so a contact straddling a boundary stays out
    of the shape it is held against), at least two of them; none when a span would have under 10 samples.
    """
    from nldob.contact.calibration import MIN_SEGMENT_SAMPLES, SEGMENTS, calibration_pieces

    lengths = [n + 7 * i for i in range(logs)]
    pieces = calibration_pieces(lengths, settle)
    if logs > 1:
        assert [(k, lo, hi) for k, lo, hi, _ in pieces] == [(k, 0, m) for k, m in enumerate(lengths)]
        for k, _, _, training in pieces:
            assert sorted(training) == [(i, settle, m) for i, m in enumerate(lengths) if i != k]
        return
    if n - settle < SEGMENTS * MIN_SEGMENT_SAMPLES:
        assert pieces == []
        return
    spans = [(lo, hi) for _, lo, hi, _ in pieces]
    assert spans[0][0] == settle and spans[-1][1] == n and len(spans) == SEGMENTS
    assert all(a[1] == b[0] for a, b in itertools.pairwise(spans))
    assert all(hi - lo >= MIN_SEGMENT_SAMPLES for lo, hi in spans)
    for _, lo, hi, training in pieces:
        assert len(training) >= 2
        assert all(b <= lo - MIN_SEGMENT_SAMPLES or a >= hi + MIN_SEGMENT_SAMPLES for _, a, b in training)
