"""Tests of nldob.batch.segments: contraction factors, the warm-up, the plan, and the stitched estimate's bound."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _batch import dask_client_fixture, pq, read_estimate, reference  # noqa: F401 - a fixture
from _logs import joint_state_csv, messages_from, pushed_ur5, robot, write_bag

import nldob
from nldob.batch import estimate_many
from nldob.batch.segments import Segment, bounds, contraction, plan, step_factor, warm_up, warm_up_factor
from nldob.estimation import make_observer
from nldob.exceptions import InvalidParameterError
from nldob.io.chunked import open_chunks

OBSERVERS = [
    ("ndob", "backward_euler", 300.0),
    ("ndob", "exact", 300.0),
    ("ndob", "euler", 20.0),  # forward Euler: below 2 lambda_min / dt_max = 24
    ("momentum", "exact", 60.0),
    ("momentum", "backward_euler", 60.0),
    ("momentum", "euler", 60.0),
]


def _irregular(n=300, seed=2):
    trajectory = pushed_ur5()
    steps = np.random.default_rng(seed).uniform(0.6e-3, 1.4e-3, n)
    return np.cumsum(steps), trajectory.q[:n], trajectory.v[:n], trajectory.tau[:n]


def _two_runs(robot_model, observer, discretization, gain, t, q, v, tau, d0):
    """The same observer over the same samples from zero and from d0: their difference at each sample."""
    runs = []
    for initial in (np.zeros(robot_model.nv), d0):
        estimator = make_observer(robot_model, gain, 1e-3, observer, discretization)
        estimator.reset(d0=initial)
        runs.append(
            np.array(
                [
                    estimator.update(q[k], v[k], tau[k], dt=None if k == 0 else float(t[k] - t[k - 1]))
                    for k in range(len(t))
                ]
            )
        )
    return runs[1] - runs[0]


@pytest.mark.parametrize("observer, discretization, gain", OBSERVERS)
def test_the_factors_bound_the_observers_own_forgetting(observer, discretization, gain):
    """Two runs from different initial estimates: ||delta_k|| <= prod rho ||delta_0|| at every sample (UR5).

    The reference is the observers themselves, run twice; the factors are computed
    from the inertia's eigenvalues alone. A slack of 1e-9 relative covers rounding.
    """
    ur5 = robot("ur5")
    t, q, v, tau = _irregular()
    d0 = np.random.default_rng(3).normal(0.0, 20.0, 6)
    delta = _two_runs(ur5, observer, discretization, gain, t, q, v, tau, d0)
    estimator = make_observer(ur5, gain, 1e-3, observer, discretization)
    envelope = np.linalg.norm(d0)
    norms = np.linalg.norm(delta, axis=1)
    for k in range(1, len(t)):
        envelope *= step_factor(estimator, ur5, q[k - 1], q[k], float(t[k] - t[k - 1]))
        assert norms[k] <= envelope * (1 + 1e-9) + 1e-12, k
    assert norms[-1] > 1e-3 * envelope  # the envelope is not loose by orders of magnitude here
    assert warm_up_factor(estimator, ur5, t, q) == pytest.approx(envelope / np.linalg.norm(d0), rel=1e-12)


@pytest.mark.parametrize("discretization", ["backward_euler", "exact", "euler"])
def test_one_dof_forgetting_is_the_factor_exactly(discretization):
    """On the 1-DOF slider the difference of two runs shrinks by exactly rho per step (D is a scalar)."""
    slider = robot("slider")
    n = 200
    t = np.cumsum(np.random.default_rng(4).uniform(0.5e-3, 1.5e-3, n))
    q = 0.02 * np.sin(7 * t)[:, None]
    v = 0.14 * np.cos(7 * t)[:, None]
    tau = 0.3 * np.sin(3 * t)[:, None]
    delta = _two_runs(slider, "ndob", discretization, 40.0, t, q, v, tau, np.array([1.0]))[:, 0]
    estimator = make_observer(slider, 40.0, 1e-3, "ndob", discretization)
    ratios = delta[1:] / delta[:-1]
    factors = [step_factor(estimator, slider, q[k - 1], q[k], float(t[k] - t[k - 1])) for k in range(1, n)]
    large = np.abs(delta[:-1]) > 1e-6  # where the difference of two runs is far above their rounding (1e-16 x |d|)
    assert large.sum() > 50
    np.testing.assert_allclose(abs(ratios[large]), np.array(factors)[large], rtol=1e-9)


def test_warm_up_meets_the_tolerance_and_refuses_non_contracting_observers():
    """T = ln(1/eps) / r with r = -ln(rho)/dt; an unstable forward Euler and a bad tolerance are refused."""
    ur5 = robot("ur5")
    estimator = make_observer(ur5, 300.0, 1e-3, "ndob", None)
    result = warm_up(ur5, estimator, 1e-3, 1e-6)
    assert result.inertia_range is not None
    rho = contraction(estimator, 1e-3, result.inertia_range)
    assert math.exp(-result.rate * result.seconds) == pytest.approx(1e-6, rel=1e-9)
    assert result.rate == pytest.approx(-math.log(rho) / 1e-3)
    assert result.rate < 300.0 / result.inertia_range[1]  # backward Euler is slower than the continuous c/lambda_max
    momentum = make_observer(ur5, 60.0, 1e-3, "momentum", None)
    assert warm_up(ur5, momentum, 1e-3, 1e-6).rate == pytest.approx(60.0)  # exact step: e^(-K dt), rate K
    with pytest.raises(InvalidParameterError, match="does not forget"):
        warm_up(ur5, make_observer(ur5, 60.0, 1e-3, "momentum", "euler"), 0.04, 1e-6)  # K dt = 2.4
    with pytest.raises(InvalidParameterError, match="tolerance"):
        warm_up(ur5, estimator, 1e-3, 1.5)


def test_plan_covers_the_log_with_warm_ups_of_at_least_t(tmp_path):
    """Segments tile the rows; each starts its observer at the last sample at least T before its first row."""
    t, q, v, tau = _irregular(1000)
    path = joint_state_csv(tmp_path / "log.csv", t, robot("ur5").dof_names, q, v, tau)
    log = open_chunks(path, robot("ur5").dof_names, "ur5", rows=64)
    segments = plan(log, 1000, 4, 0.05)
    assert [(s.start, s.stop) for s in segments] == [(0, 250), (250, 500), (500, 750), (750, 1000)]
    assert segments[0].first == 0
    for s in segments[1:]:
        assert t[s.start] - t[s.first] >= 0.05 > t[s.start] - t[s.first + 1]
    assert [s.first for s in plan(log, 1000, 3, 10.0)] == [0, 0, 0]  # a warm-up longer than the log: from row 0
    assert len(plan(log, 3, 5, 0.05)) == 3


def test_bounds_chain_through_the_segment_holding_the_warm_up_start():
    """beta_i = B_i (||d at w_i|| + beta_j), j the segment holding w_i; 0 from row 0."""
    segments = [Segment(0, 0, 0, 10), Segment(1, 8, 10, 20), Segment(2, 0, 20, 30), Segment(3, 15, 30, 40)]
    beta = bounds(segments, [1.0, 0.1, 0.5, 0.01], [0.0, 2.0, 7.0, 3.0])
    assert beta == [0.0, pytest.approx(0.2), 0.0, pytest.approx(0.01 * (3.0 + 0.2))]


@pytest.mark.slow
@pytest.mark.parametrize("observer, tolerance", [("ndob", 1e-2), ("ndob", 1e-6), ("momentum", 1e-3)])
def test_stitched_estimate_is_within_its_bound_of_the_sequential_one(tmp_path, dask_client, observer, tolerance):
    """Four segments on two workers: every row within its segment's reported bound of estimate_log's.

    The bound is not trivial: some rows do differ (the warm-ups start from
    zero), and by less than the bound; a tighter tolerance gives a smaller bound.
    """
    trajectory = pushed_ur5()
    path = joint_state_csv(
        tmp_path / "log.csv", trajectory.t, robot("ur5").dof_names, trajectory.q, trajectory.v, trajectory.tau
    )
    out = tmp_path / "out"
    summary = estimate_many(
        [path], "ur5", bandwidth=10.0, observer=observer, out=out, client=dask_client, segments=4, tolerance=tolerance
    )
    assert summary.exit_code == 0, summary.failed
    gain = nldob.gain_for_bandwidth(robot("ur5"), 10.0).gain if observer == "ndob" else 2 * math.pi * 10.0
    expected = reference(path, gain=gain, observer=observer).external_effort
    output = out / "estimates" / "log.csv.parquet"
    _, stitched, _ = read_estimate(output)
    described = json.loads(pq.read_schema(output).metadata[b"nldob.segments"])
    assert [s["start"] for s in described] == [0, 250, 500, 750]
    deviations = []
    for s in described:
        rows = slice(s["start"], s["stop"])
        deviation = float(np.linalg.norm(stitched[rows] - expected[rows], axis=1).max())
        assert deviation <= s["bound"] * (1 + 1e-9) + 1e-12, s
        deviations.append(deviation)
    np.testing.assert_array_equal(stitched[:250], expected[:250])  # segment 0 is the sequential run
    assert max(deviations) > 0.0 and summary.rows[0].bound == max(s["bound"] for s in described)
    assert max(s["bound"] for s in described) < 50 * tolerance * np.abs(expected).max()


@pytest.mark.slow
def test_stitched_estimate_keeps_the_bags_epoch(tmp_path, dask_client):
    """A bag cut into segments: the stitched Parquet carries nldob.start_ns, the bag's first stamp."""
    trajectory = pushed_ur5()
    start = 10**18 + 456
    bag = write_bag(
        tmp_path / "run",
        messages_from(trajectory.t, robot("ur5").dof_names, trajectory.q, trajectory.v, trajectory.tau, start),
    )
    out = tmp_path / "out"
    summary = estimate_many([bag], "ur5", bandwidth=10.0, out=out, client=dask_client, segments=2)
    assert summary.exit_code == 0, summary.failed
    (output,) = (out / "estimates").glob("*.parquet")
    metadata = pq.read_schema(output).metadata
    assert int(metadata[b"nldob.start_ns"]) == start
    assert len(json.loads(metadata[b"nldob.segments"])) == 2
