"""The Zenoh transports: rmw_zenoh-compatible (ROS 2 without ROS 2) or a plain key space.

The only module of nldob that imports ``zenoh`` (the ``eclipse-zenoh`` package, the ``live`` extra).
The session is a peer by default (no router needed on one host: peers on one host find each other
by multicast scouting); ``connect`` adds endpoints such as a ROS 2 system's router
(``tcp/localhost:7447``, rmw_zenoh's default), ``listen`` the endpoints this session accepts on.

With ``ros=True`` every topic is rmw_zenoh's (:mod:`nldob.live.wire`): the data key
``<domain>/<topic>/<type>/<hash>``, the 33-byte attachment with every sample, and liveliness tokens
for the node and each publisher and subscription, so that ``ros2 node list`` and ``ros2 topic list``
on rmw_zenoh show them. A subscription matches any type hash (``*``), so that a Humble publisher's
``TypeHashNotSupported`` is read too. With ``ros=False`` a topic is the key ``<prefix>/<topic>``,
with no attachment and no token.

Publishing never waits: the publishers drop a message rather than block when the network is
congested (``CongestionControl.DROP``).
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Sequence
from typing import Any

from nldob.exceptions import InvalidParameterError
from nldob.live import wire
from nldob.live.transport import Delivery, Publish, Transport

#: What to install when ``zenoh`` is missing.
INSTALL = 'pip install "nldob[live]" (the eclipse-zenoh package)'


def _zenoh() -> Any:
    try:
        import zenoh
    except ImportError:
        raise InvalidParameterError(f"the live transports need Zenoh: {INSTALL}") from None
    return zenoh


class ZenohTransport(Transport):
    """Topics over one Zenoh session.

    Args:
        ros: rmw_zenoh's keys, attachment and tokens (``True``) or the plain key space (``False``).
        domain_id: The ROS 2 domain id (``ROS_DOMAIN_ID``).
        connect: Endpoints to connect to (``tcp/host:7447``).
        listen: Endpoints to listen on.
        node: The ROS 2 node's name.
        namespace: Its namespace.
        prefix: The plain key space's first chunk.
        mode: ``"peer"`` (default) or ``"client"`` (through a router).
        depth: The history depth the tokens advertise.
    """

    def __init__(
        self,
        ros: bool = True,
        domain_id: int = 0,
        connect: Sequence[str] = (),
        listen: Sequence[str] = (),
        node: str = "nldob",
        namespace: str = "/",
        prefix: str = "nldob",
        mode: str = "peer",
        depth: int = 10,
    ) -> None:
        """Open the session and, with ``ros``, declare the node's token."""
        zenoh = _zenoh()
        if mode not in ("peer", "client"):
            raise InvalidParameterError(f"Zenoh mode {mode!r} is not peer or client")
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps(mode))
        if connect:
            config.insert_json5("connect/endpoints", json.dumps(list(connect)))
        if listen:
            config.insert_json5("listen/endpoints", json.dumps(list(listen)))
        self._zenoh, self.ros, self.domain_id = zenoh, ros, domain_id
        self.node, self.namespace, self.prefix, self.qos = node, namespace, prefix, wire.qos_key(depth)
        self._session = zenoh.open(config)
        self.zid = str(self._session.zid())
        self._ids = itertools.count(1)
        self._held: list[Any] = []  # publishers, subscribers and tokens, undeclared on close
        if ros:
            self._token(wire.node_token(domain_id, self.zid, 0, node, namespace))

    def _token(self, key: str) -> None:
        self._held.append(self._session.liveliness().declare_token(key))

    def _key(self, topic: str, type_name: str) -> str:
        if self.ros:
            return wire.topic_key(self.domain_id, topic, type_name)
        return f"{self.prefix}/{topic.strip('/')}"

    def _entity(self, kind: str, topic: str, type_name: str) -> str:
        token = wire.entity_token(
            self.domain_id, self.zid, 0, next(self._ids), kind, self.node, topic, type_name, self.qos, self.namespace
        )
        self._token(token)
        return token

    def subscribe(self, topic: str, type_name: str, callback: Delivery) -> None:
        """Deliver ``topic``'s payloads to ``callback`` from Zenoh's thread."""
        key = self._key(topic, type_name)
        if self.ros:
            key = key.rsplit("/", 1)[0] + "/*"  # any type hash (Humble's TypeHashNotSupported included)
            self._entity("MS", topic, type_name)

        def on_sample(sample: Any) -> None:
            callback(sample.payload.to_bytes(), time.time_ns())

        self._held.append(self._session.declare_subscriber(key, on_sample))

    def publisher(self, topic: str, type_name: str) -> Publish:
        """A publisher of ``topic`` that drops rather than waits; with ``ros``, each sample has its attachment."""
        publisher = self._session.declare_publisher(
            self._key(topic, type_name), congestion_control=self._zenoh.CongestionControl.DROP
        )
        self._held.append(publisher)
        if not self.ros:

            def put_plain(payload: bytes, stamp_ns: int) -> None:
                publisher.put(payload)

            return put_plain
        gid = wire.gid(self._entity("MP", topic, type_name))
        numbers = itertools.count(1)

        def put(payload: bytes, stamp_ns: int) -> None:
            publisher.put(payload, attachment=wire.attachment(next(numbers), time.time_ns(), gid))

        return put

    def close(self) -> None:
        """Undeclare everything and close the session."""
        for entity in reversed(self._held):
            entity.undeclare()
        self._held.clear()
        self._session.close()
