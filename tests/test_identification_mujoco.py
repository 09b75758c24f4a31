"""Model-error cases on MuJoCo, an engine independent of Pinocchio: identification removes the model error.

nldob.apps.model_error (quick): a UR5 with links perturbed by up to 20 % and 1 cm, a 2 kg payload at
tool0 and viscous friction, written as a URDF and simulated by MuJoCo; identified from a 6 s
contact-free excitation with the nominal URDF as prior; then pushed at the tool (30 N, 15 N) and
estimated by the NDOB at 10 Hz with each model. Also the timing property of derived velocities on a
MuJoCo log. Skipped without the optional 'validate' extra.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the MuJoCo model-error cases need the optional 'validate' extra")

import nldob
from nldob.apps import model_error
from nldob.apps.validation.mujoco_robot import MujocoRobot
from nldob.apps.validation.mujoco_sim import Push, simulate_mujoco
from nldob.timing import matched_torque

pytestmark = pytest.mark.slow  # module-scoped fixtures of several seconds (the whole module or none)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The quick study on MuJoCo (about 15 s)."""
    return model_error.run(tmp_path_factory.mktemp("model_error"), engine="mujoco", quick=True)


def test_identified_model_estimates_like_the_true_one(study):
    """With the identified URDF the estimate is within 2 % of the true model's error, 10x below the nominal's.

    Measured (RMS after 0.3 s): joint torque 0.2447 N m (identified) vs 0.2447 (true) vs 5.77 (nominal
    URDF); tool force 0.698 N vs 0.698 vs 17.2 N. What is left with the true model is the observer's
    10 Hz lag on the presses. Bounds: identified <= 1.02 x true; nominal >= 10 x identified.
    """
    estimates = study["estimates"]
    identified, true, nominal = (
        estimates["identified (links + payload)"],
        estimates["true model"],
        estimates["nominal URDF"],
    )
    for key in ("joint_rms_nm", "force_rms_n"):
        assert identified[key] <= 1.02 * true[key], key
        assert nominal[key] >= 10.0 * identified[key], key
    assert estimates["payload only (nominal links)"]["joint_rms_nm"] < 0.2 * nominal["joint_rms_nm"]


def test_payload_recovered(study):
    """The payload's mass and centre of mass, within stated tolerances, when the links are the URDF's.

    Payload-only fit on a robot whose links are the URDF's: measured 2.0000003 kg and 3e-8 m; bounds
    0.5 % and 1 mm (a real log's noise and friction at rest are the margin). With perturbed links the
    payload is not separable from the distal links (their masses and first moments enter the same base
    parameters): the full fit splits the lumped end body by the priors (measured 1.75 kg, centre of mass
    7 mm off here; 1.82 kg and 3 cm on the 20 s run of docs/validation.md), so only its torques are
    checked (test above) and its mass loosely (30 %).
    """
    truth_mass, truth_com = study["payload"]["mass_kg"], np.array(study["payload"]["com_m"])
    exact = study["identification"]["payload only, exact links"]
    assert exact["payload_mass_kg"] == pytest.approx(truth_mass, rel=5e-3)
    np.testing.assert_allclose(exact["payload_com_m"], truth_com, atol=1e-3)
    full = study["identification"]["full"]
    assert full["payload_mass_kg"] == pytest.approx(truth_mass, rel=0.3)
    assert full["r2_min"] > 0.999 and full["unexcited"] == 0


def test_timing_property_on_mujoco():
    """MuJoCo UR5 under random torques: with derived velocities the matched torque removes the spurious estimate.

    No push; velocities are numpy.gradient of the positions (what the readers derive); the NDOB with the
    true model. MuJoCo integrates RK4 at 0.25 ms under the held torque, so the pairing is exact only to
    the observer's discretization floor: measured 1.5e-5 of the estimate with tau_{k-1} (0.9 N m); bound 2 %.
    """
    ur5 = nldob.load_robot("ur5")
    sim = MujocoRobot(ur5, timestep=2.5e-4)
    kicks = np.random.default_rng(7).normal(0.0, 3.0, (1001, 6))
    kicks[0] = 0.0  # the log starts at rest
    diagonal = np.diag(ur5.inertia(model_error.POSTURE))
    wn = 2 * math.pi * 3.0
    hold = sim.gravity_pd(lambda t: (model_error.POSTURE, np.zeros(6)), kp=wn**2 * diagonal, kd=2 * wn * diagonal)

    def torque(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.asarray(hold(t, q, v) + kicks[round(t / 1e-3)])

    still = Push("tool0", np.zeros(3), lambda t: np.zeros(3))
    run = simulate_mujoco(sim, torque, still, model_error.POSTURE, np.zeros(6), 1.0).trajectory
    V = np.asarray(np.gradient(run.q, 1e-3, axis=0))
    observer = nldob.NonlinearDisturbanceObserver(ur5, gain=nldob.gain_for_bandwidth(ur5, 10.0).gain)
    naive = observer.estimate(run.q, V, run.tau)[:-1]  # the last sample has a one-sided velocity
    matched = observer.estimate(run.q, V, matched_torque(run.tau, "central_difference"))[:-1]
    assert np.sqrt(np.mean(naive**2)) > 0.1
    assert np.sqrt(np.mean(matched**2)) < 0.02 * np.sqrt(np.mean(naive**2))
