"""The studies' building blocks (plant, wrong models, sensors) and their headline properties."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import nldob
from nldob.apps.validation import studies

QUICK = studies.StudyConfig(duration=1.0, bandwidths_hz=(5.0, 50.0), gain_bandwidths_hz=(0.3, 1000.0))


def _payload_height(robot: nldob.RobotModel, q: np.ndarray) -> float:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    tool = data.oMf[robot.model.getFrameId("tool0")]
    return float(tool.act(np.array([0.0, 0.0, studies.PAYLOAD_OFFSET_M]))[2])


def test_payload_gravity_matches_potential_energy():
    """The payload adds m g dz/dq to G(q): central differences of its height (step 1e-6, error ~1e-9 N m)."""
    nominal = nldob.load_robot("ur5")
    loaded = studies.with_payload(nominal, 2.0)
    q = studies.POSTURE
    eps = 1e-6
    gradient = np.array(
        [(_payload_height(nominal, q + eps * e) - _payload_height(nominal, q - eps * e)) / (2 * eps) for e in np.eye(6)]
    )
    np.testing.assert_allclose(loaded.gravity(q) - nominal.gravity(q), 2.0 * 9.81 * gradient, atol=1e-6)
    assert math.isclose(sum(i.mass for i in loaded.model.inertias) - sum(i.mass for i in nominal.model.inertias), 2.0)


def test_scaled_links_scale_the_dynamics():
    """D(q) and G(q) are linear in the inertial parameters: scaling every link by 1.1 scales both by 1.1."""
    robot = nldob.load_robot("ur5")
    scaled = studies.scaled_links(robot, np.full(6, 1.1))
    q = studies.POSTURE
    np.testing.assert_allclose(scaled.inertia(q), 1.1 * robot.inertia(q), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(scaled.gravity(q), 1.1 * robot.gravity(q), rtol=1e-12, atol=1e-12)


def test_sensor_cases_quantize_and_difference():
    """Quantized angles are on the encoder grid within half a count; velocities are their backward differences."""
    traj = studies.run_plant(studies.plant(), 0.2, studies.joint_push)
    cases = studies.sensor_cases(traj, seed=0)
    for bits in studies.ENCODER_BITS:
        q, v, tau = cases[f"{bits}-bit encoder, differenced velocity"]
        count = 2 * math.pi / 2**bits
        assert np.abs(q - traj.q).max() <= count / 2 + 1e-12
        np.testing.assert_allclose(np.round(q / count), q / count, atol=1e-6)
        np.testing.assert_allclose(v[1:], np.diff(q, axis=0) / 1e-3)
        np.testing.assert_array_equal(tau, traj.tau)
    noisy = cases[f"torque noise {studies.TORQUE_NOISE_NM:g} N m"][2] - traj.tau
    assert 0.8 * studies.TORQUE_NOISE_NM < noisy.std() < 1.2 * studies.TORQUE_NOISE_NM  # 1206 samples: +-5 % at 3 sigma


@pytest.fixture(scope="module")
def model_error():
    return studies.model_error_study(QUICK)


@pytest.mark.slow
def test_bias_at_rest_is_the_gravity_error(model_error):
    """At rest both observers converge to G_model(q) - G(q).

    After 1 s at >= 10 Hz the transient is exp(-2 pi 10) ~ 1e-27 of the start, so what is left is the
    round-off of torques of tens of N m (measured <= 3e-14 N m): tolerance 1e-12 N m.
    """
    for label, case in model_error["cases"].items():
        for kind in studies.DISCRETIZATIONS:
            np.testing.assert_allclose(case[kind]["rest_nm"], case["gravity_error_nm"], atol=1e-12, err_msg=label)


@pytest.mark.slow
def test_exact_model_bias_in_motion_is_small(model_error):
    """With the exact model the in-motion bias is the discretization and Coulomb-reversal error only.

    Measured at most 0.043 N m RMS (NDOB, wrist 3, whose Coulomb step is largest against its inertia);
    tolerance 0.06 N m, a 40 % margin, against biases of tenths of N m from the wrong models.
    """
    for kind in studies.DISCRETIZATIONS:
        assert max(model_error["cases"]["exact model"][kind]["motion_rms_nm"]) < 0.06


@pytest.mark.slow
def test_gain_study_default_steps_sound_at_every_gain():
    """The default discretizations stay finite at every gain and tend to the one-step floor at 1 kHz.

    At 1 kHz of bandwidth the estimate is about the one-step residual, whose error is its discretization
    (measured 0.30 % of the RMS truth for the defaults, against 51 % and 77 % at 0.3 Hz): tolerance 1 %.
    """
    result = studies.gain_study(QUICK)
    for kind, names in studies.DISCRETIZATIONS.items():
        row = result["errors"][kind][names[0]]
        assert all(e is not None for e in row)
        assert row[-1] < 0.01
    assert result["errors"]["ndob"]["euler"][-1] is None  # far beyond its bound: diverges


@pytest.mark.slow
def test_noise_study_tradeoff():
    """Exact samples improve with bandwidth; encoder noise makes the highest bandwidth the worst.

    Torque noise alone is no trade-off at high gain: the estimate tends to the one-step residual,
    whose noise is the torque noise itself, so its error saturates near sqrt(nv) sigma / RMS truth.
    """
    config = studies.StudyConfig(duration=1.0, bandwidths_hz=(2.0, 20.0, 500.0), gain_bandwidths_hz=(1.0,))
    result = studies.noise_study(config)
    for kind in studies.DISCRETIZATIONS:
        exact = result["errors"]["exact samples"][kind]
        assert exact[0] > exact[1] > exact[2]
        encoder = result["errors"][f"{studies.ENCODER_BITS[-1]}-bit encoder, differenced velocity"][kind]
        assert encoder[2] > encoder[1]
        noisy = result["errors"][f"torque noise {studies.TORQUE_NOISE_NM:g} N m"][kind]
        saturation = math.sqrt(6) * studies.TORQUE_NOISE_NM / result["truth_rms_nm"]
        for with_noise, without in zip(noisy, exact, strict=True):  # independent errors add in quadrature; 20 % slack
            assert with_noise < 1.2 * math.hypot(without, saturation)
