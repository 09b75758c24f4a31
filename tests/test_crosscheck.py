"""Tests of nldob.apps.validation.crosscheck: the observers on robots simulated by MuJoCo.

The runs are :func:`~nldob.apps.validation.mujoco_sim.simulate_mujoco` scenarios, short (0.8 s at
1 kHz, MuJoCo RK4 at 10 kHz) so the file runs in well under a minute. Skipped when the optional
``validate`` extra (``mujoco``) is not installed.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from nldob.apps.validation.crosscheck import COMPARED as OBSERVERS
from nldob.apps.validation.crosscheck import SCENARIOS, compare, error_model, scenario_gains, simulate_scenario

DURATION = 0.8
BANDWIDTHS_HZ = (10.0, 100.0)


@cache
def _run(name: str, dt: float = 1e-3):
    return simulate_scenario(SCENARIOS[name], duration=DURATION, dt=dt)


@cache
def _gains(name: str, bandwidth: float) -> dict[str, float]:
    return scenario_gains(SCENARIOS[name].load(), bandwidth)


@pytest.mark.slow
@pytest.mark.parametrize("bandwidth", BANDWIDTHS_HZ)
@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_observer_matches_its_ideal_response(mujoco, name, observer, bandwidth):
    """Each observer reproduces its continuous-time response to MuJoCo's truth within its error model.

    Tolerance: 1.25 x the first-order error model (MuJoCo's own D, bias and d-dot, see
    crosscheck.error_model; it predicts the measured error within 10 % on every robot) plus
    1e-3 of the RMS truth for the second-order remainder (measured <= 6e-4 with the momentum
    observer's exact step at 100 Hz). A wrong sign or a missed term would give errors of order 1.
    """
    sim, run = _run(name)
    robot = SCENARIOS[name].load()
    result = compare(robot, run, observer, _gains(name, bandwidth)[observer])
    tolerance = 1.25 * error_model(sim, run, observer, result.discretization) + 1e-3
    assert result.vs_ideal < tolerance, f"{result.vs_ideal:.3e} >= {tolerance:.3e}"


@pytest.mark.slow
@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_observer_error_to_truth_within_iss_bound(mujoco, name, observer):
    """The error to the truth stays within the input-to-state bound plus the discretization error.

    |d_hat - d| <= |ideal - d| + |d_hat - ideal|, and the ideal obeys the ISS bound
    (sup|d-dot| / K, or lambda_max sup|d-dot| / c); 2 % slack for the grid estimate of sup|d-dot|.
    """
    _, run = _run(name)
    robot = SCENARIOS[name].load()
    result = compare(robot, run, observer, _gains(name, 10.0)[observer])
    ideal_error = np.linalg.norm(result.ideal - run.trajectory.d, axis=1).max()
    assert ideal_error <= 1.02 * result.bound
    discretization = np.linalg.norm(result.estimate - result.ideal, axis=1).max()
    assert result.peak_vs_truth <= 1.02 * result.bound + discretization


@pytest.mark.slow
def test_convergence_order_in_dt(mujoco):
    """Halving dt halves the default NDOB's discrepancy and quarters the second-order steps' (NDOB exact, momentum).

    The default NDOB's residual is second order (terms at the step's midpoint) but its
    backward-Euler filter lags the exact one by about dt/2: first order overall. The exact
    NDOB step and the momentum observer are second order. Bands allow for the remainders.
    """
    name = "double_pendulum_continuous"
    errors = {}
    for dt in (1e-3, 5e-4):
        _, run = _run(name, dt)
        robot = SCENARIOS[name].load()
        gains = scenario_gains(robot, 10.0, dt)
        errors[dt] = {
            "ndob": compare(robot, run, "ndob", gains["ndob"]).vs_ideal,
            "ndob_exact": compare(robot, run, "ndob", gains["ndob"], "exact").vs_ideal,
            "momentum": compare(robot, run, "momentum", gains["momentum"]).vs_ideal,
        }
    assert 1.7 < errors[1e-3]["ndob"] / errors[5e-4]["ndob"] < 2.3
    assert errors[1e-3]["ndob_exact"] / errors[5e-4]["ndob_exact"] > 3.0
    assert errors[1e-3]["momentum"] / errors[5e-4]["momentum"] > 3.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["double_pendulum_continuous", "solo12"])
def test_exact_ndob_is_close_to_its_ideal_response(mujoco, name):
    """The NDOB's exact step, terms at the step's midpoint, is within 0.2 % of the ideal response.

    Tolerance 0.2 % of the RMS truth: the second-order remainder, as for the momentum observer
    (a start-of-step residual measured 2.0 % and 4.5 % here).
    """
    _, run = _run(name)
    robot = SCENARIOS[name].load()
    result = compare(robot, run, "ndob", _gains(name, 10.0)["ndob"], "exact")
    assert result.vs_ideal < 2e-3


@pytest.mark.parametrize(("observer", "discretization"), [("ndob", "exact"), ("momentum", "backward_euler")])
@pytest.mark.parametrize("name", ["ur5", "solo12"])
def test_other_discretizations_match_their_ideal_response(mujoco, name, observer, discretization):
    """The non-default steps also stay within their error model (same tolerance as the defaults)."""
    sim, run = _run(name)
    robot = SCENARIOS[name].load()
    result = compare(robot, run, observer, _gains(name, 10.0)[observer], discretization)
    tolerance = 1.25 * error_model(sim, run, observer, discretization) + 1e-3
    assert result.vs_ideal < tolerance, f"{result.vs_ideal:.3e} >= {tolerance:.3e}"
