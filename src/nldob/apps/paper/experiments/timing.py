r"""The torque's timing: the observer's alignment test and the limits against the timing.

Alignment. With backward-difference velocity :math:`\tilde v_k = (x_k - x_{k-1})/T`,
a pure mass under a zero-order hold gives
:math:`m(\tilde v_{k+1} - \tilde v_k)/T = (u_k + u_{k-1})/2` exactly: the
observer fed that mean (torque timing :math:`w = 1/2`) sees no residual when
no external force acts. Viscous friction leaves one: the observer takes it
as :math:`b(x_{k+1} - x_{k-1})/(2T)`, which differs from the triangle-weighted
mean of :math:`b\dot x` by the difference of two trapezoid-rule errors,
:math:`bT(\bar a_{k+1/2} - \bar a_{k-1/2})/12 \approx bT(u_k - u_{k-1})/(12m)`.
So with a random torque the estimate's RMS stays below
:math:`bT\,\mathrm{RMS}(\Delta u)/(12m)` (the backward-Euler filter's gain is
at most 1), while :math:`w = 1` leaves :math:`(u_{k-1} - u_k)/2` and
:math:`w = 0` its negative (:func:`alignment`). The test runs the device with
viscous friction only, an ideal encoder and amplifier and no hand.

Sweep. The real DAC timing is unknown, so the linearised limits are computed
against the observer's torque timing :math:`w \in [0, 1]` (a shift of
:math:`(w - 1/2)T` from the consistent mean) and against a DAC delay
:math:`\delta \in [0, T)` with the observer kept at :math:`w = 1/2`.
"""

from __future__ import annotations

import math

import numpy as np

from nldob.apps.paper import linear
from nldob.apps.paper.controllers import aligned_torque, observer_model
from nldob.apps.paper.experiments.stability import device_alone, linear_by_hand
from nldob.apps.paper.parameters import CONSISTENT_TIMING, NO_HAND, Parameters
from nldob.apps.paper.plant import Arm, Plant
from nldob.apps.paper.results import TimingSweep, TorqueAlignment, series_by_hand
from nldob.apps.paper.sensors import saturate
from nldob.observers.nonlinear import NonlinearDisturbanceObserver

#: Timings of the alignment test: the last interval's torque, the consistent mean, the interval before.
ALIGNMENT_TIMINGS = (1.0, CONSISTENT_TIMING, 0.0)
#: Standard deviation of the random torque, held over each sample [N] (clipped to the amplifier's limit).
TORQUE_STD = 1.0
#: The device of the alignment test: viscous friction only, ideal encoder, amplifier and DAC.
ALIGNMENT_DEVICE = {
    "device.coulomb": 0.0,
    "sensors.encoder_resolution": 0.0,
    "sensors.amplifier_lag": 0.0,
    "sensors.dac_delay": 0.0,
}


def alignment(params: Parameters, gain: float, duration: float) -> TorqueAlignment:
    """RMS of the observer's estimate under a random applied torque and no external force, by torque timing."""
    p = params.replace(**ALIGNMENT_DEVICE)
    T = p.control.period
    n = round(duration / T)
    rng = np.random.default_rng(p.seed)
    torque = np.array([saturate(u, p.sensors.saturation) for u in TORQUE_STD * rng.standard_normal(n)])
    plant = Plant(p.device, 0.0, T, p.control.substeps)
    free = Arm(hand=NO_HAND, attached=False)
    x = np.empty(n)
    for k in range(n):
        x[k] = plant.x
        plant.step(float(torque[k]), free)
    v = np.concatenate([[0.0], np.diff(x) / T])
    previous = np.concatenate([[0.0], torque[:-1]])
    rms = {}
    for timing in ALIGNMENT_TIMINGS:
        obs = NonlinearDisturbanceObserver(observer_model(p), gain=gain, dt=T)
        fed = aligned_torque(torque, previous, timing)
        estimate = obs.estimate(x[:, None], v[:, None], fed[:, None])[2:, 0]  # from the first full step
        rms[timing] = float(np.sqrt(np.mean(estimate**2)))
    steps = np.diff(torque)
    bound = p.device.viscous * T / (12.0 * p.device.mass) * math.sqrt(float(np.mean(steps**2)))
    return TorqueAlignment(rms_by_timing=rms, bound_n=bound, torque_rms_n=float(np.sqrt(np.mean(torque**2))))


def timing_sweep(params: Parameters, gain: float, points: int) -> TimingSweep:
    """Linearised limits against the observer's torque timing and against the DAC delay.

    Each hand's own, never the lowest across them (which hides every force-loop effect).
    """
    hands = params.hands.named()
    timings = tuple(float(w) for w in np.linspace(0.0, 1.0, 2 * (points // 2) + 1))
    observer: dict[str, list[float]] = {name: [] for name in hands}
    alone = []
    for w in timings:
        p = params.replace(**{"control.torque_timing": w})
        for name, hand in hands.items():
            observer[name].append(linear.stability_limit(p, "observer", hand, gain))
        alone.append(linear.stability_limit(device_alone(p), "observer", NO_HAND, gain))
    T = params.control.period
    delays = tuple(float(d) for d in np.linspace(0.0, 0.75 * T, max(2, points // 2 + 1)))
    rows = [linear_by_hand(params.replace(**{"sensors.dac_delay": delay}), gain) for delay in delays]
    return TimingSweep(
        timings=timings,
        observer_by_timing={name: tuple(values) for name, values in observer.items()},
        observer_alone_by_timing=tuple(alone),
        dac_delays_ms=tuple(1e3 * d for d in delays),
        by_dac_delay=series_by_hand(rows),
    )
