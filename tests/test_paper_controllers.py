"""Tests of nldob.apps.paper.controllers: the wall, the three control laws and the loop observer."""

import numpy as np
import pytest

import nldob
from nldob.apps.paper import loop
from nldob.apps.paper.controllers import (
    ForceFeedback,
    ObserverBased,
    OpenLoop,
    VirtualWall,
    aligned_torque,
    make_controller,
)
from nldob.apps.paper.operators import ExcitingOperator
from nldob.apps.paper.parameters import Parameters


def test_wall_is_unilateral():
    """The wall pushes back (-K x) only when penetrated (x > 0)."""
    wall = VirtualWall(800.0)
    assert wall.force(0.002) == pytest.approx(-1.6) and wall.force(-0.002) == 0.0


@pytest.mark.parametrize("kf", [0.5, 2.0])
def test_force_feedback_is_exact_when_the_hand_feels_the_desired_force(kf):
    """If the hand feels F_d (F_s = -F_d), the force error is zero and u = F_d for any Kf."""
    ctl = ForceFeedback(VirtualWall(800.0), kf)
    x = 0.003
    desired = -800.0 * x
    assert ctl.command(x, 0.0, -desired) == pytest.approx(desired)
    assert OpenLoop(VirtualWall(800.0)).command(x, 0.0, 0.0) == pytest.approx(desired)


def test_aligned_torque_weights_the_last_two_commands():
    """The aligned torque is w u_k + (1 - w) u_k-1, for floats and arrays alike; w = 1/2 by default."""
    assert aligned_torque(2.0, 1.0) == pytest.approx(1.5)
    assert aligned_torque(2.0, 1.0, 1.0) == 2.0 and aligned_torque(2.0, 1.0, 0.0) == 1.0
    np.testing.assert_allclose(aligned_torque(np.array([2.0, 4.0]), np.array([0.0, 2.0]), 0.25), [0.5, 2.5])


@pytest.mark.parametrize("timing", [0.5, 1.0, 0.0])
def test_loop_observer_equals_the_library_observer_fed_the_aligned_log(timing):
    """The loop's estimate equals the library observer run offline on the log, fed w u_k + (1 - w) u_k-1.

    Offline input: the logged encoder, velocity and the aligned applied (saturated) commands; the same arithmetic
    in the same order, so equal to 1e-12.
    """
    p = Parameters().replace(**{"control.torque_timing": timing})
    robot = nldob.load_robot("slider")
    ctl = ObserverBased(VirtualWall(2000.0), 1.0, robot, 40.0, 1e-3, limit=4.0, timing=timing)
    log = loop.run(p, ctl, ExcitingOperator(p.hands.fu_cavusoglu_x, 2.0, 1e-3), np.random.default_rng(0))
    previous = np.concatenate([[0.0], log.command[:-1]])
    fed = timing * log.command + (1.0 - timing) * previous
    offline = nldob.NonlinearDisturbanceObserver(robot, gain=40.0, dt=1e-3, limit=4.0)
    expected = offline.estimate(log.x_meas[:, None], log.v_meas[:, None], fed[:, None])[:, 0]
    assert np.abs(log.estimate).max() > 0.1
    np.testing.assert_allclose(log.estimate, expected, atol=1e-12)


def test_make_controller_uses_the_parameters_gains_and_timing():
    """The factory builds each controller with the parameters' Kf and torque timing, the observer on the slider."""
    p = Parameters().replace(**{"control.torque_timing": 0.25, "control.closed_loop_force_gain": 1.5})
    cl = make_controller("closed_loop", 800.0, p, 20.0)
    do = make_controller("observer", 800.0, p, 20.0)
    assert isinstance(cl, ForceFeedback) and cl.force_gain == 1.5
    assert isinstance(do, ObserverBased) and do.timing == 0.25 and do.observer.gain == 20.0
    assert isinstance(make_controller("open_loop", 800.0, p, 20.0), OpenLoop)
