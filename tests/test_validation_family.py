"""The observer family against MuJoCo on a ramp push: each observer follows its ideal continuous response.

Skipped when the optional ``validate`` extra (``mujoco``) is not installed.
"""

from __future__ import annotations

import numpy as np
import pytest

from nldob.apps.validation import family
from nldob.apps.validation.crosscheck import SCENARIOS, simulate_scenario

BANDWIDTH = 10.0


@pytest.fixture(scope="module")
def ramp_run():
    """The UR5 scenario pushed by the ramp for 0.6 s (MuJoCo, 10 substeps)."""
    pytest.importorskip("mujoco", reason="MuJoCo cross-validation needs the 'validate' extra")
    scenario = SCENARIOS["ur5"]
    return scenario.load(), simulate_scenario(scenario, duration=0.6, force=family.ramp_force(scenario.force_n))[1]


def _relative(error, truth):
    return float(np.sqrt(np.mean(np.sum(error**2, axis=1)) / np.mean(np.sum(truth**2, axis=1))))


@pytest.mark.slow
def test_each_observer_follows_its_ideal_response(ramp_run):
    """Each family observer on MuJoCo's exact samples is close to its ideal response (relative to RMS truth).

    - momentum and higher order: below 1e-3 (measured ~5e-5: the two engines' agreement and the
      residual's O(dt^2) error), while their errors to the truth are the filters' lags, far larger
      for the first-order observer;
    - NDOB (backward Euler): below 1e-2, as in the cross-check (its half-step filter lag, ~5e-3);
    - Kalman: below 1e-2 (measured ~1e-3: the sampled filter against its continuous limit differs
      at O(omega dt), omega dt = 0.06 here);
    - sliding mode: within 10 % of the half-step model RMS(d') dt / 2 / RMS(d), since it is sliding
      with sigma_k the step's mean of d.
    """
    robot, run = ramp_run
    traj = run.trajectory
    dt = float(traj.t[1] - traj.t[0])
    ideals = family.ideal_responses(robot, run, BANDWIDTH, dt)
    observers = family.family_observers(robot, run, BANDWIDTH, dt)
    errors = {
        name: _relative(obs.estimate(traj.q, traj.v, traj.tau) - ideals[name], traj.d)
        for name, obs in observers.items()
    }
    lags = {name: _relative(ideals[name] - traj.d, traj.d) for name in ("momentum", "higher_order")}
    assert errors["momentum"] < 1e-3 and errors["higher_order"] < 1e-3
    assert errors["ndob"] < 1e-2
    assert lags["higher_order"] < 0.2 * lags["momentum"]
    assert errors["kalman"] < 1e-2
    rate = np.diff(run.fine_d, axis=0) / float(run.fine_t[1] - run.fine_t[0])
    half_step = 0.5 * dt * float(np.sqrt(np.mean(np.sum(rate**2, axis=1)) / np.mean(np.sum(traj.d**2, axis=1))))
    assert errors["sliding_mode"] == pytest.approx(half_step, rel=0.1)


def test_table_lists_every_run():
    """The table has a row per run with both errors."""
    result = {
        "bandwidth_hz": 10.0,
        "duration_s": 1.0,
        "runs": [{"scenario": "ur5", "push": "ramp", "observer": "kalman", "vs_truth": 0.1, "vs_ideal": 0.001}],
    }
    assert "| ur5 | ramp | kalman | 1.00e-01 | 1.00e-03 |" in family.table(result)
