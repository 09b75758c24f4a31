"""Tests of nldob.apps.paper.report (summary, markdown, figures, write): every number is computed, not written in."""

import dataclasses
import json

import pytest

from nldob.apps.cli import build_parser
from nldob.apps.paper import experiments, report
from nldob.apps.paper.parameters import Parameters
from nldob.apps.paper.report import markdown, summary
from nldob.apps.paper.resolution import FULL, Resolution
from nldob.apps.paper.results import PerController

pytestmark = pytest.mark.slow  # module-scoped fixtures of several seconds (the whole module or none)

#: The smallest run that still fills every report key and figure: one 6 s intent per transparency run (the
#: Welch segment is 4096 samples), one stiffness per stability search, three gains, two points per sweep, the
#: identified friction level only (its searches are reused), a 2-hand grid.
TINY = Resolution(
    name="tiny",
    estimation_s=3.0,
    transparency_s=6.0,
    stability_s=2.0,
    alignment_s=1.0,
    stability_points=1,
    bisections=0,
    gains=3,
    sweep_points=2,
    stability_range=(500.0, 5000.0),
    repeats=1,
    excitations=(0.35,),
    coulomb_levels=(0.24,),
    hand_grid=(2, 1, 1),
    protocol_points=2,
    protocol_pushes=(1.0,),
    protocol_taps=(1.0,),
    protocol_seeds=(0,),
    grid_gains=(15.0, 83.0),
)
FIGURES = (
    "fig2_free_space.png",
    "fig3_wall.png",
    "fig4_transparency.png",
    "stability.png",
    "friction.png",
    "timing.png",
    "observer_gain_tradeoff.png",
    "sensitivity.png",
)
CONTROLLER_KEYS = {"open_loop", "closed_loop", "observer"}


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """The paper's device at the tiny resolution, written to a directory: (results, files)."""
    results = experiments.run_all(Parameters(), TINY)
    return results, report.write(results, tmp_path_factory.mktemp("report"), "test", 0.0)


def test_json_has_exactly_its_keys(base):
    """report.json keeps its original keys and adds exactly the new ones, with numbers (or null) as values."""
    _, files = base
    data = json.loads(files["report.json"].read_text())
    assert set(data) == {
        "stability_n_per_m",
        "transparency_hz",
        "estimation",
        "passivity_bound_n_per_m",
        "analytic_open_loop_transparency_hz",
        "linear_device_alone_n_per_m",
        "linear_device_alone_observer_by_gain_n_per_m",
        "torque_alignment_rms_n",
        "stability_by_hand_n_per_m",
        "paper_grid_interval_n_per_m",
        "friction_sweep",
        "transparency_closed_loop_kf",
        "linear_stability_by_hand_n_per_m",
        "vibration_fraction_by_stiffness",
        "vibration_first_n_per_m",
        "vibration_protocol_hand",
        "stability_headline_hand",
        "van_beek_grip_sweep_n_per_m",
        "transparency_by_observer_gain_hz",
        "passivity_observer",
        "transparency_saturation",
        "transparency_hand",
    }
    for key in ("stability_n_per_m", "transparency_hz", "linear_device_alone_n_per_m", "paper_grid_interval_n_per_m"):
        assert set(data[key]) == CONTROLLER_KEYS
    assert set(data["estimation"]) == {"free_space_rms_n", "wall_rms_n", "lag_ms"}
    assert set(data["stability_by_hand_n_per_m"]) == set(Parameters().hands.named())
    assert all(set(v) == CONTROLLER_KEYS for v in data["stability_by_hand_n_per_m"].values())
    assert set(data["friction_sweep"]) == {"coulomb_n", *(f"{k}_n_per_m" for k in CONTROLLER_KEYS)}
    assert all(len(v) == 1 for v in data["friction_sweep"].values())
    assert len(data["linear_device_alone_observer_by_gain_n_per_m"]) >= 3
    assert set(data["passivity_bound_n_per_m"]) == CONTROLLER_KEYS
    assert set(data["linear_stability_by_hand_n_per_m"]) == set(Parameters().hands.named())
    for hand, limits in data["linear_stability_by_hand_n_per_m"].items():
        for kind, bound in data["passivity_bound_n_per_m"].items():
            assert limits[kind] is None or (bound is not None and limits[kind] >= bound), (hand, kind)
    assert set(data["vibration_fraction_by_stiffness"]) == CONTROLLER_KEYS
    for fractions in data["vibration_fraction_by_stiffness"].values():
        assert all(0.0 <= f <= 1.0 for f in fractions.values())
    assert data["vibration_protocol_hand"] in data["stability_by_hand_n_per_m"]
    assert data["transparency_by_observer_gain_hz"]
    for spread in data["transparency_by_observer_gain_hz"].values():
        assert spread["median"] is None or spread["low"] <= spread["median"] <= spread["high"]
    assert data["analytic_open_loop_transparency_hz"] == pytest.approx(3.777, abs=1e-3)
    assert data["transparency_closed_loop_kf"] == 2.0
    assert data["transparency_hand"]["name"] in data["transparency_hand"]["closed_loop_saturated_runs"]
    for kind, entry in data["transparency_saturation"].items():
        assert len(entry["saturated_samples_by_run"]) == entry["runs"]
        assert entry["valid_runs"] == sum(count == 0 for count in entry["saturated_samples_by_run"])
        assert (data["transparency_hz"][kind] is None) == (entry["valid_runs"] == 0)
    assert set(data["passivity_observer"]) == CONTROLLER_KEYS
    for by_hand in data["passivity_observer"].values():
        assert set(by_hand) == set(Parameters().hands.named())
        for entry in by_hand.values():
            assert entry["runs"] >= 1 and 0 <= entry["active_runs"] <= entry["runs"]
            assert entry["lowest_energy_j"] <= 0.0 and entry["below_bound_active_runs"] == 0


def test_headline_is_one_hand_for_every_controller_and_its_interval(base):
    """stability_n_per_m is the headline hand's row of stability_by_hand_n_per_m (never mixed), with its interval."""
    _, files = base
    data = json.loads(files["report.json"].read_text())
    hand = data["stability_headline_hand"]
    assert data["stability_n_per_m"] == data["stability_by_hand_n_per_m"][hand]
    for kind in CONTROLLER_KEYS:
        low, high = data["paper_grid_interval_n_per_m"][kind]
        ours = data["stability_n_per_m"][kind]
        if ours is None:
            assert high is None
        else:
            assert low <= ours and (high is None or ours <= high)


def test_the_report_reads_every_number_from_the_results(base):
    """Changing numbers in the results changes report.json and report.md accordingly: nothing is written in.

    (That the numbers follow the physics, e.g. the limits scale with b, is tested with the experiments.)
    """
    results, files = base
    checks = dataclasses.replace(results.stability.checks, passivity_bound=1234.5)
    stab = dataclasses.replace(
        results.stability,
        checks=checks,
        linear_device_alone=PerController(111.0, 222.0, 333.0),
        passivity=PerController(1111.0, 2222.0, 3333.0),
    )
    changed = dataclasses.replace(results, stability=stab, observer_gain=42.0)
    data = summary.summary(changed)
    assert data["passivity_bound_n_per_m"] == {"open_loop": 1111.0, "closed_loop": 2222.0, "observer": 3333.0}
    assert data["linear_device_alone_n_per_m"] == {"open_loop": 111.0, "closed_loop": 222.0, "observer": 333.0}
    text = markdown.markdown(changed, "test", 0.0)
    assert "1,234" in text and "| 3,333 |" in text and "open loop 111 N/m" in text and "c = 42 N s/m" in text
    assert "1,234" not in files["report.md"].read_text()


def test_every_figure_is_written(base):
    """All eight PNG figures (Figs. 2, 3, 4, stability, friction, timing, gain trade-off, sensitivity) are written."""
    _, files = base
    for name in FIGURES:
        assert files[name].stat().st_size > 1000


def test_a_coarse_run_says_what_it_cannot_be_trusted_for(base):
    """A run below the full resolution opens with the numbers not to trust; the full resolution does not."""
    results, files = base
    text = files["report.md"].read_text()
    assert "This is a `tiny` run" in text and "Do not trust" in text
    assert "Do not trust" not in "\n".join(markdown.quick_warning(dataclasses.replace(results, resolution=FULL)))


def test_cli_has_the_paper_subcommand():
    """`nldob paper --out DIR --quick` parses to cmd_paper."""
    args = build_parser().parse_args(["paper", "--out", "x", "--quick"])
    assert args.func.__name__ == "cmd_paper" and args.quick and args.out == "x"
