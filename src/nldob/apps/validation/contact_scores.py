r"""Scores of the contact detector on the MuJoCo logs of :mod:`~nldob.apps.validation.contact_eval`.

For each false-alarm rate the detector is calibrated on the calibration logs
(:meth:`nldob.contact.ContactDetector.calibrate`); every event on the
validation logs is a false alarm (reported with its exact Poisson 95 %
interval); each contact log is scored by :func:`score_push` and the pushes
are summarized by :func:`summary`.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np
import pinocchio as pin
import scipy.stats

from nldob.apps.validation.contact_eval import ContactStudy, Logs, PushLog, TruePush, push_shape, simulate_logs
from nldob.contact import ContactDetector
from nldob.io import JointLog
from nldob.model import RobotModel
from nldob.typing import Vector

#: A push is visible when some joint's true torque exceeds this many thresholds (and its link isolable when
#: its own joint's does).
VISIBLE = 1.5


def true_contact(robot: RobotModel, log: JointLog, push: TruePush, time: float) -> tuple[Vector, Vector]:
    """The world point and force of ``push`` at ``time`` (the plant's kinematics at the nearest sample)."""
    k = int(np.argmin(np.abs(log.t - time)))
    model = robot.model
    data = model.createData()
    frame = model.getFrameId(push.link)
    pin.framesForwardKinematics(model, data, robot.configuration(log.position[k]))
    placement = data.oMf[frame]
    force = push_shape(push, time) * (np.asarray(placement.rotation) @ push.force)
    return np.asarray(placement.act(push.point)), force


def score_push(detector: ContactDetector, plant_robot: RobotModel, pushed: PushLog) -> dict[str, Any]:
    """What the detector made of one push: detection, delays, link, point and force errors, extra events.

    ``visible`` is the largest true torque over its threshold on any joint during the push; ``own`` the same on
    the pushed link's joint (below 1 the detector cannot tell the link from its parent). ``consistent``: the
    link found is the pushed one, or one before it whose later joints, up to the pushed link's, all carried
    true torques below their thresholds at the peak (the detector could not see them).
    """
    log, push = pushed.log, pushed.push
    residual, threshold, _ = detector.ratios(log)
    events = detector.events(log, (residual, threshold))
    window = (log.t >= push.onset) & (log.t <= push.end)
    truth_ratio = np.abs(pushed.torque) / threshold
    model = detector.robot.model
    joint = int(model.frames[model.getFrameId(push.link)].parentJoint)
    own = model.idx_vs[joint]
    result: dict[str, Any] = {
        "link": push.link,
        "force_n": float(np.linalg.norm(push.force)),
        "visible": float(truth_ratio[window].max()) if window.any() else 0.0,
        "own": float(truth_ratio[window, own].max()) if window.any() else 0.0,
    }
    during = [e for e in events if e.end >= push.onset and e.start <= push.end + 0.1]
    result["outside"] = len(events) - len(during)
    if not during:
        return {**result, "detected": False}
    event = during[0]
    point, force = true_contact(plant_robot, log, push, event.peak_time)
    found = int(model.frames[model.getFrameId(event.link)].parentJoint)
    k = int(np.argmin(np.abs(log.t - event.peak_time)))
    between = [model.idx_vs[j] for j in model.supports[joint] if j not in model.supports[found]]
    consistent = found == joint or (found in model.supports[joint] and bool((truth_ratio[k, between] < 1.0).all()))
    listed = {int(model.frames[model.getFrameId(link)].parentJoint) for link in event.candidates}
    return {
        **result,
        "detected": True,
        "split": len(during) - 1,
        "start_delay_s": event.start - push.onset,
        "detection_delay_s": event.detected - push.onset,
        "found_link": event.link,
        "link_correct": event.link == push.link,
        "body_correct": found == joint,
        "consistent": consistent,
        "listed": joint in listed or found == joint,
        "confidently_wrong": found != joint and len(event.candidates) <= 1,
        "point_status": event.point_status,
        "localization": event.localization,
        "point_error_m": None if event.point is None else float(np.linalg.norm(event.point - point)),
        "force_error": float(np.linalg.norm(event.force - force) / max(np.linalg.norm(force), 1e-9)),
        "kind": event.kind,
    }


def calibrated(study: ContactStudy, logs: Logs, rate: float) -> ContactDetector:
    """The detector of ``study`` calibrated on the calibration logs for ``rate`` false events per minute."""
    return ContactDetector.calibrate(
        logs.model,
        logs.calibration,
        bandwidth=study.bandwidth_hz,
        observer=study.observer,
        false_alarm_rate=rate,
        geometry=logs.geometry,
    )


def evaluate(study: ContactStudy, logs: Logs, rate: float) -> dict[str, Any]:
    """Calibrate for ``rate`` false events per minute and score the validation and contact logs."""
    detector = calibrated(study, logs, rate)
    held_out = sum(len(detector.events(log)) for log in logs.validation)
    minutes = sum(float(log.t[-1] - log.t[0]) for log in logs.validation) / 60.0
    pushes = [score_push(detector, logs.plant, pushed) for pushed in logs.pushes]
    fit = detector.calibration
    return {
        "rate_per_minute": rate,
        "calibration": str(fit),
        "scale": fit.scale if fit else None,
        "method": fit.method if fit else None,
        "calibration_events": fit.events if fit else None,
        "calibration_minutes": fit.minutes if fit else None,
        "validation_minutes": minutes,
        "validation_events": held_out,
        "validation_interval": poisson_interval(held_out, minutes),
        "thresholds": detector.thresholds.as_dict(),
        "pushes": pushes,
        **summary(pushes),
    }


def poisson_interval(count: int, minutes: float) -> tuple[float, float] | None:
    """Exact (Garwood) 95 % interval of a Poisson rate per minute from ``count`` events in ``minutes``."""
    if minutes <= 0.0:
        return None
    low = 0.0 if count == 0 else float(scipy.stats.chi2.ppf(0.025, 2 * count)) / 2.0
    high = float(scipy.stats.chi2.ppf(0.975, 2 * count + 2)) / 2.0
    return low / minutes, high / minutes


def _quantiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p90": None, "count": 0}
    return {"median": float(np.median(values)), "p90": float(np.quantile(values, 0.9)), "count": len(values)}


def _share(flags: list[bool]) -> float | None:
    return sum(flags) / len(flags) if flags else None


def summary(pushes: list[dict[str, Any]]) -> dict[str, Any]:
    """Rates and error quantiles over the pushes (visible: some joint's true torque above its threshold)."""
    visible = [p for p in pushes if p["visible"] >= VISIBLE]
    found = [p for p in pushes if p["detected"]]
    isolable = [p for p in found if p["own"] >= VISIBLE]
    surface = [p["point_error_m"] for p in found if p["point_error_m"] is not None]
    return {
        "push_count": len(pushes),
        "visible_pushes": len(visible),
        "detection_rate": _share([p["detected"] for p in visible]),
        "missed_visible": [p["visible"] for p in visible if not p["detected"]],
        "start_delay_s": _quantiles([p["start_delay_s"] for p in found]),
        "detection_delay_s": _quantiles([p["detection_delay_s"] for p in found]),
        "link_rate": _share([p["link_correct"] for p in found]),
        "body_rate": _share([p["body_correct"] for p in found]),
        "consistent_rate": _share([p["consistent"] for p in found]),
        "isolable_link_rate": _share([p["body_correct"] for p in isolable]),
        "listed_rate": _share([p["listed"] for p in found]),
        "confidently_wrong": sum(p["confidently_wrong"] for p in found),
        "isolable": len(isolable),
        "localized_rate": _share([p["point_error_m"] is not None for p in found]),
        "point_error_m": _quantiles(surface),
        "point_error_right_body_m": _quantiles(
            [p["point_error_m"] for p in found if p["point_error_m"] is not None and p["body_correct"]]
        ),
        "force_error": _quantiles([p["force_error"] for p in found if p["localization"] != "none"]),
        "outside_events": sum(p["outside"] for p in pushes),
        "collision_rate": _share([p["kind"] == "collision" for p in found]),
    }


def run(study: ContactStudy, progress: Any = None) -> dict[str, Any]:
    """Simulate the logs and evaluate the detector at each false-alarm rate of ``study``."""
    logs = simulate_logs(study, progress)
    results = []
    for rate in study.rates_per_minute:
        if progress is not None:
            progress(f"calibrating for {rate:g} false events/min and scoring")
        results.append(evaluate(study, logs, rate))
    return {"study": asdict(study), "results": results}
