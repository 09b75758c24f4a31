r"""The simulated device: richer than the observer's model.

Rigid model (the paper's Eq. 15 with the hand attached, Sec. 3.2):

.. math::

    (m + m_h)\,\ddot x = f_a - b\,\dot x - F_f + F_{arm}, \qquad
    F_{arm} = k_h (x_i - x) + b_h (\dot x_i - \dot x) + F_{tap},

with the hand mass :math:`m_h` outside the force sensor, which reads the
force of the hand on the handle :math:`F_s = F_{arm} - m_h \ddot x`.

Two-mass model (motor/pulley :math:`m_m`, handle :math:`m_d = m - m_m`, cable
:math:`k_c, c_c`; the lumped friction acts on the handle, the encoder and the
force sensor are on the handle, so actuator and sensors are non-collocated):

.. math::

    m_m \ddot x_m = f_a - F_c, \qquad (m_d + m_h)\ddot x = F_c - b\dot x - F_f + F_{arm}, \qquad
    F_c = k_c (x_m - x) + c_c (\dot x_m - \dot x).

DAC and amplifier: the command :math:`u_k` computed at :math:`t_k` reaches
the amplifier at :math:`t_k + \delta` (the DAC delay, a whole number of
integration steps; :math:`u_{k-1}` is held until then), and the force
:math:`f_a` follows the held command :math:`u` with the current-loop lag
:math:`\tau_a`, solved exactly inside each step,
:math:`f_a(s) = u + (f_a(0) - u)\,e^{-s/\tau_a}` (:math:`\tau_a = 0`: ideal).

Friction :math:`F_f` is Karnopp's stick-slip model (Karnopp 1985): with
:math:`F_{net}` the sum of the other forces on the handle, the handle sticks
(:math:`\dot x = 0`, :math:`\ddot x = 0`) while :math:`|\dot x| < \delta_v`
and :math:`|F_{net}| \le f_c`; otherwise :math:`F_f = f_c \operatorname{sgn}(\dot x)`
(:math:`\operatorname{sgn}(F_{net})` inside the band). No ``tanh``: it would
add a fictitious damping :math:`f_c/\delta_v` near zero velocity.

Compliant grip (rigid slider, either friction model): the hand mass :math:`m_h` is
a body of its own, :math:`x_h`, held through the grip (Fu & Cavusoglu 2012's
two-stage model),

.. math::

    m\,\ddot x = f_a - b\dot x - F_f + F_{grip} + F_{tap}, \qquad
    m_h \ddot x_h = -F_{grip} + k_h (x_i - x_h) + b_h (\dot x_i - \dot x_h), \qquad
    F_{grip} = k_1 (x_h - x) + b_1 (\dot x_h - \dot x),

and the force sensor reads :math:`F_s = F_{grip} + F_{tap}`. Released, the
hand mass moves on the arm alone and the grip takes hold again wherever it is.

Pre-sliding variant (rigid model, ``friction="dahl"``): Dahl's model
:math:`dF_f/dx = \sigma\,(1 - F_f \operatorname{sgn}(\dot x)/f_c)`,
:math:`\sigma = f_c/z_p`, is elastic (stiffness :math:`\sigma`) for motions
much smaller than the pre-sliding distance :math:`z_p` and tends to Coulomb
friction beyond it. Over a step of displacement :math:`\Delta x` it is solved
exactly, :math:`F_f \leftarrow s f_c + (F_f - s f_c)\,e^{-|\Delta x|/z_p}`
with :math:`s = \operatorname{sgn}\Delta x`, the friction held during the
Runge-Kutta step (first-order splitting, stable for any :math:`\sigma`).

Integration: classical Runge-Kutta 4 on ``substeps`` steps per sample (the
friction branch is chosen at the start of each step), inside the
zero-order hold of the 1 kHz command, in plain Python floats (scalar
arithmetic is faster there than numpy's per-call overhead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from nldob.apps.paper.parameters import Device, Hand
from nldob.exceptions import InvalidParameterError


def karnopp(v: float, other: float, coulomb: float, band: float) -> tuple[bool, float]:
    """Karnopp's friction on a handle at velocity ``v`` with ``other`` the sum of the other forces on it.

    Returns:
        ``(stuck, friction)``: stuck (friction balances everything else, 0 returned) inside the zero-velocity band
        while ``|other| <= coulomb``; else the Coulomb force opposing the motion (or ``other`` inside the band).
    """
    if abs(v) < band:
        if abs(other) <= coulomb:
            return True, 0.0
        return False, coulomb if other > 0 else -coulomb
    return False, coulomb if v > 0 else -coulomb


@dataclass
class Arm:
    """What the operator does during one sample (held over it).

    Attributes:
        hand: The hand's mass-spring-damper.
        attached: Whether the hand holds the handle (else no force, no mass).
        target: Intended position x_i [m].
        target_velocity: Intended velocity [m/s].
        tap: Extra force of the hand on the handle [N].
    """

    hand: Hand
    attached: bool = True
    target: float = 0.0
    target_velocity: float = 0.0
    tap: float = 0.0


class Plant:
    """The device state and its integration over one sample.

    Args:
        device: Device parameters.
        amplifier_lag: Current-loop time constant [s] (0: ideal).
        period: Sample period [s].
        substeps: Runge-Kutta steps per sample.
        x0: Initial handle position [m].
        dac_delay: Delay from the sample instant to the DAC update [s], rounded to whole steps, in [0, period).

    Attributes:
        x: Handle position [m].
        v: Handle velocity [m/s].
        xm: Motor-side position (two-mass model) [m].
        xh: Hand-mass position (compliant grip) [m].
        vh: Hand-mass velocity (compliant grip) [m/s].
        vm: Motor-side velocity [m/s].
        force: Actuator force f_a [N].
        friction_force: Dahl friction force F_f [N] (pre-sliding variant).

    Raises:
        InvalidParameterError: A DAC delay outside [0, period), or Dahl friction on the two-mass model (a
            compliant grip on the two-mass model is refused at :meth:`step`).
    """

    def __init__(
        self,
        device: Device,
        amplifier_lag: float,
        period: float,
        substeps: int,
        x0: float = 0.0,
        dac_delay: float = 0.0,
    ) -> None:
        """Start at rest at ``x0``."""
        if not 0.0 <= dac_delay < period:
            raise InvalidParameterError(f"dac_delay must lie in [0, period={period!r}), got {dac_delay!r}")
        if device.friction == "dahl" and device.two_mass:
            raise InvalidParameterError("Dahl friction is modelled on the rigid slider only (two_mass=False)")
        self.device = device
        self.period = period
        self.substeps = substeps
        self.h = period / substeps
        self.lag = amplifier_lag
        self.x = self.xm = self.xh = x0
        self.v = self.vm = self.vh = 0.0
        self.force = 0.0
        self.friction_force = 0.0
        self._dac_steps = round(dac_delay / self.h)
        self._held = 0.0
        self._decay = math.exp(-self.h / amplifier_lag) if amplifier_lag > 0 else 0.0
        self._half = math.exp(-0.5 * self.h / amplifier_lag) if amplifier_lag > 0 else 0.0
        self._acceleration = 0.0

    def rest_hand(self, arm: Arm) -> None:
        """Put a compliant hand's mass at rest where grip and arm balance with the handle where it is.

        ``x_h = (k1 x + k2 x_i) / (k1 + k2)``: the hand holds the handle still, its grip stretched by the arm's pull.
        A rigid hand moves with the handle already.
        """
        hand = arm.hand
        if hand.compliant and arm.attached:
            k1, k2 = hand.grip_stiffness, hand.stiffness
            self.xh = (k1 * self.x + k2 * arm.target) / (k1 + k2) if k1 + k2 > 0.0 else self.x
            self.vh = 0.0

    # ------------------------------------------------------------------ sensing
    def hand_force(self, arm: Arm) -> float:
        """Force of the hand on the handle now, F_arm - m_h a (what the force sensor sees)."""
        if not arm.attached:
            return 0.0
        hand = arm.hand
        if hand.compliant:
            return hand.grip_stiffness * (self.xh - self.x) + hand.grip_damping * (self.vh - self.v) + arm.tap
        return self._arm_force(arm, self.x, self.v) - hand.mass * self._acceleration

    @staticmethod
    def _arm_force(arm: Arm, x: float, v: float) -> float:
        hand = arm.hand
        return hand.stiffness * (arm.target - x) + hand.damping * (arm.target_velocity - v) + arm.tap

    # -------------------------------------------------------------- integration
    def step(self, command: float, arm: Arm) -> None:
        """Advance one sample: the previous command until the DAC delay, then ``command`` (zero-order hold)."""
        if arm.hand.compliant:
            if self.device.two_mass:
                raise InvalidParameterError("a compliant grip is simulated on the rigid slider (two_mass=False)")
            if not arm.hand.mass > 0.0:
                raise InvalidParameterError(f"a compliant grip needs a hand mass > 0, got {arm.hand.mass!r}")
            self._step_compliant(command, arm)
        elif self.device.two_mass:
            self._step_two_mass(command, arm)
        else:
            self._step_rigid(command, arm)
        if not arm.hand.compliant:
            self.xh, self.vh = self.x, self.v
        self._held = command

    def _command(self, step: int, u: float) -> float:
        """The command the amplifier sees during integration step ``step`` of the sample."""
        return self._held if step < self._dac_steps else u

    def _actuator(self, f0: float, u: float) -> tuple[float, float, float]:
        """Actuator force at the start, middle and end of a Runge-Kutta step."""
        if self.lag <= 0.0:
            return u, u, u
        return f0, u + (f0 - u) * self._half, u + (f0 - u) * self._decay

    def _step_rigid(self, u: float, arm: Arm) -> None:
        """RK4 of the rigid slider, friction chosen at each step's start (Karnopp) or carried and relaxed (Dahl)."""
        dev, h = self.device, self.h
        attached = arm.attached
        mh, bh, kh = (arm.hand.mass, arm.hand.damping, arm.hand.stiffness) if attached else (0.0, 0.0, 0.0)
        xi, vi, tap = (arm.target, arm.target_velocity, arm.tap) if attached else (0.0, 0.0, 0.0)
        inv_mass = 1.0 / (dev.mass + mh)
        b, fc, band, zp = dev.viscous, dev.coulomb, dev.karnopp_band, dev.presliding
        dahl = dev.friction == "dahl"
        x, v, f, fric = self.x, self.v, self.force, self.friction_force
        a = 0.0
        for step in range(self.substeps):
            f1, f2, f3 = self._actuator(f, self._command(step, u))
            if not dahl:
                other = f1 + kh * (xi - x) + bh * (vi - v) + tap - b * v
                if abs(v) < band:
                    if abs(other) <= fc:  # stuck: friction balances everything else
                        v, a, f = 0.0, 0.0, f3
                        continue
                    fric = fc if other > 0 else -fc
                else:
                    fric = fc if v > 0 else -fc
            c1 = kh * xi + bh * vi + tap - fric
            k1v = v
            k1a = (f1 + c1 - kh * x - (bh + b) * v) * inv_mass
            k2v = v + 0.5 * h * k1a
            k2a = (f2 + c1 - kh * (x + 0.5 * h * k1v) - (bh + b) * k2v) * inv_mass
            k3v = v + 0.5 * h * k2a
            k3a = (f2 + c1 - kh * (x + 0.5 * h * k2v) - (bh + b) * k3v) * inv_mass
            k4v = v + h * k3a
            k4a = (f3 + c1 - kh * (x + h * k3v) - (bh + b) * k4v) * inv_mass
            dx = h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            x += dx
            v += h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
            f = f3
            if dahl and dx != 0.0 and fc > 0.0:
                sliding = fc if dx > 0.0 else -fc
                fric = sliding + (fric - sliding) * math.exp(-abs(dx) / zp)
            a = (f3 + kh * (xi - x) + bh * (vi - v) + tap - b * v - fric) * inv_mass
        self.x, self.v, self.force, self._acceleration = x, v, f, a
        if dahl:
            self.friction_force = fric

    def _step_compliant(self, u: float, arm: Arm) -> None:
        """RK4 of the slider and the hand mass behind its grip, friction as in :meth:`_step_rigid`."""
        dev, h, hand = self.device, self.h, arm.hand
        grip = arm.attached
        k1, b1 = (hand.grip_stiffness, hand.grip_damping) if grip else (0.0, 0.0)
        k2, b2, xi, vi = hand.stiffness, hand.damping, arm.target, arm.target_velocity
        tap = arm.tap if grip else 0.0
        inv_m, inv_h = 1.0 / dev.mass, 1.0 / hand.mass
        b, fc, band, zp = dev.viscous, dev.coulomb, dev.karnopp_band, dev.presliding
        dahl = dev.friction == "dahl"
        x, v, xh, vh, f, fric = self.x, self.v, self.xh, self.vh, self.force, self.friction_force
        a = 0.0

        def rates(fa: float, x: float, v: float, xh: float, vh: float, fric: float, stuck: bool) -> tuple[float, float]:
            held = k1 * (xh - x) + b1 * (vh - v)
            ah = (k2 * (xi - xh) + b2 * (vi - vh) - held) * inv_h
            return (0.0 if stuck else (fa + held + tap - b * v - fric) * inv_m), ah

        for step in range(self.substeps):
            f1, f2, f3 = self._actuator(f, self._command(step, u))
            stuck = False
            if not dahl:
                stuck, fric = karnopp(v, f1 + k1 * (xh - x) + b1 * (vh - v) + tap - b * v, fc, band)
                v = 0.0 if stuck else v
            a1, ah1 = rates(f1, x, v, xh, vh, fric, stuck)
            v2, vh2 = v + 0.5 * h * a1, vh + 0.5 * h * ah1
            a2, ah2 = rates(f2, x + 0.5 * h * v, v2, xh + 0.5 * h * vh, vh2, fric, stuck)
            v3, vh3 = v + 0.5 * h * a2, vh + 0.5 * h * ah2
            a3, ah3 = rates(f2, x + 0.5 * h * v2, v3, xh + 0.5 * h * vh2, vh3, fric, stuck)
            v4, vh4 = v + h * a3, vh + h * ah3
            a4, ah4 = rates(f3, x + h * v3, v4, xh + h * vh3, vh4, fric, stuck)
            dx = h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            x += dx
            xh += h / 6.0 * (vh + 2.0 * vh2 + 2.0 * vh3 + vh4)
            v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            vh += h / 6.0 * (ah1 + 2.0 * ah2 + 2.0 * ah3 + ah4)
            f = f3
            if dahl and dx != 0.0 and fc > 0.0:
                sliding = fc if dx > 0.0 else -fc
                fric = sliding + (fric - sliding) * math.exp(-abs(dx) / zp)
            a = rates(f3, x, v, xh, vh, fric, stuck)[0]
        self.x, self.v, self.xh, self.vh, self.force, self._acceleration = x, v, xh, vh, f, a
        if dahl:
            self.friction_force = fric

    def _step_two_mass(self, u: float, arm: Arm) -> None:
        dev, h = self.device, self.h
        attached = arm.attached
        mh, bh, kh = (arm.hand.mass, arm.hand.damping, arm.hand.stiffness) if attached else (0.0, 0.0, 0.0)
        xi, vi, tap = (arm.target, arm.target_velocity, arm.tap) if attached else (0.0, 0.0, 0.0)
        inv_m, inv_d = 1.0 / dev.motor_mass, 1.0 / (dev.handle_mass + mh)
        kc, cc = dev.cable_stiffness, dev.cable_damping
        b, fc, band = dev.viscous, dev.coulomb, dev.karnopp_band
        x, v, xm, vm, f = self.x, self.v, self.xm, self.vm, self.force
        a = 0.0

        def rates(fa: float, x: float, v: float, xm: float, vm: float, fric: float, stuck: bool) -> tuple[float, float]:
            cable = kc * (xm - x) + cc * (vm - v)
            am = (fa - cable) * inv_m
            if stuck:
                return am, 0.0
            return am, (cable - b * v - fric + kh * (xi - x) + bh * (vi - v) + tap) * inv_d

        for step in range(self.substeps):
            f1, f2, f3 = self._actuator(f, self._command(step, u))
            other = kc * (xm - x) + cc * (vm - v) + kh * (xi - x) + bh * (vi - v) + tap - b * v
            stuck, fric = karnopp(v, other, fc, band)
            v = 0.0 if stuck else v
            am1, a1 = rates(f1, x, v, xm, vm, fric, stuck)
            am2, a2 = rates(f2, x + 0.5 * h * v, v + 0.5 * h * a1, xm + 0.5 * h * vm, vm + 0.5 * h * am1, fric, stuck)
            v2, vm2 = v + 0.5 * h * a1, vm + 0.5 * h * am1
            am3, a3 = rates(f2, x + 0.5 * h * v2, v + 0.5 * h * a2, xm + 0.5 * h * vm2, vm + 0.5 * h * am2, fric, stuck)
            v3, vm3 = v + 0.5 * h * a2, vm + 0.5 * h * am2
            v4, vm4 = v + h * a3, vm + h * am3
            am4, a4 = rates(f3, x + h * v3, v4, xm + h * vm3, vm4, fric, stuck)
            x += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            xm += h / 6.0 * (vm + 2.0 * vm2 + 2.0 * vm3 + vm4)
            v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            vm += h / 6.0 * (am1 + 2.0 * am2 + 2.0 * am3 + am4)
            f = f3
            a = rates(f3, x, v, xm, vm, fric, stuck)[1]
        self.x, self.v, self.xm, self.vm, self.force, self._acceleration = x, v, xm, vm, f, a
