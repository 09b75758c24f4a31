r"""Friction at micro-motion: what the Coulomb friction does to the nonlinear limits.

Describing function. A contact oscillation :math:`x = A\sin\omega t` against
a sampled wall with a total delay :math:`t_d` (half a sample of zero-order
hold, plus the DAC delay and the amplifier lag) gains per cycle
:math:`\pi\omega(K t_d - b - b_h)A^2` from the wall's negative damping
:math:`K t_d`, while Coulomb friction takes :math:`4 f_c A`. It can grow only
from amplitudes above

.. math::

    A^* = \frac{4 f_c}{\pi\omega\,(K t_d - b - b_h)}, \qquad \omega = \sqrt{\frac{K + k_h}{m + m_h}},

(:func:`needed_amplitude`), to be compared with the largest penetration the
amplifier can hold, :math:`F_{max}/K`. The study sweeps :math:`f_c` from 0 to
the identified value and runs Dahl's pre-sliding model, in which micro-motion
is elastic instead of stuck.
"""

from __future__ import annotations

import math

from nldob.apps.paper.controllers import CONTROLLERS
from nldob.apps.paper.experiments.stability import PAPER_GRID, lowest_search
from nldob.apps.paper.parameters import Hand, Parameters
from nldob.apps.paper.resolution import Progress, Resolution
from nldob.apps.paper.results import FrictionStudy, NonlinearSearch, PerController, lowest_hand


def needed_amplitude(params: Parameters, hand: Hand, stiffness: float, ideal_amplifier: bool = False) -> float:
    """A* [m] for the open loop at ``stiffness`` with ``hand``; ``inf`` where the wall adds no net energy."""
    T = params.control.period
    lag = 0.0 if ideal_amplifier else params.sensors.amplifier_lag + params.sensors.dac_delay
    net = stiffness * (0.5 * T + lag) - params.device.viscous - hand.damping
    if net <= 0.0:
        return math.inf
    spring = 1.0 / hand.compliance  # the hand's static stiffness (the grip in series with the arm)
    omega = math.sqrt((stiffness + spring) / (params.device.mass + hand.mass))
    return 4.0 * params.device.coulomb / (math.pi * omega * net)


def lowest_all(
    params: Parameters, gain: float, resolution: Resolution
) -> tuple[PerController[NonlinearSearch], PerController[str]]:
    """The search with the lowest nonlinear limit across hands of each controller, and the hands giving them."""
    found = {kind: lowest_search(params, kind, gain, resolution) for kind in CONTROLLERS}
    return PerController.build(lambda kind: found[kind][0]), PerController.build(lambda kind: found[kind][1])


def lowest_of(
    searches: dict[str, PerController[NonlinearSearch]],
) -> tuple[PerController[NonlinearSearch], PerController[str]]:
    """The same from searches already made for every hand."""
    hands = lowest_hand({hand: per.map(lambda search: search.limit) for hand, per in searches.items()})
    return PerController.build(lambda kind: searches[hands[kind]][kind]), hands


def friction_study(
    params: Parameters,
    gain: float,
    resolution: Resolution,
    progress: Progress,
    identified: dict[str, PerController[NonlinearSearch]],
) -> FrictionStudy:
    """The Coulomb sweep and the Dahl variant (lowest across hands), and A* at the paper's highest K.

    ``identified`` holds the searches already made with the device's own friction; they are reused for the
    level equal to it.
    """
    lows, who = [], []
    for level in resolution.coulomb_levels:
        if level == params.device.coulomb and params.device.friction == "karnopp":
            low, hand = lowest_of(identified)
        else:
            progress(f"friction: nonlinear searches with f_c = {level:g} N")
            changed = params.replace(**{"device.coulomb": level, "device.friction": "karnopp"})
            low, hand = lowest_all(changed, gain, resolution)
        lows.append(low)
        who.append(hand)
    progress(f"friction: nonlinear searches with Dahl friction, z_p = {1e6 * params.device.presliding:g} um")
    dahl, dahl_hands = lowest_all(params.replace(**{"device.friction": "dahl"}), gain, resolution)
    stiffness = PAPER_GRID[-1]
    return FrictionStudy(
        coulomb_n=tuple(resolution.coulomb_levels),
        by_coulomb=PerController.build(lambda kind: tuple(low[kind].limit for low in lows)),
        hands_by_coulomb=PerController.build(lambda kind: tuple(hand[kind] for hand in who)),
        quiet_above_by_coulomb=PerController.build(lambda kind: tuple(low[kind].quiet_above for low in lows)),
        presliding_m=params.device.presliding,
        dahl=dahl.map(lambda search: search.limit),
        dahl_hands=dahl_hands,
        needed_amplitude_m={
            name: needed_amplitude(params, hand, stiffness) for name, hand in params.hands.named().items()
        },
        largest_penetration_m=params.sensors.saturation / stiffness,
        stiffness=stiffness,
    )
