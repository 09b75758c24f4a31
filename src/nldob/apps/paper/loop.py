r"""The sampled haptic loop: operator, plant, sensors, controller, amplifier.

At each sample :math:`t_k = kT`:

1. the operator's action for the coming interval is read;
2. the encoder and the force sensor sample the plant (:math:`\tilde x_k`,
   :math:`\tilde v_k`, :math:`\tilde F_{s,k}`);
3. the controller computes :math:`u_k`, the amplifier clips it to
   :math:`\pm F_{max}`, and the controller is told the clipped value (the
   torque applied from :math:`t_k` on);
4. the plant is integrated over the interval, :math:`u_{k-1}` held until the
   DAC delay and :math:`u_k` after it (:mod:`nldob.apps.paper.plant`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nldob.apps.paper.controllers import Controller
from nldob.apps.paper.operators import Operator
from nldob.apps.paper.parameters import Parameters
from nldob.apps.paper.plant import Plant
from nldob.apps.paper.sensors import Encoder, ForceSensor, saturate
from nldob.typing import Vector


@dataclass(frozen=True)
class Log:
    """One row per sample.

    Attributes:
        t: Sample times [s].
        x: True handle position [m].
        v: True handle velocity [m/s].
        x_meas: Encoder position [m].
        v_meas: Backward-difference velocity [m/s].
        force: True force of the hand on the handle [N].
        sensed: Force-sensor reading [N].
        command: Saturated command, applied from sample k to k+1 [N].
        estimate: The controller's observer estimate (NaN without one) [N].
        attached: Whether the hand held the handle.
    """

    t: Vector
    x: Vector
    v: Vector
    x_meas: Vector
    v_meas: Vector
    force: Vector
    sensed: Vector
    command: Vector
    estimate: Vector
    attached: np.ndarray


def run(params: Parameters, controller: Controller, operator: Operator, rng: np.random.Generator) -> Log:
    """Simulate the loop for the operator's duration.

    Args:
        params: Device, sensors and control parameters.
        controller: The controller (fresh: it keeps state).
        operator: The operator (its length sets the duration).
        rng: Random generator of the force-sensor noise.

    Returns:
        The sampled log.
    """
    period = params.control.period
    sensors = params.sensors
    plant = Plant(
        params.device, sensors.amplifier_lag, period, params.control.substeps, operator.start, sensors.dac_delay
    )
    encoder = Encoder(params.sensors.encoder_resolution, period)
    sensor = ForceSensor(params.sensors, rng)
    limit = params.sensors.saturation
    n = len(operator)
    if n:
        plant.rest_hand(operator.arm(0))
    rows = np.empty((n, 9))
    for k in range(n):
        arm = operator.arm(k)
        force = plant.hand_force(arm)
        x_meas, v_meas = encoder.read(plant.x)
        sensed = sensor.read(force)
        command = saturate(controller.command(x_meas, v_meas, sensed), limit)
        controller.applied(command)
        rows[k] = (k * period, plant.x, plant.v, x_meas, v_meas, force, sensed, command, controller.estimate)
        plant.step(command, arm)
    columns = [rows[:, j].copy() for j in range(9)]
    t, x, v, x_meas, v_meas, force, sensed, command, estimate = columns
    return Log(t, x, v, x_meas, v_meas, force, sensed, command, estimate, attached=operator.attached.copy())
