"""Decisions delivered, or known lost, never silently: the pilot's outbox against a real station process.

The pilot side is the real VehicleLink and DecisionOutbox (learner/flight/outbox.py) on a UDP socket; the station
is `xdrone station` in its own process, as a mission runs it (component 190 of system 1); between them, for the
lossy cases, a fault-injecting relay (linkfaults). Every test ends its processes and relays in `finally`.
"""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest

from introspection.once import InOrder
from introspection.replay import replay_log
from learner.flight.outbox import DecisionOutbox
from linkfaults.engine import Relay
from linkfaults.model import FaultConfig
from mavclient.vehicle_link import VehicleLink
from protocol.decision_ack import Ack, Request, Status, decode, message, payload
from synthetic import decisions
from xdrone.scenario.processes import XDRONE, end_process, free_udp_port


def test_the_delivery_messages_round_trip_and_a_bad_one_is_refused():
    for item in (Ack(7, 12, (14, 15)), Ack(1, 0), Request(0), Request(9, tuple(range(30))), Status(3, -1)):
        msg = message(item, (253, 191))
        assert msg.target_system == 253 and msg.target_component == 191 and decode(msg) == item
    assert decode(message(Status(1, 2))).flight == 1  # broadcast by default
    bad = message(Ack(1, 2, (3,)))
    bad.payload_length = 9  # the step count cut off
    with pytest.raises(ValueError):
        decode(bad)
    with pytest.raises(ValueError):
        payload(Request(1, tuple(range(31))))


def test_in_order_holds_a_decision_ahead_of_a_gap_asks_for_it_and_gives_up_bounded():
    order, src = InOrder(), (253, 191)
    assert order.arrive(src, 5, "legacy", 0.0) == [("legacy", True)]  # no STATUS: explained as it comes
    order = InOrder()
    order.status(src, 42, 0, 0.0)
    assert order.arrive(src, 0, "d0", 0.0) == [("d0", True)]
    assert order.arrive(src, 2, "d2", 0.0) == []  # step 1 missing: held
    assert order.copy(src, 2, "d2 again")
    assert order.ack(src) == (42, 1, (2,))
    requests, released = order.due(1.0)
    assert requests == [(src, 42, [1])] and released == []
    assert order.arrive(src, 1, "d1", 1.1) == [("d1", True), ("d2", True), ("d2 again", False)]
    assert order.counts.held == 1 and order.counts.recovered == 1 and order.counts.lost == 0
    order.arrive(src, 4, "d4", 2.0)  # step 3 never comes: asked a bounded number of times, then lost
    t, released = 2.0, []
    for _ in range(40):
        t += 0.5
        _, released = order.due(t)
        if released:
            break
    assert released == [("d4", True)] and order.counts.lost == 1 and order.counts.requested == 1 + 12
    assert order.arrive(src, 3, "d3 late", t + 1) == [("d3 late", True)] and order.counts.late == 1


class StationProcess:
    """`xdrone station` on a free port, headless, stopping after `decisions` explanations."""

    def __init__(self, tmp: Path, port: int, decisions: int, name: str = "station", sysid: int = 1) -> None:
        self.tlog = tmp / f"{name}.tlog"
        self.log = open(tmp / f"{name}.log", "w")
        self.proc = subprocess.Popen([*XDRONE, "station", "--connect", f"udpin:127.0.0.1:{port}", "--tlog",
                                      str(self.tlog), "--sysid", str(sysid), "--no-console", "--max-decisions",
                                      str(decisions), "--idle-timeout", "60"],
                                     stdout=self.log, stderr=subprocess.STDOUT)

    def wait(self, link: VehicleLink, timeout: float = 90.0) -> int:
        """Keep the pilot's link pumped (it answers requests) until the station has explained everything."""
        deadline = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < deadline:
            link.pump(0.05)
        return self.proc.poll()

    def stop(self) -> None:
        if self.proc.poll() is None:
            end_process(self.proc)
        self.log.close()


def fly(link: VehicleLink, outbox: DecisionOutbox, ds, move_pumps: int = 4) -> None:
    """What the pilot's search loop does with each decision: send it, fly the move (pump the link), settle."""
    for d in ds:
        outbox.send(d)
        for _ in range(move_pumps):
            link.pump(0.02)
        outbox.settle()


def explained_steps(tlog: Path) -> list[int]:
    replay = replay_log(tlog)
    assert replay.live_match(), replay.first_difference()  # the log holds the decisions in the order explained
    return [e.decision.step for e in replay.explanations]


def test_a_station_started_late_gets_every_decision_in_order(tmp_path):
    port = free_udp_port()
    link = VehicleLink(f"udpout:127.0.0.1:{port}", lockstep=False)
    station = None
    try:
        outbox = DecisionOutbox(link)
        ds = list(decisions(14, seed=3))
        pumps = []
        real_pump = link.pump
        link.pump = lambda timeout=0.05: (pumps.append(timeout), real_pump(timeout))[1]
        for d in ds[:6]:  # nobody listens: settle neither waits nor pumps
            outbox.send(d)
            outbox.settle()
        assert pumps == [] and outbox.station is None and outbox.wait_s == 0
        link.pump = real_pump
        station = StationProcess(tmp_path, port, len(ds))  # after six decisions, whatever time they took
        fly(link, outbox, ds[6:])
        assert station.wait(link) == 0, (tmp_path / "station.log").read_text()[-2000:]
        assert explained_steps(station.tlog) == list(range(len(ds)))
        d = outbox.as_dict()
        assert d["stations_heard"] == 1 and d["unacknowledged_steps"] == []
        assert set(d["requested_steps"]) | set(d["resent_steps"]) >= set(range(6))  # the missed ones, sent again
    finally:
        if station is not None:
            station.stop()
        link.close()


@pytest.fixture
def pilot():
    """A pilot's link on a free port, and a starter of stations on it; every station and the link ended after."""
    port = free_udp_port()
    link = VehicleLink(f"udpout:127.0.0.1:{port}", lockstep=False)
    started: list[StationProcess] = []

    def station(tmp: Path, decisions: int, name: str = "station", sysid: int = 1) -> StationProcess:
        started.append(StationProcess(tmp, port, decisions, name, sysid))
        return started[-1]

    try:
        yield link, station
    finally:
        for s in started:
            s.stop()
        link.close()


def test_a_station_of_its_own_system_is_heard_and_acknowledges(tmp_path, pilot):
    """`xdrone station` as a user starts it (system 252, not the vehicle's): the pilot hears its acknowledgements."""
    link, start_station = pilot
    outbox = DecisionOutbox(link)
    station = start_station(tmp_path, 6, sysid=252)
    fly(link, outbox, list(decisions(6, seed=4)))
    assert station.wait(link) == 0, (tmp_path / "station.log").read_text()[-2000:]
    assert explained_steps(station.tlog) == list(range(6))
    d = outbox.as_dict()
    assert d["stations_heard"] == 1 and d["unacknowledged_steps"] == [], d


def test_a_restarted_station_asks_for_what_it_missed(tmp_path, pilot):
    link, start_station = pilot
    outbox = DecisionOutbox(link)
    ds = list(decisions(10, seed=4))
    first = start_station(tmp_path, 4, "first")
    fly(link, outbox, ds[:4])
    assert first.wait(link) == 0
    second = start_station(tmp_path, len(ds), "second")  # a new station, a new log: it lacks 0..3
    fly(link, outbox, ds[4:])
    assert second.wait(link) == 0, (tmp_path / "second.log").read_text()[-2000:]
    assert explained_steps(first.tlog) == [0, 1, 2, 3]
    assert explained_steps(second.tlog) == list(range(len(ds)))


@pytest.mark.parametrize("loss", [0.3])
def test_every_decision_through_a_lossy_link_is_explained_once_in_order(tmp_path, loss):
    port = free_udp_port()
    relay = Relay(("127.0.0.1", 0), ("127.0.0.1", port), FaultConfig(loss=loss, latency_s=0.02, jitter_s=0.005,
                                                                     seed=5), name="relay-lossy").start()
    link = VehicleLink(f"udpout:127.0.0.1:{relay.port}", lockstep=False)
    station = None
    try:
        outbox = DecisionOutbox(link)
        ds = list(decisions(30, seed=5))
        station = StationProcess(tmp_path, port, len(ds))
        # the station up first (a late one is the late-start test's: through this loss its first decision can come
        # without the pilot's STATUS, and is then explained before the steps it lacks)
        deadline = time.monotonic() + 60
        while outbox.station is None and time.monotonic() < deadline:
            link.pump(0.05)
        fly(link, outbox, ds)
        assert station.wait(link) == 0, (tmp_path / "station.log").read_text()[-2000:]
        steps = explained_steps(station.tlog)
        assert steps == list(range(len(ds)))  # each once, in step order, whatever resends arrived
        d = outbox.as_dict()
        # the station stops at its last decision: the acknowledgement of that one may be lost with nobody to repeat it
        assert d["resends"] > 0 and d["unacknowledged_steps"] in ([], [len(ds) - 1])
    finally:
        if station is not None:
            station.stop()
        link.close()
        stats = relay.stop()
    dropped = sum(v["dropped"] for v in stats["directions"].values())
    assert dropped > 0


def test_the_report_counts_each_links_datagrams_and_the_decisions_recovered():
    from xdrone.scenario.link_report import decision_accounting, delivery_accounting, link_counts

    relays = {"pilot": {"directions": {"forward": {"in": 200, "dropped": 40, "out": 160},
                                       "back": {"in": 900, "dropped": 180, "out": 720}}}}
    assert link_counts(relays) == {"pilot": {"to_vehicle": {"sent": 200, "lost": 40, "received": 160, "lost_share": 0.2},
                                             "from_vehicle": {"sent": 900, "lost": 180, "received": 720,
                                                              "lost_share": 0.2}}}
    flown = [{"step": k} for k in range(6)]
    acc = decision_accounting(flown, [0, 1, 2, 3, 5], None)
    delivery = {"resends": 4, "resent_steps": [1, 4], "requested": 1, "requested_steps": [3],
                "unacknowledged_steps": [4], "wait_s": 1.5, "round_trip_s": 0.4}
    got = delivery_accounting(acc, delivery, {0, 1, 2, 3, 5})
    # step 4 was resent but never reached the log: lost, not recovered; 1 (resent) and 3 (asked for) came
    assert got["recovered_steps"] == [1, 3] and got["recovered"] == 2 and got["unacknowledged"] == 1
    assert acc["lost_steps"] == [4]
    assert delivery_accounting(acc, {}, {0, 1})["recovered"] == 0  # a pilot that sent each decision once
