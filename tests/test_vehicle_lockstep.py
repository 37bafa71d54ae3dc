"""Lockstep with the agent, the vehicle's side: grants of simulated time over real UDP (MAV_CMD_USER_1).

The vehicle (real JSBSim, endpoint and runner, in a thread of the test) holds its clock from boot;
a plain pymavlink client grants time and reads the answers.
"""

from __future__ import annotations

import math
import socket
import threading
import time

import pytest

from autopilot.mavlink.endpoint import Endpoint
from autopilot.mavlink.links import open_link
from autopilot.runner import Runner
from autopilot.vehicle import Vehicle, VehicleConfig
from mavclient.vehicle_link import VehicleLink
from protocol.lockstep import ARRIVED, GRANT_CMD, LAPSED, OFF_TARGET, Grant
from protocol.mavlink import connect, gcs_heartbeat, mavlink, new_codec, parse_datagram, send_heartbeat

M = mavlink


class HeldVehicle:
    """A vehicle held from boot (Runner(lockstep_boot_s=...)) on one udpin link, run in a thread."""

    def __init__(self, boot_s: float = 30.0, silence_s: float | None = None) -> None:
        self.vehicle = Vehicle(VehicleConfig(start_ne=(20.0, 20.0)))
        self.link = open_link("udpin:127.0.0.1:0")
        self.port = self.link.sock.getsockname()[1]
        self.endpoint = Endpoint(self.vehicle, [self.link])
        self.lockstep = self.endpoint.commands.lockstep
        if silence_s is not None:
            self.lockstep.silence_s = silence_s
        self.runner = Runner(self.vehicle, self.endpoint, None, lockstep_boot_s=boot_s)
        self.thread = threading.Thread(target=self.runner.run, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.runner.request_stop()
        self.thread.join(10)
        self.endpoint.close()


class Client:
    """A raw pymavlink client that grants time."""

    def __init__(self, port: int) -> None:
        self.mav = connect(f"udpout:127.0.0.1:{port}", 253, 191)
        self.texts: list[str] = []
        send_heartbeat(self.mav)

    def recv(self, kind: str, timeout: float = 10.0, where=lambda m: True):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            send_heartbeat(self.mav)
            msg = self.mav.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            if msg.get_type() == "STATUSTEXT":
                self.texts.append(msg.text)
            if kind in ("*", msg.get_type()) and where(msg):
                return msg
        raise AssertionError(f"no {kind} within {timeout} s")

    def grant(self, grant: Grant):
        """Send a grant and return (its final COMMAND_ACK, the last LOCAL_POSITION_NED before it)."""
        while self.mav.recv_match(blocking=True, timeout=0.05) is not None:
            pass  # the second copy of the previous answer (the vehicle sends each answer twice)
        self.mav.mav.command_long_send(1, 1, GRANT_CMD, 0, *grant.params())
        pos = None
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            msg = self.recv("*")
            if msg.get_type() == "LOCAL_POSITION_NED":
                pos = msg
            if msg.get_type() == "COMMAND_ACK" and msg.command == GRANT_CMD \
                    and msg.result != M.MAV_RESULT_IN_PROGRESS:
                return msg, pos
        raise AssertionError("no answer to the grant")

    def command(self, cmd: int, *params: float):
        self.mav.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0.0] * (7 - len(params))))
        return self.recv("COMMAND_ACK", where=lambda m: m.command == cmd)

    def close(self) -> None:
        self.mav.close()


@pytest.fixture
def held():
    v = HeldVehicle()
    c = Client(v.port)
    try:
        yield v, c
    finally:
        c.close()
        v.close()


def test_the_vehicle_holds_from_boot_and_runs_exactly_to_each_grant(held):
    v, c = held
    # held at boot: the heartbeat comes (once a wall-clock second), simulated time does not pass
    c.recv("HEARTBEAT")
    assert v.vehicle.time_boot_ms == 0
    ack, pos = c.grant(Grant(500))
    assert ack.result == M.MAV_RESULT_ACCEPTED and not ack.progress & LAPSED
    reached = ack.result_param2
    batch_ms = v.vehicle.ctrl_dt * 1000.0  # the runner steps one control period at a time
    assert 500 <= reached < 500 + batch_ms  # the first batch at or after T
    assert pos.time_boot_ms == reached  # the snapshot of that instant came before the answer
    # nothing runs while the client decides
    c.recv("HEARTBEAT")
    assert v.vehicle.time_boot_ms == reached
    # idempotent: the same grant again is answered again, not run again
    again, _ = c.grant(Grant(500))
    assert again.result_param2 == reached and v.vehicle.time_boot_ms == reached
    # a grant of nothing: a fresh snapshot of the same instant
    sync, pos = c.grant(Grant(reached))
    assert sync.result_param2 == reached and pos.time_boot_ms == reached
    later, _ = c.grant(Grant(2_000))
    assert 2_000 <= later.result_param2 < 2_000 + batch_ms


def test_an_old_grant_arriving_late_is_not_run_again(held):
    v, c = held
    first, _ = c.grant(Grant(300))
    second, _ = c.grant(Grant(600))
    assert v.lockstep.stats["stale"] == 0
    c.mav.mav.command_long_send(1, 1, GRANT_CMD, 0, *Grant(300).params())  # a duplicate of the first, late
    sync, _ = c.grant(Grant(second.result_param2))  # answered after the duplicate was handled
    assert v.lockstep.stats["stale"] == 1 and sync.result_param2 == second.result_param2


def test_bad_grants_are_refused_with_a_reason(held):
    v, c = held
    c.mav.mav.command_long_send(1, 1, GRANT_CMD, 0, 12.5, 0, 0, 0, 0, 0, 0)
    ack = c.recv("COMMAND_ACK", where=lambda m: m.command == GRANT_CMD)
    assert ack.result == M.MAV_RESULT_DENIED
    assert any(text.startswith("Lockstep: param1") for text in c.texts)  # the reason comes before the answer
    c.mav.mav.command_long_send(1, 1, GRANT_CMD, 0, 100, 0, 0.1, -1.0, 20, 20, 0.3)  # a negative speed
    assert c.recv("COMMAND_ACK", where=lambda m: m.command == GRANT_CMD).result == M.MAV_RESULT_DENIED
    c.mav.mav.command_int_send(1, 1, 0, GRANT_CMD, 0, 0, 100, 0, 0, 0, 0, 0, 0)
    assert c.recv("COMMAND_ACK", where=lambda m: m.command == GRANT_CMD).result == M.MAV_RESULT_DENIED
    assert any("COMMAND_LONG" in text for text in c.texts)
    assert v.vehicle.time_boot_ms == 0


def test_a_move_grant_ends_on_arrival_or_at_once_when_the_target_is_not_the_point(held):
    v, c = held
    t = c.grant(Grant(2_500))[0].result_param2  # past the GPS fix and the estimator's settling
    assert c.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 5.0).result == M.MAV_RESULT_ACCEPTED
    t = c.grant(Grant(t + 8_000))[0].result_param2
    # the point is not the vehicle's target: the grant ends after one control step
    off, _ = c.grant(Grant(t + 15_000, 0.1, 0.2, 21.5, 20.5, 0.3))
    assert off.progress & OFF_TARGET and off.result_param2 - t < 2.5 * v.vehicle.ctrl_dt * 1000.0
    t = off.result_param2
    c.mav.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DF8, 21.5, 20.5, -5.0,
                                                 0, 0, 0, 0, 0, 0, 0, 0)
    move = Grant(t + 15_000, 0.1, 0.2, 21.5, 20.5, 0.3)
    arrived, pos = c.grant(move)
    assert arrived.progress & ARRIVED and t + 300 < arrived.result_param2 < t + 15_000
    assert math.hypot(pos.x - 21.5, pos.y - 20.5) <= 0.1 and math.hypot(pos.vx, pos.vy) <= 0.2
    # resent (its answer lost): the same answer, and the vehicle did not move on
    again, _ = c.grant(move)
    assert (again.result_param2, again.progress) == (arrived.result_param2, arrived.progress)
    assert v.vehicle.time_boot_ms == arrived.result_param2


def test_a_silent_client_lets_the_vehicle_run_free_and_its_next_answer_says_so():
    v = HeldVehicle(silence_s=0.5)
    c, gcs = Client(v.port), Client(v.port)  # a ground station stays connected: it gets the text
    try:
        t = c.grant(Grant(100))[0].result_param2
        c.mav.close()  # silent from now on (no heartbeats either)
        gcs.recv("STATUSTEXT", where=lambda m: "silent" in m.text)
        gcs.recv("LOCAL_POSITION_NED", where=lambda m: m.time_boot_ms > t)  # running free
        assert not v.lockstep.active and v.lockstep.stats["lapses"] == 1
        c = Client(v.port)
        ack, _ = c.grant(Grant(0))
        assert ack.progress & LAPSED and v.lockstep.active
    finally:
        gcs.close()
        c.close()
        v.close()


def test_without_a_client_at_boot_the_vehicle_runs_free_after_its_wait():
    v = HeldVehicle(boot_s=0.3)
    try:
        deadline = time.monotonic() + 10.0
        while v.vehicle.time_boot_ms == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert v.vehicle.time_boot_ms > 0 and not v.lockstep.active
    finally:
        v.close()


def test_the_pilot_flies_free_running_when_the_vehicle_does_not_know_the_grant():
    v = HeldVehicle(boot_s=0.0)
    v.endpoint.commands._table.pop(GRANT_CMD)  # stands in for ArduPilot SITL: MAV_CMD_USER_1 is UNSUPPORTED
    notices: list[str] = []
    link = VehicleLink(f"udpout:127.0.0.1:{v.port}", notice=notices.append)
    try:
        link.wait_heartbeat()
        assert not link.in_lockstep
        assert len(notices) == 1 and "UNSUPPORTED" in notices[0] and "free-running" in notices[0]
        link.set_mode("GUIDED")
        assert link.state.mode == 4
    finally:
        link.close()
        v.close()


def test_the_pilot_holds_a_vehicle_that_ran_free_and_says_the_flight_will_not_repeat():
    v = HeldVehicle(boot_s=0.0)
    notices: list[str] = []
    link = VehicleLink(f"udpout:127.0.0.1:{v.port}", notice=notices.append)
    try:
        deadline = time.monotonic() + 10.0
        while v.vehicle.time_boot_ms < 1000 and time.monotonic() < deadline:
            time.sleep(0.01)
        link.wait_heartbeat()
        assert link.in_lockstep and not link.lockstep.repeatable
        assert len(notices) == 1 and "ran free before" in notices[0]
        t = link.lockstep.clock_ms
        link.lockstep.advance(0.25)
        assert 250 <= link.lockstep.clock_ms - t < 250 + v.vehicle.ctrl_dt * 1000.0
        assert v.vehicle.time_boot_ms == link.lockstep.clock_ms
    finally:
        link.close()
        v.close()


def test_a_pilot_thinking_longer_than_the_silence_timeout_keeps_the_clock():
    v = HeldVehicle(silence_s=1.5)  # more than the heartbeat's 1 s period
    link = VehicleLink(f"udpout:127.0.0.1:{v.port}", notice=lambda text: None)
    try:
        link.wait_heartbeat()
        t = link.lockstep.clock_ms
        time.sleep(3.0)  # the pilot computes a decision: its heartbeat thread keeps talking meanwhile
        assert v.vehicle.time_boot_ms == t and v.lockstep.active
        link.lockstep.advance(0.1)
        assert link.lockstep.repeatable and v.lockstep.stats["lapses"] == 0
    finally:
        link.close()
        v.close()


def test_the_snapshot_and_its_answer_come_in_one_datagram_twice(held):
    """Each copy of a grant's answer is one datagram: the snapshot of the instant reached, the battery too, then the ACK."""
    v, c = held
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    codec = new_codec(253, 191)
    try:
        sock.settimeout(0.2)
        sock.sendto(gcs_heartbeat().pack(codec), ("127.0.0.1", v.port))
        sock.sendto(M.MAVLink_command_long_message(1, 1, GRANT_CMD, 0, *Grant(700).params()).pack(codec),
                    ("127.0.0.1", v.port))
        answers = []
        deadline = time.monotonic() + 10.0
        while len(answers) < 2 and time.monotonic() < deadline:
            try:
                data = sock.recv(65535)
            except TimeoutError:
                continue
            msgs = parse_datagram(codec, data)
            if any(m.get_type() == "COMMAND_ACK" and m.command == GRANT_CMD for m in msgs):
                answers.append(msgs)
        assert len(answers) == 2
        for msgs in answers:
            kinds = [m.get_type() for m in msgs]
            assert kinds == ["HEARTBEAT", "LOCAL_POSITION_NED", "DISTANCE_SENSOR", "BATTERY_STATUS", "COMMAND_ACK"]
            reached = msgs[-1].result_param2
            assert 700 <= reached and msgs[1].time_boot_ms == reached and msgs[2].time_boot_ms == reached
        assert answers[0][-1].get_seq() != answers[1][-1].get_seq()  # packed per copy
    finally:
        sock.close()


def test_a_pilot_holding_the_clock_turns_its_streams_off_and_gives_them_back():
    v = HeldVehicle()
    link = VehicleLink(f"udpout:127.0.0.1:{v.port}", notice=lambda text: None)
    gcs = Client(v.port)  # a ground station on the same link: it gets its streams again once the pilot is done
    heard: list[str] = []
    try:
        link.wait_heartbeat()
        assert link.in_lockstep
        link.listeners.append(lambda msg: heard.append(msg.get_type()))
        link.lockstep.advance(20.0)  # a long grant: streamed in simulated time, ATTITUDE would come many times
        assert "ATTITUDE" not in heard and "GLOBAL_POSITION_INT" not in heard
        assert {"LOCAL_POSITION_NED", "DISTANCE_SENSOR", "BATTERY_STATUS"} <= set(heard)  # the snapshot has them
        assert not math.isnan(link.state.battery_consumed_mah)
        link.lockstep.end()  # the vehicle runs free: the link's default streams again
        gcs.recv("ATTITUDE")
        gcs.recv("GLOBAL_POSITION_INT")
    finally:
        link.close()
        gcs.close()
        v.close()


def test_what_a_held_pilot_sends_before_a_grant_reaches_the_vehicle_with_it_in_one_datagram():
    v = HeldVehicle()
    datagrams: list[bytes] = []
    poll = v.link.poll

    def recorded():
        got = poll()
        datagrams.extend(data for _peer, data in got)
        return got

    v.link.poll = recorded
    link = VehicleLink(f"udpout:127.0.0.1:{v.port}", notice=lambda text: None)
    try:
        link.wait_heartbeat()
        link.mav.mav.named_value_float_send(0, b"probe", 1.0)  # stands in for a decision sent before its move
        link.lockstep.advance(0.1)
        codec = new_codec(1, 1)
        kinds = [[m.get_type() for m in parse_datagram(codec, data)] for data in list(datagrams)]
        assert ["NAMED_VALUE_FLOAT", "COMMAND_LONG"] in kinds
    finally:
        link.close()
        v.close()
