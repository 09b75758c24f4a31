"""The observer registry (:mod:`nldob.observers.registry`): one spec per observer, read by everything else.

Run as a script, it prints the observer table of ``docs/observers.md`` from the registry.
"""

from __future__ import annotations

import inspect
import math
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any, get_args

import numpy as np
import pytest
from _robots import robot

import nldob
from nldob.apps import cli
from nldob.exceptions import InvalidParameterError
from nldob.observers import registry
from nldob.observers.kalman import rate_for_bandwidth
from nldob.observers.registry import OBSERVERS, ObserverOptions, make_observer, observer_spec
from nldob.observers.spec import COMMON, REQUIRED
from nldob.typing import ObserverName

DOCS = Path(__file__).resolve().parents[1] / "docs" / "observers.md"
DT = 1e-3
#: What each observer needs beside a bandwidth (the Kalman observer's noise, the sine's amplitude).
WITH_BANDWIDTH: dict[str, dict[str, Any]] = {"kalman": {"velocity_noise": 2e-3}, "sliding_mode": {"amplitude": 3.0}}
#: Two robots of different joint types: a prismatic slider, a six-joint revolute arm.
ROBOTS = ("slider", "ur5")


def _log(model: nldob.RobotModel, n: int = 300) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A seeded random smooth log (Q, V, TAU) around the neutral configuration."""
    rng = np.random.default_rng(3)
    t = np.arange(n) * DT
    phase = rng.uniform(0.0, 2.0 * np.pi, model.nv)
    V = 0.3 * np.cos(2.0 * np.pi * 1.5 * t[:, None] + phase)
    angles = np.cumsum(V, axis=0) * DT
    Q = np.array([model.from_joint_angles(row) for row in angles]) if model.accepts_joint_angles else angles
    TAU = rng.normal(0.0, 1.0, (n, model.nv))
    return Q, V, TAU


def observer_table() -> str:
    """The Markdown table of the observers, as ``docs/observers.md`` shows it, from the registry."""
    rows = [
        "| `--observer` | class | model of `d` | estimate in continuous time | discretizations (default first) "
        "| parameters |",
        "|---|---|---|---|---|---|",
    ]
    for spec in OBSERVERS.values():
        described = []
        for parameter in spec.parameters:
            unit = parameter.unit if parameter.linear_unit is None else f"{parameter.unit}, {parameter.linear_unit}"
            default = (
                "required"
                if parameter.required
                else "optional"
                if parameter.default is None
                else f"default {parameter.default}"
            )
            described.append(f"`{parameter.name}` [{unit}] ({default})")
        discretizations = ", ".join(f"`{name}`" for name in spec.discretizations)
        rows.append(
            f"| `{spec.name}` | `{spec.cls.__name__}` | {spec.disturbance} | {spec.summary} | {discretizations} "
            f"| {'; '.join(described)} |"
        )
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize("source", ROBOTS)
@pytest.mark.parametrize("name", list(OBSERVERS))
def test_every_observer_builds_from_its_bandwidth(name, source):
    """Each spec's class builds from a bandwidth (by make_observer and by the class), runs, and reports it back.

    The cut-offs its spec gives for the keywords the bandwidth mapped to contain the bandwidth asked for
    as the slowest (the NDOB's heaviest direction; every joint for the rate observers; the Kalman filter's
    closed-form cut-off, inverted independently of the mapping, per joint at the neutral inertia).
    """
    model, spec = robot(source), observer_spec(name)
    extra = WITH_BANDWIDTH.get(name, {})
    built = make_observer(model, name, DT, bandwidth_hz=4.0, **extra)
    assert type(built) is spec.cls
    cls: Any = spec.cls  # each class has its own keywords, beyond the base's
    direct = cls(model, DT, bandwidth_hz=4.0, **extra)
    Q, V, TAU = _log(model)
    np.testing.assert_array_equal(built.estimate(Q, V, TAU), direct.estimate(Q, V, TAU))
    assert np.isfinite(built.estimate(Q, V, TAU)).all()
    if spec.cutoffs is not None:
        keywords = {**extra, **spec.from_bandwidth(model, 4.0, DT, extra), "dt": DT}
        slowest, fastest = spec.cutoffs(model, keywords)
        assert slowest == pytest.approx(4.0, rel=1e-12) and fastest >= slowest * (1 - 1e-12)


def test_names_are_the_typing_literal_and_the_cli_choices():
    """The registry's names equal ``typing.ObserverName``'s literal and ``nldob estimate --observer``'s choices."""
    parser = cli.build_parser()
    sub = next(action for action in parser._actions if action.dest == "command")
    estimate = sub.choices["estimate"]  # type: ignore[index]
    choices = next(action.choices for action in estimate._actions if action.dest == "observer")
    assert tuple(OBSERVERS) == get_args(ObserverName) == tuple(choices)
    assert registry.CONTACT_OBSERVERS == nldob.contact.detector.CONTACT_OBSERVERS
    assert registry.GAINLESS == nldob.estimation.GAINLESS


def test_every_parameter_has_a_unit_and_one_meaning():
    """Every parameter has a unit and a one-line description; a name two observers share has one unit."""
    units: dict[str, tuple[str, str | None]] = {}
    for spec in OBSERVERS.values():
        assert spec.default_discretization == spec.discretizations[0]
        assert spec.needs_gain == ("gain" in spec.names)
        for parameter in spec.parameters:
            assert parameter.unit and parameter.description and "\n" not in parameter.description
            if parameter.name != "gain":
                assert units.setdefault(parameter.name, (parameter.unit, parameter.linear_unit)) == (
                    parameter.unit,
                    parameter.linear_unit,
                )


def test_one_constructor_shape():
    """Every class takes (robot, dt) positionally, then keywords only: the common ones and its spec's parameters."""
    for spec in OBSERVERS.values():
        signature = inspect.signature(spec.cls.__init__)
        positional = [p.name for p in signature.parameters.values() if p.kind is p.POSITIONAL_OR_KEYWORD]
        keywords = {p.name for p in signature.parameters.values() if p.kind is p.KEYWORD_ONLY}
        assert positional == ["self", "robot", "dt"]
        assert set(COMMON) - {"gain"} <= keywords and set(spec.names) <= keywords
        assert ("gain" in keywords) == spec.needs_gain
        for parameter in spec.parameters:  # the declared defaults are the constructor's
            if not parameter.required:
                assert signature.parameters[parameter.name].default == parameter.default


def test_the_options_carry_every_parameter():
    """``ObserverOptions`` (the command line's figures) has a field for every observer parameter but the gain."""
    assert {field.name for field in fields(ObserverOptions)} == set(registry.parameters())
    options = ObserverOptions(order=3, velocity_noise=1e-3, rate_bound=5.0)
    assert options.for_observer("higher_order") == {"order": 3}
    assert options.for_observer("kalman") == {"torque_noise": 0.0, "velocity_noise": 1e-3}


def test_a_parameter_of_another_observer_is_refused_in_one_line():
    """A parameter of another observer is refused in one line naming its owner; an unknown one is a TypeError."""
    ur5 = robot("ur5")
    with pytest.raises(InvalidParameterError, match="order is a parameter of higher_order, not of the ndob") as caught:
        make_observer(ur5, "ndob", DT, gain=50.0, order=3)
    assert "\n" not in str(caught.value)
    with pytest.raises(InvalidParameterError, match="velocity_noise is a parameter of kalman"):
        make_observer(ur5, "sliding_mode", DT, rate_bound=5.0, velocity_noise=1e-3)
    with pytest.raises(InvalidParameterError, match="has no gain"):
        make_observer(ur5, "kalman", DT, gain=5.0, velocity_noise=1e-3, disturbance_rate=2.0)
    with pytest.raises(TypeError, match="damping"):
        make_observer(ur5, "ndob", DT, gain=50.0, damping=2.0)
    with pytest.raises(InvalidParameterError, match="not one of ndob, momentum") as unknown:
        observer_spec("luenberger")
    assert "\n" not in str(unknown.value)


@pytest.mark.parametrize("source", ROBOTS)
def test_bandwidth_gives_the_observer_of_the_equivalent_gain(source):
    """``bandwidth_hz=f`` estimates bit for bit as the gain computed independently for f.

    NDOB: c of ``gain_for_bandwidth``; momentum and higher order: 2 pi f; Kalman: ``rate_for_bandwidth`` at the
    neutral inertia; sliding mode: the rate bound 2 pi f A of a sine of amplitude A.
    """
    model, f = robot(source), 6.0
    inertia = model.inertia(model.neutral())
    equivalent: dict[str, dict[str, Any]] = {
        "ndob": {"gain": nldob.gain_for_bandwidth(model, f, DT).gain},
        "momentum": {"gain": 2.0 * math.pi * f},
        "higher_order": {"gain": 2.0 * math.pi * f},
        "kalman": {"velocity_noise": 2e-3, "disturbance_rate": rate_for_bandwidth(inertia, f, 2e-3, 0.0, DT)},
        "sliding_mode": {"rate_bound": 2.0 * math.pi * f * 3.0},
    }
    assert set(equivalent) == set(OBSERVERS)
    Q, V, TAU = _log(model)
    for name, keywords in equivalent.items():
        spec = observer_spec(name)
        cls: Any = spec.cls
        by_bandwidth = cls(model, DT, bandwidth_hz=f, **WITH_BANDWIDTH.get(name, {}))
        by_gain = cls(model, DT, **keywords)
        assert repr(by_bandwidth) == repr(by_gain) or name == "higher_order"
        np.testing.assert_array_equal(by_bandwidth.estimate(Q, V, TAU), by_gain.estimate(Q, V, TAU), err_msg=name)


def test_gain_and_bandwidth_are_exclusive():
    """Both a gain and a bandwidth, or neither, is refused in one line naming the class."""
    ur5 = robot("ur5")
    for spec in OBSERVERS.values():
        if not spec.needs_gain:
            continue
        cls: Any = spec.cls
        with pytest.raises(InvalidParameterError, match=f"{spec.cls.__name__} needs exactly one"):
            cls(ur5, DT, gain=5.0, bandwidth_hz=5.0)
        with pytest.raises(InvalidParameterError, match="got neither"):
            cls(ur5, DT)


def test_the_ndob_spec_agrees_with_the_workspace_analysis():
    """The NDOB spec's gain and cut-offs are those of ``observer_gain`` (over the same configurations)."""
    ur5, spec = robot("ur5"), observer_spec("ndob")
    setting = nldob.observer_gain(ur5, "ndob", 5.0, DT)
    assert spec.from_bandwidth(ur5, 5.0, DT, {}) == {"gain": setting.gain}
    assert spec.cutoffs is not None
    assert spec.cutoffs(ur5, {"gain": setting.gain, "dt": DT}) == pytest.approx(setting.range_hz, rel=1e-12)


def test_the_docs_table_is_the_registry():
    """``docs/observers.md`` shows the table generated from the registry (``python tests/test_registry.py``)."""
    assert observer_table() in DOCS.read_text(encoding="utf-8")


def test_required_marks_the_parameters_without_default():
    """A required parameter is the constructor's only way to its figure: REQUIRED is never a real default."""
    for spec in OBSERVERS.values():
        for parameter in spec.parameters:
            assert (parameter.default is REQUIRED) == parameter.required


if __name__ == "__main__":
    sys.stdout.write(observer_table())
