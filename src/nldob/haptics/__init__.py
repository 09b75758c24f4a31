"""The paper's 1-DOF haptic experiment in simulation (Gupta & O'Malley 2011, Secs. 3-4).

Modules, in the order data flows: :mod:`~nldob.haptics.parameters` (every
value with unit and source), :mod:`~nldob.haptics.plant` (rigid or two-mass
slider, Karnopp friction, amplifier lag), :mod:`~nldob.haptics.sensors`,
:mod:`~nldob.haptics.operators` (hand models), :mod:`~nldob.haptics.controllers`
(wall, open loop, force feedback, observer-based), :mod:`~nldob.haptics.loop`
(the sampled loop), :mod:`~nldob.haptics.linear` (linearised loop, stability
limits), :mod:`~nldob.haptics.transparency` (Welch bandwidth),
:mod:`~nldob.haptics.experiments` and :mod:`~nldob.haptics.report`.
"""

from nldob.haptics.parameters import Parameters

__all__ = ["Parameters"]
