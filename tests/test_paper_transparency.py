"""Tests of nldob.apps.paper.transparency: Welch bandwidth vs the rigid device, low-pass observer vs the library's."""

import numpy as np
import pytest

import nldob
from nldob.apps.paper import loop, transparency
from nldob.apps.paper.controllers import make_controller
from nldob.apps.paper.experiments import transparency as experiment
from nldob.apps.paper.operators import RandomIntentOperator
from nldob.apps.paper.parameters import Parameters


def ideal_device() -> Parameters:
    """The paper's device without friction, quantization, noise or amplifier lag."""
    changes = {
        "device.coulomb": 0.0,
        "sensors.encoder_resolution": 0.0,
        "sensors.force_noise": 0.0,
        "sensors.force_resolution": 0.0,
        "sensors.amplifier_lag": 0.0,
    }
    return Parameters().replace(**changes)


def test_analytic_bandwidth_is_3_78_hz_at_800():
    """sqrt((1 - 1/sqrt2) K/m)/2pi = 3.78 Hz for the paper's m at 800 N/m; damping b moves it < 0.1 %."""
    assert transparency.analytic_bandwidth(0.416, 800.0) == pytest.approx(3.777, abs=1e-3)
    assert transparency.analytic_bandwidth(0.416, 800.0, 1.272) == pytest.approx(3.777, rel=1e-3)


def test_first_exit_interpolates_between_bins():
    """The -3 dB crossing is interpolated linearly between the bins that bracket it."""
    f = np.array([1.0, 2.0, 3.0, 4.0])
    assert transparency.first_exit(f, np.array([0.0, -1.0, -5.0, -9.0]), 0.5) == pytest.approx(2.5)
    assert transparency.first_exit(f, np.array([0.0, 0.0, 0.0, 0.0]), 0.5) == np.inf


def test_welch_recovers_a_known_impedance():
    """For F = (m s + b + K/s) V built in the frequency domain the estimate returns T exactly."""
    fs, n = 1000.0, 2**16
    rng = np.random.default_rng(0)
    v = rng.standard_normal(n)
    w = 2 * np.pi * np.fft.rfftfreq(n, 1 / fs)
    w[0] = 1.0
    Z = 0.4 * 1j * w + 1.0 + 800.0 / (1j * w)
    f = np.fft.irfft(np.fft.rfft(v) * Z, n)
    result = transparency.estimate(v, f, 800.0, fs)
    keep = (result.frequency > 1.0) & (result.frequency < 6.0)
    expected = transparency.rigid_open_loop(result.frequency[keep], 0.4, 1.0, 800.0)
    # noise-free, so only the Welch estimate's windowing (leakage across the steep K/s term) remains: < 4 %
    np.testing.assert_allclose(np.abs(result.ratio[keep]), np.abs(expected), rtol=0.04)


@pytest.mark.slow
def test_simulated_rigid_open_loop_matches_the_analytic_curve():
    """The Welch transparency of the ideal rigid open-loop device follows the analytic curve.

    The device has no friction, quantization, noise or lag; it renders an open-loop 800 N/m wall and is pushed
    by the arm with a random intent small enough never to leave the wall, gives |T| = |1 - m w^2/K + j b w/K|
    within 5 % over 1-5 Hz (the Welch windowing error of the noise-free test above, plus variance over 60 s) and
    the analytic 3.78 Hz bandwidth within 3 %.
    """
    p = ideal_device()
    K = 800.0
    arm = p.hands.arm
    offset = 2.0 * (1 / K + 1 / arm.stiffness)
    operator = RandomIntentOperator(arm, 60.0, 1e-3, (0.5, 20.0), 0.001, offset, np.random.default_rng(5))
    log = loop.run(p, make_controller("open_loop", K, p, 20.0), operator, np.random.default_rng(6))
    keep = log.t >= 1.0
    assert (log.x[keep] > 0).all()
    result = transparency.estimate(log.v_meas[keep], log.sensed[keep], K, 1000.0, f_min=1.0)
    band = (result.frequency >= 1.0) & (result.frequency <= 5.0)
    expected = transparency.rigid_open_loop(result.frequency[band], p.device.mass, p.device.viscous, K)
    np.testing.assert_allclose(np.abs(result.ratio[band]), np.abs(expected), rtol=0.05)
    assert result.bandwidth_hz == pytest.approx(transparency.analytic_bandwidth(p.device.mass, K), rel=0.03)


def test_observer_model_tends_to_the_ideal_apparent_mass():
    """As c grows, the low-pass observer model's T tends to that of a device of mass m/(1 + Kf)."""
    f = np.linspace(0.5, 10.0, 50)
    model = transparency.observer_based(f, 0.416, 0.0, 800.0, 1.0, 1e7)
    ideal = transparency.rigid_open_loop(f, 0.416 / 2.0, 0.0, 800.0)
    np.testing.assert_allclose(model, ideal, rtol=1e-4)  # residual lag m/c = 4e-8 s


@pytest.mark.slow
def test_one_dof_observer_is_the_first_order_low_pass_c_over_m():
    """On the slider the transfer from the true external force to the estimate is c/m / (s + c/m).

    References: the continuous-time error law e' = -(c/m) e (the observer's docstring) times the half-sample delay of a
    per-interval residual, within 5 % up to the cut-off c/(2 pi m) = 32 Hz (backward Euler's own warping grows
    with frequency: 2.7 % at 20 Hz, 6 % at 50 Hz); and the exact backward-Euler response
    g / (1 - (1 - g) z^-1), g = cT/(m + cT), within 1 % at every frequency.
    """
    robot = nldob.load_robot("slider")
    robot.set_friction(viscous=0.0, coulomb=0.0)
    m, c, T = 0.416, 83.0, 1e-3
    freqs = np.array([1.0, 5.0, 20.0, 50.0])

    def force(t: float) -> np.ndarray:
        return np.array([np.sum(np.sin(2 * np.pi * freqs * t))])

    traj = nldob.simulate(robot, lambda t, q, v: np.zeros(1), force, [0.0], [0.0], 4.0, dt=T, substeps=10)
    obs = nldob.NonlinearDisturbanceObserver(robot, gain=c, dt=T)
    est = np.empty(traj.t.size)
    for k in range(traj.t.size):
        est[k] = obs.update(traj.q[k], traj.v[k])[0]
        obs.apply(np.zeros(1))
    keep = traj.t >= 1.0  # after the initial transient (time constant m/c = 5 ms)
    t = traj.t[keep]
    for f in freqs:
        phasor = np.exp(-2j * np.pi * f * t)
        measured = np.sum(est[keep] * phasor) / np.sum(np.sin(2 * np.pi * f * t) * phasor)
        continuous = 1.0 / (1.0 + 2j * np.pi * f * m / c) * np.exp(-1j * np.pi * f * T)
        g = c * T / (m + c * T)
        z = np.exp(2j * np.pi * f * T)
        discrete = g / (1.0 - (1.0 - g) / z) * np.exp(-1j * np.pi * f * T) * np.sinc(f * T)
        if f <= c / (2 * np.pi * m):
            assert abs(measured) == pytest.approx(abs(continuous), rel=0.05)
            assert np.angle(measured / continuous, deg=True) == pytest.approx(0.0, abs=5.0)
        assert abs(measured) == pytest.approx(abs(discrete), rel=0.01)
        assert np.angle(measured / discrete, deg=True) == pytest.approx(0.0, abs=1.0)


@pytest.mark.slow
def test_transparency_hand_is_the_candidate_with_the_most_unsaturated_closed_loop_runs():
    """Each candidate's count is its closed-loop runs that reach the amplifier's limit; the chosen has the fewest.

    At 0.5 N of random force the force loop's command (2 N of preload plus 1 + Kf = 3 times the force error) reaches
    the 4 N limit with Fu & Cavusoglu's X grasp (checked on its own run's command); with an amplifier 100 times
    larger nothing saturates and the first candidate, the headline grasp, is kept (ties go to the first).
    """
    p = Parameters()
    name, _, kf, runs, saturated = experiment.choose_hand(p, 15.0, 8.0, 1, (0.5,))
    assert set(saturated) == set(experiment.CANDIDATES) and kf == p.control.closed_loop_force_gain
    assert saturated[name] == min(saturated.values())
    assert saturated[name] == sum(np.abs(log.command[keep]).max() >= 4.0 for _, log, keep in runs)
    x_runs = experiment._runs(p, "closed_loop", p.hands.fu_cavusoglu_x, 15.0, 8.0, 1, (0.5,), kf)
    assert saturated["fu_cavusoglu_x"] == 1 and np.abs(x_runs[0][1].command).max() >= 4.0
    large = p.replace(**{"sensors.saturation": 400.0})
    name, _, _, _, saturated = experiment.choose_hand(large, 15.0, 8.0, 1, (0.5,))
    assert name == experiment.CANDIDATES[0] and set(saturated.values()) == {0}


def test_valid_spread_leaves_out_every_run_that_saturates():
    """The median and range are over the runs whose command never reaches the limit; none valid gives NaN."""
    p = Parameters()
    n = 5000
    keep = np.ones(n, dtype=bool)

    def run(bandwidth: float, peak: float) -> experiment.Run:
        command = np.zeros(n)
        command[10] = peak
        t, x, v, x_meas, v_meas, force, sensed = (np.zeros(n) for _ in range(7))
        log = loop.Log(t, x, v, x_meas, v_meas, force, sensed, command, np.zeros(n), attached=keep)
        estimate = transparency.Transparency(np.zeros(1), np.zeros(1), np.zeros(1), bandwidth)
        return estimate, log, keep

    runs = [run(5.0, 1.0), run(1.2, -4.0), run(7.0, 3.9), run(2.0, 4.0)]
    assert [experiment.saturated_samples(p, r) for r in runs] == [0, 1, 0, 1]
    spread = experiment.valid_spread(p, runs)
    assert (spread.median, spread.low, spread.high) == (6.0, 5.0, 7.0)
    assert np.isnan(experiment.valid_spread(p, runs[1::2]).median)


@pytest.mark.slow
def test_observer_bandwidth_by_gain_falls_with_c_as_the_low_pass_model_does():
    """The observer-based bandwidth at c = 15 exceeds that at c = 500, as in the low-pass observer model.

    Ideal device (no friction, quantization, noise or lag, and an amplifier that does not clip: with the 4 N one
    the X grasp's runs saturate, and saturated runs are left out), the same two intents at both gains: the spread
    is ordered (low <= median <= high) and the slow observer's wider |T| band (the magnitude-only metric shaped by
    the estimate's lag) is reproduced in the direction the model gives (6.76 vs 5.34 Hz).
    """
    p = ideal_device().replace(**{"sensors.saturation": 400.0})
    found = experiment.by_observer_gain(p, "fu_cavusoglu_x", (15.0, 500.0), 20.0, repeats=2)
    grid = np.linspace(0.05, 50.0, 20000)
    model = {
        c: transparency.first_exit(
            grid, 20 * np.log10(np.abs(transparency.observer_based(grid, 0.416, 1.272, 800.0, 1.0, c))), 1.0
        )
        for c in found
    }
    for spread in found.values():
        assert spread.low <= spread.median <= spread.high
    assert model[15.0] > model[500.0]
    assert found[15.0].median > found[500.0].high
