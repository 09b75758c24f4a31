r"""Operators: a hand (mass-spring-damper) and what its owner intends.

Each operator drives the hand's intended position :math:`x_i(t)` (and
velocity), holds or releases the handle and may tap it; the hand acts on the
handle through :math:`F_{arm} = k_h (x_i - x) + b_h(\dot x_i - \dot x) + F_{tap}`
with its mass moving with the handle (:mod:`nldob.apps.paper.plant`).

- :class:`ExcitingOperator` (stability test, any hand): approaches the wall
  at :math:`x = 0`, pushes into it with about 1 N, taps it three times, lets
  go for a moment, grasps again and holds, the way a user trying to provoke
  vibration does (Abbott & Okamura 2005; Diolaiti et al. 2006; the paper's
  Sec. 4). A hand without stiffness (no hand) pushes with a pure force.
- :class:`RandomIntentOperator` (estimation and transparency): the intended
  position is a preload plus Gaussian noise band-limited by a 4th-order
  Butterworth band-pass (``scipy.signal.butter`` + ``sosfiltfilt``), scaled
  to a given RMS.

Intent is held over each sample (its bandwidth is far below 1 kHz).
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from nldob.apps.paper.parameters import Hand
from nldob.apps.paper.plant import Arm
from nldob.exceptions import InvalidParameterError
from nldob.typing import Vector


class Operator:
    """A hand and its intent, sampled: :meth:`arm` returns what it does during sample k.

    Attributes:
        hand: The hand model.
        start: Initial handle position [m].
        target: Intended position per sample [m].
        target_velocity: Intended velocity per sample [m/s].
        attached: Whether the hand holds the handle, per sample.
        tap: Extra hand force per sample [N].
    """

    def __init__(self, hand: Hand, target: Vector, period: float, start: float = 0.0) -> None:
        """Hold ``target`` (one value per sample); velocity by central differences."""
        self.hand = hand
        self.start = start
        self.target = np.asarray(target, dtype=np.float64)
        self.target_velocity = np.gradient(self.target, period) if self.target.size > 1 else np.zeros(1)
        self.attached = np.ones(self.target.size, dtype=bool)
        self.tap = np.zeros(self.target.size)
        self._arm = Arm(hand=hand)

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.target.size)

    def arm(self, k: int) -> Arm:
        """The hand's action during sample ``k`` (a reused object: copy it to keep it)."""
        arm = self._arm
        arm.attached = bool(self.attached[k])
        arm.target = float(self.target[k])
        arm.target_velocity = float(self.target_velocity[k])
        arm.tap = float(self.tap[k])
        return arm


class ExcitingOperator(Operator):
    """Push into the wall, tap three times, let go briefly, grasp again and hold.

    A hand with stiffness pushes through it (its intended position moves its
    static compliance times ``push``, ``push / k_h`` (+ ``push / k1`` behind a
    compliant grip), behind the wall over 0.3 s); one without (no hand) pushes
    with the force ``push``, reached over the same 0.3 s.

    Args:
        hand: The hand.
        duration: Length of the script [s]; the last second is a quiet hold.
        period: Sample period [s].
        push: Force with which the hand would push on a rigid wall [N].
        tap: Amplitude of each 10 ms tap [N].
    """

    def __init__(self, hand: Hand, duration: float, period: float, push: float = 1.0, tap: float = 1.0) -> None:
        """Build the script; the device starts 2 mm in front of the wall."""
        if duration < 2.0:
            raise InvalidParameterError(f"the exciting script needs at least 2 s, got duration={duration!r}")
        n = round(duration / period) + 1
        t = period * np.arange(n)
        start = -2.0e-3
        ramp = np.clip(t / 0.3, 0.0, 1.0)
        springy = hand.stiffness > 0.0
        target = start + (push * hand.compliance - start) * ramp if springy else np.full(n, start)
        super().__init__(hand, target, period, start=start)
        if not springy:
            self.tap += push * ramp
        quiet = duration - 1.0
        self.events = [0.35 * quiet + i * 0.12 * quiet for i in range(3)]
        for when in self.events:
            self.tap[(t >= when) & (t < when + 0.01)] += tap
        self.release = 0.75 * quiet
        self.attached[(t >= self.release) & (t < self.release + 0.03)] = False
        #: start of the final quiet second, in which a vibration is judged [s]
        self.quiet_from = quiet


class RandomIntentOperator(Operator):
    """A hand whose intent is a preload plus band-limited Gaussian noise.

    The random part moves the intended position (it then acts through the hand's spring and damper) or, with
    ``random_force``, is a force of the hand on the handle, the same whatever the hand.

    Args:
        hand: The hand model.
        duration: Length [s].
        period: Sample period [s].
        band: Pass band of the intent (low, high) [Hz].
        rms: RMS of the random part [m], or [N] with ``random_force``.
        offset: Constant part of the intended position (the preload) [m].
        rng: Random generator.
        start: Initial handle position [m].
        ramp: Time over which the offset and the random part are reached from ``start`` and 0 [s].
        random_force: The random part is a force instead of a position.
    """

    def __init__(
        self,
        hand: Hand,
        duration: float,
        period: float,
        band: tuple[float, float],
        rms: float,
        offset: float,
        rng: np.random.Generator,
        start: float = 0.0,
        ramp: float = 0.5,
        random_force: bool = False,
    ) -> None:
        """Draw the intent."""
        n = round(duration / period) + 1
        t = period * np.arange(n)
        sos = signal.butter(4, band, btype="bandpass", fs=1.0 / period, output="sos")
        noise = signal.sosfiltfilt(sos, rng.standard_normal(n))
        noise *= rms / max(float(np.std(noise)), 1e-300)
        envelope = np.clip(t / ramp, 0.0, 1.0)
        target = start + (offset - start) * envelope + (0.0 if random_force else noise * envelope)
        super().__init__(hand, target, period, start=start)
        if random_force:
            self.tap = noise * envelope
