"""Tests of nldob.apps.paper.experiments.stability: vibration detection, the searches and the paper's grid."""

import math

import pytest

from nldob.apps.paper import linear, passivity
from nldob.apps.paper.experiments import stability
from nldob.apps.paper.parameters import Hand, Parameters
from nldob.apps.paper.resolution import Resolution

#: Three grid points over 500-5000 N/m, one bisection, 2 s runs.
COARSE = Resolution(name="coarse", stability_s=2.0, stability_points=3, bisections=1, stability_range=(500.0, 5000.0))


def test_grid_interval_reads_a_limit_as_the_papers_tested_stiffnesses():
    """A limit reads as (previous tested, first tested >= it]; 0 as (0, 800]; above the grid or inf as (3200, None)."""
    assert stability.grid_interval(2455.0) == (2400.0, 3200.0)
    assert stability.grid_interval(2400.0) == (1600.0, 2400.0)
    assert stability.grid_interval(0.0) == (0.0, 800.0)
    assert stability.grid_interval(5000.0) == (3200.0, None)
    assert stability.grid_interval(math.inf) == (3200.0, None)


def test_force_feedback_buzz_with_a_heavy_hand_is_detected_and_a_stable_wall_is_not():
    """Force feedback with the arm buzzes and is detected; the open loop at 800 N/m does not vibrate.

    The arm (0.554 kg > m/(Kf - 1)) makes the force loop buzz at the sampling rate: far below an encoder count of
    motion, but a saturated command, which the detector catches.
    """
    p = Parameters()
    assert stability.sustained(p, stability.exciting_run(p, "closed_loop", 800.0, 15.0, 2.0, p.hands.arm))
    assert not stability.sustained(p, stability.exciting_run(p, "open_loop", 800.0, 15.0, 2.0, p.hands.arm))


def test_frictionless_nonlinear_limit_lies_just_below_the_linear_one():
    """Without Coulomb friction the nonlinear open-loop limit sits within 12 % below the linearised one.

    The detector flags decays slower than 0.1 /s, about 2 (m + m_h) 0.1 / t_d = 150 N/m early for the light grasp
    (6 %); the coarse search (one bisection of a factor-3.2 step) resolves a factor 1.8, so the check is that the
    search's bracket holds the linearised limit, within that bias.
    """
    p = Parameters().replace(**{"device.coulomb": 0.0})
    hand = Hand(mass=0.02, damping=0.2, stiffness=50.0)  # a light test hand, rigid grip
    search = stability.nonlinear_limit(p, "open_loop", 15.0, COARSE, hand)
    lin = linear.stability_limit(p, "open_loop", hand)
    stable_below = max(K for K, found in search.tried if not found)
    assert stable_below < lin and 0.88 * lin < search.limit


@pytest.mark.slow
def test_lowest_search_prunes_without_missing_the_minimum():
    """The pruned search over hands returns the minimum of the full per-hand searches, and its hand."""
    p = Parameters().replace(**{"device.coulomb": 0.0})
    hands = p.hands.named()
    full = {name: stability.nonlinear_limit(p, "open_loop", 15.0, COARSE, hand).limit for name, hand in hands.items()}
    search, hand = stability.lowest_search(p, "open_loop", 15.0, COARSE)
    limit = search.limit
    assert limit == pytest.approx(min(full.values())) and full[hand] == pytest.approx(limit)


def test_checks_are_the_closed_forms():
    """2b/T, b/(1.5T), 2b/((1+Kf)T) for both controllers, m/(Kf - 1) and 2 f_c/Δ, and the linearised loop's values."""
    p = Parameters()
    checks = stability.checks(p, 15.0)
    assert checks.passivity_bound == pytest.approx(2544.0)
    assert checks.delay_bound == pytest.approx(848.0)
    assert checks.force_feedback_bound == pytest.approx(848.0) and checks.observer_bound == pytest.approx(1272.0)
    assert checks.hand_mass_limit == pytest.approx(0.416)
    assert checks.linear_open_loop == pytest.approx(2544.0, rel=2e-3)
    assert checks.linear_one_sample_delay == pytest.approx(848.0, rel=2e-3)


@pytest.mark.slow
def test_vibration_map_without_friction_flips_around_the_linearised_limit():
    """Frictionless, unquantized, noiseless: no run vibrates at 0.7x the linearised limit and every run at 2x.

    Without friction the loop in contact is the linearised one, so below its limit nothing vibrates whatever the
    push, tap or seed, and well above it everything does; in between, the unilateral wall (contact lost on the
    way out) lets low pushes escape within a 5 s run (at 1.1x and 1.5x, 0.5 N does not vibrate, 2 N does), which
    is why the protocol reports fractions. The lowest vibrating stiffness is the first with a nonzero fraction.
    """
    changes = {
        "device.coulomb": 0.0,
        "sensors.encoder_resolution": 0.0,
        "sensors.force_noise": 0.0,
        "sensors.force_resolution": 0.0,
    }
    p = Parameters().replace(**changes)
    hand = p.hands.fu_cavusoglu_x
    lin = linear.stability_limit(p, "open_loop", hand, 15.0)
    res = Resolution(
        name="tiny",
        stability_s=5.0,
        stability_range=(0.7 * lin, 2.0 * lin),
        protocol_points=2,
        protocol_pushes=(0.5, 2.0),
        protocol_taps=(1.0,),
        protocol_seeds=(0, 1),
    )
    found = stability.vibration_map(p, 15.0, res)
    assert found.hand == "fu_cavusoglu_x" and found.runs == 4
    assert found.fraction.open_loop == (0.0, 1.0)
    assert found.first.open_loop == pytest.approx(2.0 * lin)
    for kind in ("closed_loop", "observer"):
        assert all(0.0 <= f <= 1.0 for f in found.fraction[kind])
        assert (found.first[kind] == math.inf) == (max(found.fraction[kind]) == 0.0)


def test_grip_sweep_spans_the_range_with_the_arm_and_its_grip_damping():
    """The sweep runs over Fu & Cavusoglu's 95 % grip range (228-1043 N/m), van Beek's arm behind each k1.

    Each keeps the compliant arm's own grip damping; the arm behind the stiffest grip is nearer the rigid arm.
    """
    p = Parameters()
    arm = p.hands.van_beek_arm_compliant
    sweep = stability.grip_sweep(p, 14.9, points=3)
    grips = list(sweep)
    assert grips[0] == pytest.approx(228.0) and grips[-1] == pytest.approx(1043.0)
    soft = linear.stability_limit(p, "open_loop", arm.with_grip(228.0, arm.grip_damping), 14.9)
    assert sweep[grips[0]].open_loop == pytest.approx(soft)
    rigid = linear.stability_limit(p, "open_loop", p.hands.arm, 14.9)
    assert abs(sweep[grips[-1]].open_loop - rigid) < abs(sweep[grips[0]].open_loop - rigid)


def test_passivity_observer_on_runs_either_side_of_the_open_loop_bound():
    """Below the open loop's passivity bound a run's E_obs stays above minus its allowance; far above, it is active.

    At 1000 N/m (the port is passive there: the bound is 2068 at the headline conditions) the X grasp's run with
    friction, quantization and noise never falls below -allowance. Frictionless and unquantized (the allowance is
    then the sampling's alone), twice the X grasp's linearised limit leaves a sustained vibration whose energy the
    grasp's damping takes out of the device: E_obs falls well below zero, beyond the allowance.
    """
    p = Parameters()
    hand = p.hands.fu_cavusoglu_x
    log = stability.exciting_run(p, "open_loop", 1000.0, 15.0, 2.0, hand)
    below = stability.port_energy(p, "open_loop", 1000.0, 15.0, log, stability.sustained(p, log))
    assert passivity.passive(p, "open_loop", 1000.0, 15.0)
    assert not below.active and below.lowest_j + below.allowance_j >= 0.0
    ideal = p.replace(**{"device.coulomb": 0.0, "sensors.encoder_resolution": 0.0})
    K = 2.0 * linear.stability_limit(ideal, "open_loop", hand, 15.0)
    log = stability.exciting_run(ideal, "open_loop", K, 15.0, 3.0, hand)
    above = stability.port_energy(ideal, "open_loop", K, 15.0, log, stability.sustained(ideal, log))
    assert above.vibrated and above.active and above.lowest_j < -5.0 * above.allowance_j
