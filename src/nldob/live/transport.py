"""Where the live estimator's samples come from and where its estimates go: the transport interface.

A :class:`Transport` subscribes a callback to a topic and makes a publisher for a topic; both carry
CDR payloads (:mod:`nldob.live.wire`) with a ROS 2 message type. Three implementations:

- :class:`InProcess` (here): for tests and for a user's own loop. :meth:`InProcess.feed` hands a payload
  to the subscribers at once; what is published is kept per topic in a bounded queue that drops its
  oldest message when full (:class:`Outbox`, the drops counted), so a consumer that reads slowly or
  never never blocks the estimator;
- ``ZenohTransport(..., ros=False)`` (:mod:`nldob.live.zenoh_transport`): a plain Zenoh key space for
  non-ROS users, one key per topic (``<prefix>/<topic>``), no tokens, no attachment;
- ``ZenohTransport(..., ros=True)``: rmw_zenoh's keys, attachment and liveliness tokens, so that ROS 2
  nodes on rmw_zenoh see nldob as the node ``nldob`` with its publishers and subscription.

Only :mod:`nldob.live.zenoh_transport` imports ``zenoh``; it is the ``live`` extra
(``pip install "nldob[live]"``).
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable

#: ``callback(payload, received_ns)``: a subscription's delivery (``received_ns`` on ``time.time_ns``'s clock).
Delivery = Callable[[bytes, int], None]
#: ``publish(payload, stamp_ns)``: send one message (the stamp goes into rmw_zenoh's attachment).
Publish = Callable[[bytes, int], None]


class Transport(ABC):
    """Subscriptions and publishers of CDR payloads by topic and ROS 2 message type."""

    @abstractmethod
    def subscribe(self, topic: str, type_name: str, callback: Delivery) -> None:
        """Call ``callback`` with each payload of ``topic`` (from the transport's own thread, possibly)."""

    @abstractmethod
    def publisher(self, topic: str, type_name: str) -> Publish:
        """A function that publishes one payload on ``topic``; it must never block for long."""

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        """Release the transport's resources (undeclare, close the session)."""

    def __enter__(self) -> Transport:
        """The transport itself."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close it."""
        self.close()


class Outbox:
    """A bounded queue of published messages, oldest dropped when full (:attr:`dropped` counts them).

    Args:
        capacity: Messages kept.
    """

    def __init__(self, capacity: int) -> None:
        """An empty queue."""
        self._items: deque[tuple[bytes, int]] = deque(maxlen=capacity)
        self._lock = threading.Lock()
        self.dropped = 0

    def put(self, payload: bytes, stamp_ns: int) -> None:
        """Append one message; drop the oldest if the queue is full."""
        with self._lock:
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append((payload, stamp_ns))

    def take(self) -> list[tuple[bytes, int]]:
        """Every message kept, oldest first, emptying the queue."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
        return items


class InProcess(Transport):
    """A transport inside one process: :meth:`feed` delivers, :meth:`taken` reads what was published.

    Args:
        capacity: Messages kept per published topic (the oldest dropped beyond, counted per topic).
    """

    def __init__(self, capacity: int = 1 << 16) -> None:
        """No subscriptions and nothing published yet."""
        self.capacity = capacity
        self._subscribers: dict[str, list[Delivery]] = {}
        self.outboxes: dict[str, Outbox] = {}
        self.types: dict[str, str] = {}

    def subscribe(self, topic: str, type_name: str, callback: Delivery) -> None:
        """Register ``callback`` for :meth:`feed` on ``topic``."""
        self.types[topic] = type_name
        self._subscribers.setdefault(topic, []).append(callback)

    def publisher(self, topic: str, type_name: str) -> Publish:
        """The outbox of ``topic``'s ``put``."""
        self.types[topic] = type_name
        return self.outboxes.setdefault(topic, Outbox(self.capacity)).put

    def feed(self, topic: str, payload: bytes, received_ns: int = 0) -> None:
        """Deliver ``payload`` to the subscribers of ``topic``, in the caller's thread."""
        for callback in self._subscribers.get(topic, ()):
            callback(payload, received_ns)

    def taken(self, topic: str) -> list[tuple[bytes, int]]:
        """The messages published on ``topic`` since the last call, oldest first."""
        outbox = self.outboxes.get(topic)
        return [] if outbox is None else outbox.take()
