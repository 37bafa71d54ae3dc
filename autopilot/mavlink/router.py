"""Forwarding between links and peers, following ArduPilot's MAVLink routing rules.

A message from a peer is forwarded, byte for byte (its own sequence number and ids kept), to
every other peer on every link unless it is addressed to the vehicle alone:

- no ``target_system`` field, or ``target_system == 0`` (broadcast): forwarded to all others
  (and also handled by the vehicle);
- ``target_system`` is the vehicle: handled, not forwarded; but one addressed to another component of the
  vehicle's system that was heard on a peer (the station, component 190 on system 1 in a mission) goes to
  that peer only, as ArduPilot forwards to a component it has seen;
- SETUP_SIGNING is never forwarded, whatever its target: it carries a secret key;
- ``target_system`` is someone else: forwarded to the peers that system has been heard on, or
  to all others while it has not been heard yet (the first messages between two clients).

Peers on the same ``udpin`` link are routed to each other too, because several clients
pointed at 14550 (MAVProxy, the pilot, our ground station) expect to hear each other.

Forwarded messages go through each link's queue (``pacing``): like the vehicle's own texts they
wait for the link's budget ahead of telemetry and are never dropped for it.
"""

from __future__ import annotations

from autopilot.mavlink.links import Link, Peer
from autopilot.mavlink.dialect import mavlink
from autopilot.mavlink.pacing import LinkPacer

SETUP_SIGNING = mavlink.MAVLINK_MSG_ID_SETUP_SIGNING
OWN_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1


class Router:
    """Learns which system is behind which peer and forwards what is not for us alone."""

    def __init__(self, links: list[Link], system: int = 1, pacers: dict[Link, LinkPacer] | None = None) -> None:
        self.links = links
        self.pacers = pacers or {}
        self.system = system
        self.routes: dict[int, set[Peer]] = {}
        self.components: dict[int, set[Peer]] = {}
        """Other components of the vehicle's own system, by component id, and the peers they were heard on."""

    def learn(self, peer: Peer, msg) -> None:
        """Remember that the message's source system is reachable through `peer`."""
        src = msg.get_srcSystem()
        if src not in peer.systems:
            peer.systems.add(src)
            self.routes.setdefault(src, set()).add(peer)
        comp = msg.get_srcComponent()
        if src == self.system and comp != OWN_COMPONENT:
            self.components.setdefault(comp, set()).add(peer)

    def for_us(self, msg) -> bool:
        """True when the vehicle should handle the message (addressed to it or broadcast)."""
        target = getattr(msg, "target_system", 0)
        return target == 0 or (target == self.system and not self._component_peers(msg))

    def forward(self, origin: Peer, msg) -> None:
        """Forward the raw bytes of `msg` from `origin` to wherever the rules say."""
        target = getattr(msg, "target_system", 0)
        if msg.get_msgId() == SETUP_SIGNING:
            return  # a signing key never travels further than the vehicle
        if target == self.system:
            known = [p for p in self._component_peers(msg) if p is not origin]
            if not known:
                return  # for us alone
        buf = msg.get_msgbuf()
        if target:
            if target != self.system:
                known = [p for p in self.routes.get(target, ()) if p is not origin and _alive(p)]
            if known:
                for peer in known:
                    pacer = self.pacers.get(peer.link)
                    if pacer is None:
                        peer.send(buf)
                    else:
                        pacer.push(buf, to=peer)
                return
        for link in self.links:
            pacer = self.pacers.get(link)
            if pacer is None:
                link.send_all(buf, exclude=origin)
            elif any(p is not origin for p in link.peers):
                pacer.push(buf, exclude=origin)

    def _component_peers(self, msg) -> list[Peer]:
        """Where a message to another component of our own system goes (none: it is the autopilot's)."""
        comp = getattr(msg, "target_component", 0)
        if comp in (0, OWN_COMPONENT):
            return []
        return [p for p in self.components.get(comp, ()) if _alive(p)]

    def forget(self, peer: Peer) -> None:
        """Drop a peer from the routes (e.g. a closed TCP client)."""
        for src in peer.systems:
            self.routes.get(src, set()).discard(peer)
        for peers in self.components.values():
            peers.discard(peer)


def _alive(peer: Peer) -> bool:
    """A peer still listed on its link (closed TCP clients and evicted UDP senders are not)."""
    return peer in peer.link.peers
