"""Contact events on MuJoCo, an engine that shares no code with Pinocchio: the force acts at a known point.

Quick configurations of the evaluation in ``nldob validate`` (nldob.apps.validation.contact_eval).
"""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the MuJoCo evaluation needs the 'validate' extra")

from nldob.apps.validation import contact_eval, contact_report, contact_scores

pytestmark = pytest.mark.slow  # module-scoped fixtures of several seconds (the whole module or none)


@pytest.fixture(scope="module")
def exact_logs() -> contact_eval.Logs:
    """Noise-free samples, exact model, frictionless plant; 20 s of calibration and three wrist_3 pushes."""
    study = replace(
        contact_eval.ContactStudy(),
        calibration_s=20.0,
        validation_s=0.0,
        free_log_s=20.0,
        pushes=3,
        push_log_s=2.5,
        links=("wrist_3_link",),
        mass_error=0.0,
        friction_factor=1.0,
        viscous=0.0,
        coulomb=0.0,
        encoder_bits=60,
        velocity_noise=0.0,
        torque_noise=0.0,
        observer="momentum",
        seed=3,
    )
    return contact_eval.simulate_logs(study)


STUDY = contact_eval.ContactStudy(observer="momentum", links=("wrist_3_link",), validation_s=0.0)


@pytest.fixture(scope="module")
def result(exact_logs: contact_eval.Logs) -> dict[str, Any]:
    """The detector calibrated for 1 false event/min on the exact logs, and every push scored."""
    return contact_scores.evaluate(STUDY, exact_logs, 1.0)


def test_noise_free_push_is_localized_on_the_pushed_link_within_a_centimetre(result: dict[str, Any]) -> None:
    """With an exact model and noise-free samples, each wrist push is found at its MuJoCo point within 1 cm.

    The momentum observer filters every joint alike, so at the event's peak its residual is J^T times the
    low-passed force (J changes little within the 16 ms time constant) and the point, fixed by the
    torques' ratios with six joints, is the true one up to the MuJoCo-Pinocchio difference (1e-11) and the
    change of J within the lag (a 0.2 rad/s wrist moves 3 mrad in 16 ms, about 1 mm at 0.3 m). The force
    error is then the lag itself, the 20 ms ramp seen through a 16 ms time constant at the peak: < 30 %.
    """
    assert len(result["pushes"]) == 3
    for score in result["pushes"]:
        assert score["detected"] and score["outside"] == 0
        assert score["consistent"]
        if score["own"] > 1.5:
            assert score["body_correct"]
        if score["localization"] == "surface":
            assert score["point_error_m"] < 0.01, score
            assert score["force_error"] < 0.3, score
        assert 0.0 <= score["start_delay_s"] <= 0.02
    assert result["localized_rate"] > 0


def test_report_section_and_json(result: dict[str, Any], tmp_path) -> None:
    """The study's summary renders as a markdown table and a figure, and is plain JSON."""
    data = {"study": asdict(STUDY), "results": [result]}
    lines = contact_report.contact_section(data, "", tmp_path)
    assert lines[0].startswith("## Contact events on MuJoCo") and any(line.startswith("| 1 |") for line in lines)
    assert (tmp_path / "contact_events.png").read_bytes()[:4] == b"\x89PNG"
    json.dumps(data, default=float)
    assert result["detection_rate"] == 1.0 and result["validation_interval"] is None
    assert np.isfinite(result["start_delay_s"]["median"])


def test_skipped_without_mujoco(monkeypatch, tmp_path) -> None:
    """Without MuJoCo the section says why it was skipped."""

    def missing() -> None:
        raise ImportError("no mujoco here")

    monkeypatch.setattr("nldob.apps.validation.mujoco_robot.import_mujoco", missing)
    data, reason = contact_report.run_contact_study(quick=True)
    assert data is None and "no mujoco here" in contact_report.contact_section(data, reason, tmp_path)[2]


def test_panda_hand_pushes_are_never_confidently_on_a_proximal_link() -> None:
    """Pushes on the Panda's hand in MuJoCo: each on the hand's body, or listed with it; the force within 30 %.

    A short version of ContactStudy.flange() (30 s of calibration, 5 pushes). Wherever the event names another
    body, the hand's is among its candidates and no point is given unless the candidates' points agree within
    POINT_SPREAD; the force (the best fit's) is within 30 % of MuJoCo's at the peak (the observer's lag on the
    20 ms ramp, as in the noise-free test, plus the model's 5 % mass error).
    """
    study = replace(contact_eval.ContactStudy.flange(), calibration_s=30.0, pushes=5)
    result = contact_scores.evaluate(study, contact_eval.simulate_logs(study), 1.0)
    assert result["detection_rate"] == 1.0
    for score in result["pushes"]:
        assert score["listed"] and not score["confidently_wrong"], score
        assert score["force_error"] < 0.3, score
        if score["point_error_m"] is not None:
            assert score["point_error_m"] < 0.05 + 0.02, score  # POINT_SPREAD plus one sample spacing
