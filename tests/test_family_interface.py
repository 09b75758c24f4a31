"""The family shares the observers' interface: irregular steps, apply, saturation, input checks, no kept arrays.

Each property is checked on every suite robot (or the two hardest: the Panda, whose fingers against
its base give cond(D) ~ 1e4, and the floating Solo12) for the three new observers.
"""

from __future__ import annotations

import numpy as np
import pytest
from _family import DT, robot
from conftest import ROBOTS

import nldob
from nldob.apps import bench
from nldob.exceptions import DimensionError, NonFiniteError

FAMILY = ["higher_order", "kalman", "sliding_mode"]


def make(kind: str, model: nldob.RobotModel, **kwargs) -> nldob.Observer:
    """A family observer with parameters that make every term matter on a random log."""
    if kind == "higher_order":
        return nldob.HigherOrderDisturbanceObserver(model, DT, bandwidth_hz=8.0, order=3, **kwargs)
    if kind == "kalman":
        return nldob.KalmanDisturbanceObserver(
            model, DT, torque_noise=0.1, velocity_noise=1e-3, disturbance_rate=50.0, **kwargs
        )
    return nldob.SlidingModeObserver(model, DT, rate_bound=300.0, **kwargs)


def _log(model: nldob.RobotModel, samples: int = 30):
    return bench.sample_log(model, samples, seed=21, dt=DT)


@pytest.mark.parametrize("key", ["panda", "solo12_floating"])
@pytest.mark.parametrize("kind", FAMILY)
def test_irregular_steps_are_the_update_loop(key, kind):
    """estimate(t=...) equals update(dt=t_k - t_{k-1}) row by row, bit for bit, with steps of 0.5 to 1.5 dt."""
    model = robot(key)
    Q, V, TAU = _log(model)
    t = np.cumsum(DT * np.random.default_rng(22).uniform(0.5, 1.5, len(Q)))
    obs = make(kind, model)
    batch = obs.estimate(Q, V, TAU, t=t)
    obs.reset()
    steps = np.diff(t, prepend=t[0] - DT)
    loop = np.array([obs.update(q, v, tau, dt=h) for q, v, tau, h in zip(Q, V, TAU, steps, strict=True)])
    np.testing.assert_array_equal(batch, loop)


@pytest.mark.parametrize("key", list(ROBOTS))
@pytest.mark.parametrize("kind", FAMILY)
def test_control_loop_apply_gives_the_same_estimates(key, kind):
    """update(q, v) then apply(tau) gives the estimates of update(q, v, tau), bit for bit."""
    model = robot(key)
    Q, V, TAU = _log(model)
    reference = make(kind, model).estimate(Q, V, TAU)
    obs = make(kind, model)
    rows = []
    for q, v, tau in zip(Q, V, TAU, strict=True):
        rows.append(obs.update(q, v))
        obs.apply(tau)
    np.testing.assert_array_equal(np.array(rows), reference)


@pytest.mark.parametrize("kind", FAMILY)
def test_limit_initial_estimate_and_kept_arrays(kind):
    """Saturation clips the output only; reset(d0) starts there; changing the caller's arrays changes nothing."""
    model = robot("ur5")
    Q, V, TAU = _log(model)
    free = make(kind, model).estimate(Q, V, TAU)
    limit = 0.5 * np.abs(free).max()
    np.testing.assert_array_equal(make(kind, model, limit=limit).estimate(Q, V, TAU), np.clip(free, -limit, limit))
    obs = make(kind, model)
    d0 = np.linspace(-1.0, 1.0, model.nv)
    obs.reset(d0=d0)
    np.testing.assert_array_equal(obs.update(Q[0], V[0], TAU[0]), d0)
    obs.reset()
    q, v, tau = Q[0].copy(), V[0].copy(), TAU[0].copy()
    obs.update(q, v, tau)
    q[:], v[:], tau[:] = 1e3, 1e3, 1e3  # the caller reuses its buffers
    np.testing.assert_array_equal(obs.update(Q[1], V[1], TAU[1]), free[1])


@pytest.mark.parametrize("kind", FAMILY)
def test_bad_input_raises_and_changes_nothing(kind):
    """A NaN or a wrong shape raises the library's error; the next good update is as if it never happened."""
    model = robot("ur5")
    Q, V, TAU = _log(model)
    reference = make(kind, model).estimate(Q, V, TAU)
    obs = make(kind, model)
    rows = [obs.update(Q[0], V[0], TAU[0])]
    bad_velocity = V[1].copy()
    bad_velocity[2] = np.nan
    with pytest.raises(NonFiniteError, match=r"v\[2\]"):
        obs.update(Q[1], bad_velocity, TAU[1])
    with pytest.raises(DimensionError, match="tau"):
        obs.update(Q[1], V[1], TAU[1][:-1])
    rows += [obs.update(q, v, tau) for q, v, tau in zip(Q[1:], V[1:], TAU[1:], strict=True)]
    np.testing.assert_array_equal(np.array(rows), reference)
