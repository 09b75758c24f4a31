"""Tests of nldob.identify_dynamics on logs simulated by nldob.simulate (the MuJoCo cases are in _mujoco).

The plant (tests/_identification.py) is a UR5 with links perturbed by up to 20 % and 1 cm, a 2 kg
payload at tool0 and joint friction, tracking sums of sines without contact; the samples are exact, so
what remains in the fits is the identification's own error (filtering, Coulomb chatter in the
simulator at velocity reversals) and, for the split between links and payload, identifiability.
"""

from __future__ import annotations

import numpy as np
import pytest
from _identification import (
    COULOMB,
    PAYLOAD_COM,
    PAYLOAD_MASS,
    VISCOUS,
    free_log,
    fresh_log,
    nominal,
    torque_error,
    true_robot,
)

import nldob
from nldob import inertial
from nldob.exceptions import InvalidParameterError, LogFormatError, LogWarning, UnknownRobotError


def test_payload_only_recovers_the_payload():
    """Links as in the URDF: the payload's mass, centre of mass and inertia and the friction are recovered.

    Measured errors: mass 4e-5 kg, centre of mass 7e-6 m, principal inertias 2e-5 kg m^2, viscous and
    Coulomb terms 0.2 % at most, offsets 5e-4 N m. Bounds: 0.1 % of the mass, 0.5 mm, 1e-4 kg m^2 (2 %
    of the inertias), 2 % of the friction terms (the simulator's Coulomb law chatters at reversals, as in
    tests/test_friction.py) and 2e-3 N m: factors of 4 to 70 above the measured.
    """
    result = nldob.identify_dynamics(nominal(), free_log(links_exact=True), "tool0", only_payload=True)
    payload = result.payload
    assert payload is not None and payload.frame == "tool0"
    assert payload.mass == pytest.approx(PAYLOAD_MASS, rel=1e-3)
    np.testing.assert_allclose(payload.com, PAYLOAD_COM, atol=5e-4)
    np.testing.assert_allclose(np.linalg.eigvalsh(payload.inertia), [3e-3, 4e-3, 5e-3], atol=1e-4)
    np.testing.assert_allclose(result.fit.viscous, VISCOUS, rtol=0.02)
    np.testing.assert_allclose(result.fit.coulomb, COULOMB, rtol=0.02)
    np.testing.assert_allclose(result.fit.offset, 0.0, atol=2e-3)
    assert (result.fit.r2 > 0.99).all() and result.fit.unexcited == ()
    assert result.links.model.inertias[6] == nominal().model.inertias[6]  # the links are kept
    assert "payload at tool0: mass 2.000" in result.report()


@pytest.mark.slow
def test_full_identification_predicts_the_true_dynamics():
    """Perturbed links and an unknown payload: the identified model's torques match the plant's on a new motion.

    On a motion not used in the fit, the RMS difference of inverse dynamics (friction included) from the
    plant's is 7.5e-4 N m for the identified model and 5.9 N m for the nominal URDF (RMS torque 21 N m):
    bounds 0.01 N m and 2 N m. Every identified body is physically consistent. The payload is separable
    from the links only through the priors (a distal link's mass and first moments enter the same base
    parameters), so its mass is checked loosely: measured 1.80 kg, bound 30 %.
    """
    result = nldob.identify_dynamics(nominal(), free_log(), "tool0")
    test = fresh_log()
    assert torque_error(result.robot, true_robot(), test) < 0.01
    assert torque_error(nominal(), true_robot(), test) > 2.0
    assert all(inertial.consistency_margin(pi) > 0 for pi in result.fit.parameters)
    assert result.payload is not None
    assert result.payload.mass == pytest.approx(PAYLOAD_MASS, rel=0.3)
    assert result.fit.base.rank == 36 and len(result.fit.base.names) == 70  # 6 links + payload, 10 each
    np.testing.assert_allclose(result.friction.offsets(result.robot), result.fit.offset)


@pytest.mark.slow
def test_unexcited_parameters_are_reported_and_left_to_the_urdf():
    """With wrist 3 still, the terms only its own equation shows are reported unexcited and stay at the URDF's.

    A still joint's equations are not fitted (at rest its Coulomb friction is indeterminate), so the
    wrist-3 friction and the inertias that act only about its axis are left to the prior: the fit keeps
    the URDF value of Izz (within 2 %: what is left is the pull of the few combinations the other joints
    see) and lists them. The rest is still identified: the model predicts the plant on the same motion.
    """
    log = free_log(duration=8.0, still=5)
    with pytest.warns(LogWarning, match="wrist_3_joint never moves faster than 0.05: its friction is the URDF's"):
        result = nldob.identify_dynamics(nominal(), log)
    listed = "\n".join(result.fit.unexcited)
    for name in ("wrist_3_joint.viscous", "wrist_3_joint.coulomb", "wrist_3_joint.offset", "wrist_3_link.Iyy"):
        assert name in listed
    assert "shoulder" not in listed
    izz = result.fit.parameters[5, 9]
    assert izz == pytest.approx(inertial.parameters(nominal().model.inertias[6])[9], rel=0.02)
    assert np.isnan(result.fit.r2[5]) and (result.fit.r2[:5] > 0.999).all()
    assert "unexcited by the logs (left near the URDF's values)" in result.fit.table()


def test_logs_with_a_gap_are_split():
    """A log with a gap is filtered in two segments (a note says so) and gives the same payload."""
    log = free_log(links_exact=True)
    keep = np.r_[0:5000, 5200 : len(log)]
    gapped = nldob.JointLog(log.t[keep], log.position[keep], log.velocity[keep], log.effort[keep], log.joint_names)
    result = nldob.identify_dynamics(nominal(), [gapped], "tool0", only_payload=True)
    assert any("gap" in note for note in result.notes)
    assert result.payload is not None and result.payload.mass == pytest.approx(PAYLOAD_MASS, rel=1e-3)


def test_bad_inputs():
    """Floating bases, a payload mode without a frame, unknown frames and unfit logs raise clear errors."""
    log = free_log(links_exact=True)
    with pytest.raises(InvalidParameterError, match="fixed-base"):
        nldob.identify_dynamics(nldob.load_robot("ur5", floating_base=True), log)
    with pytest.raises(InvalidParameterError, match="needs a payload_frame"):
        nldob.identify_dynamics(nominal(), log, only_payload=True)
    with pytest.raises(UnknownRobotError, match="no frame 'flange'"):
        nldob.identify_dynamics(nominal(), log, "flange", only_payload=True)
    with pytest.raises(LogFormatError, match="are not slider's"):
        nldob.identify_dynamics(nldob.load_robot("slider"), log)
    short = nldob.JointLog(log.t[:100], log.position[:100], log.velocity[:100], log.effort[:100], log.joint_names)
    with pytest.raises(LogFormatError, match="zero-phase filter needs"):
        nldob.identify_dynamics(nominal(), short)
    with pytest.raises(InvalidParameterError, match="Nyquist"):
        nldob.identify_dynamics(nominal(), log, cutoff_hz=600.0)
    with pytest.raises(LogFormatError, match="one or more JointLog"):
        nldob.identify_dynamics(nominal(), [])


@pytest.mark.slow
def test_short_dropouts_are_bridged_and_the_fit_is_as_good():
    """A log with a 4-9 ms dropout every 0.25-0.35 s keeps nearly every sample and fits as the gap-free log.

    Before, every dropout longer than five steps split the log and 0.3 s was dropped on each side: of this
    12 s log, 2 samples were left. Bridged on the filter's grid, the log keeps at least 95 % of the
    gap-free log's samples (it has 2 % fewer rows), and the payload and friction meet the bounds of
    test_payload_only_recovers_the_payload (measured: 442 of 452 samples, mass off by 4.8e-4 kg).
    """
    from nldob.fit_samples import log_samples

    log = free_log(links_exact=True)
    rng = np.random.default_rng(0)
    keep, k = np.ones(len(log), dtype=bool), 200
    while k < len(log) - 200:
        keep[k : k + rng.integers(4, 10)] = False
        k += int(rng.integers(250, 350))
    dropped = nldob.JointLog(log.t[keep], log.position[keep], log.velocity[keep], log.effort[keep], log.joint_names)
    assert len(log_samples(nominal(), dropped, 10.0)) >= 0.95 * len(log_samples(nominal(), log, 10.0))
    result = nldob.identify_dynamics(nominal(), dropped, "tool0", only_payload=True)
    assert any("dropout(s) up to 0.025 s bridged" in note for note in result.notes)
    payload = result.payload
    assert payload is not None and payload.mass == pytest.approx(PAYLOAD_MASS, rel=1e-3)
    np.testing.assert_allclose(payload.com, PAYLOAD_COM, atol=5e-4)
    np.testing.assert_allclose(result.fit.viscous, VISCOUS, rtol=0.02)
    np.testing.assert_allclose(result.fit.coulomb, COULOMB, rtol=0.02)


@pytest.mark.parametrize("cutoff", [2.0, 10.0, 40.0])
def test_the_edge_is_where_the_filter_stops_reaching_past_it(cutoff):
    """edge_samples(sos) is the least d with under EDGE_WEIGHT of sosfiltfilt's impulse response beyond d.

    The response is computed independently here on a long record (8 s); the edge scales as 1/cutoff
    (about 3.6 cut-off periods).
    """
    import scipy.signal

    from nldob.fit_samples import EDGE_WEIGHT, edge_samples

    sos = scipy.signal.butter(4, cutoff, fs=1000.0, output="sos")
    d = edge_samples(sos)
    impulse = np.zeros(16001)
    impulse[8000] = 1.0
    weight = np.abs(scipy.signal.sosfiltfilt(sos, impulse, padlen=0))

    def beyond(distance: int) -> float:
        return float(weight[: 8000 - distance].sum() + weight[8001 + distance :].sum()) / float(weight.sum())

    assert beyond(d) < EDGE_WEIGHT <= beyond(d - 1)
    assert 3.0 < d * 1e-3 * cutoff < 4.5
