"""MAVLink 2 signing on the vehicle, stepped in-process, with pymavlink clients over real UDP.

Unsigned, wrong-key, replayed and right-key traffic: only the right key is obeyed (a PARAM_SET
takes effect, an ARM arms), each rejection is counted by kind and said once per link; the
vehicle's own messages carry valid signatures with rising timestamps; SETUP_SIGNING rules.
"""

from __future__ import annotations

import hashlib
import socket

import pytest
from pymavlink import mavutil

from protocol.mavlink import mavlink, new_codec
from protocol.signing import (NEW_STREAM_WINDOW, TICKS_PER_S, CheckedMAVLink, apply_signing, key_from_passphrase,
                              signing_timestamp)
from mavlink_support import InProcess

M = mavutil.mavlink
KEY = key_from_passphrase("correct-horse")
WRONG = key_from_passphrase("wrong-horse")
PARAM = b"FENCE_ALT_MAX"
REAL32 = M.MAV_PARAM_TYPE_REAL32
REJECTED_TEXT = "Signing: rejected"


def udp_client(port: int, key: bytes | None, system: int, link_id: int = 0):
    """A pymavlink client of the vehicle's udpin port, signing with `key` (None: unsigned); sends nothing yet."""
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=system, source_component=190,
                                      dialect="ardupilotmega")
    apply_signing(conn, key, link_id=link_id)
    return conn


@pytest.fixture
def signed():
    """A vehicle with KEY on two links; its GCS (the InProcess client on link 1) signs with KEY too."""
    sim = InProcess(links=2)
    sim.endpoint.signing.set_key(KEY)
    apply_signing(sim.gcs, KEY)
    extra = []
    sim.extra = extra
    try:
        yield sim
    finally:
        for conn in extra:
            conn.close()
        sim.close()


def param(sim) -> float:
    return sim.vehicle.params.get("FENCE_ALT_MAX")


def rejection_texts(msgs) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT" and m.text.startswith(REJECTED_TEXT)]


def test_the_key_is_mavproxys():
    from MAVProxy.modules.mavproxy_signing import SigningModule

    assert key_from_passphrase("correct-horse") == hashlib.sha256(b"correct-horse").digest()
    assert key_from_passphrase("correct-horse") == SigningModule.passphrase_to_key(None, "correct-horse")


@pytest.mark.parametrize("bad", ["", "two words", "caf\u00e9", "tab\there"])
def test_a_bad_passphrase_is_refused_in_one_line(bad):
    with pytest.raises(ValueError) as err:
        key_from_passphrase(bad)
    assert "\n" not in str(err.value) and "passphrase" in str(err.value)


def test_only_the_right_key_is_obeyed_and_each_rejection_is_counted(signed):
    sim = signed
    before = param(sim)
    unsigned = udp_client(sim.ports[0], None, 200)
    wrong = udp_client(sim.ports[0], WRONG, 201)
    sim.extra += [unsigned, wrong]
    sim.ready_to_arm()
    for conn, value in ((unsigned, 31.0), (wrong, 32.0)):
        conn.mav.param_set_send(1, 1, PARAM, value, REAL32)
        conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    msgs = sim.advance(1.0)
    assert param(sim) == before and not sim.vehicle.armed
    assert not [m for m in msgs if m.get_type() in ("PARAM_VALUE", "COMMAND_ACK")]  # not even refused: unheard
    counts = sim.endpoint.signing.counts
    assert (counts["unsigned"], counts["bad signature"], counts["replayed"]) == (2, 2, 0)
    assert rejection_texts(msgs) == ["Signing: rejected unsigned message on link 1"]

    sim.gcs.mav.param_set_send(1, 1, PARAM, 33.0, REAL32)
    assert sim.wait_for("PARAM_VALUE", lambda m: m.param_id == "FENCE_ALT_MAX", 2).param_value == 33.0
    assert param(sim) == 33.0
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert sim.vehicle.armed
    # more rejections on link 1 are counted, not said again; the first on link 2 is said
    unsigned.mav.param_set_send(1, 1, PARAM, 34.0, REAL32)
    other = udp_client(sim.ports[1], WRONG, 202)
    sim.extra.append(other)
    other.mav.param_set_send(1, 1, PARAM, 35.0, REAL32)
    msgs = sim.advance(0.5)
    assert param(sim) == 33.0 and counts["unsigned"] == 3 and counts["bad signature"] == 3
    assert rejection_texts(msgs) == ["Signing: rejected bad signature message on link 2"]
    assert sim.endpoint.signing.by_link[sim.links[1]]["bad signature"] == 1


def test_replayed_packets_are_rejected_from_any_address_and_link(signed):
    sim = signed
    codec = new_codec(203, 190)
    apply_signing(codec, KEY, link_id=7)
    first = M.MAVLink_param_set_message(1, 1, PARAM, 36.0, REAL32).pack(codec)
    second = M.MAVLink_param_set_message(1, 1, PARAM, 37.0, REAL32).pack(codec)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
    try:
        socks[0].sendto(first, ("127.0.0.1", sim.ports[0]))
        sim.advance(0.2)
        assert param(sim) == 36.0
        socks[0].sendto(second, ("127.0.0.1", sim.ports[0]))
        sim.advance(0.2)
        assert param(sim) == 37.0
        socks[0].sendto(first, ("127.0.0.1", sim.ports[0]))  # the same bytes again: an older timestamp
        socks[1].sendto(first, ("127.0.0.1", sim.ports[0]))  # from another address: a new peer, the same stream
        socks[1].sendto(second, ("127.0.0.1", sim.ports[1]))  # on another link
        sim.advance(0.2)
        assert param(sim) == 37.0
        assert sim.endpoint.signing.counts["replayed"] == 3
        # a stream the vehicle has not heard, signed with the key but more than a minute behind its clock
        stale = mavlink.MAVLink(None, srcSystem=204, srcComponent=190)  # pymavlink's own signing state
        stale.signing.secret_key, stale.signing.sign_outgoing = KEY, True
        stale.signing.timestamp = signing_timestamp() - NEW_STREAM_WINDOW - 10 * TICKS_PER_S
        socks[0].sendto(M.MAVLink_param_set_message(1, 1, PARAM, 38.0, REAL32).pack(stale),
                        ("127.0.0.1", sim.ports[0]))
        sim.advance(0.2)
        assert param(sim) == 37.0 and sim.endpoint.signing.counts["replayed"] == 4
        assert sim.endpoint.signing.counts["unsigned"] == sim.endpoint.signing.counts["bad signature"] == 0
    finally:
        for s in socks:
            s.close()


def forged_future_packet(system: int, component: int, link_id: int) -> bytes:
    """A PARAM_SET in a genuine sender's stream, with a far-future timestamp, signed with the wrong key."""
    forger = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    forger.signing.secret_key, forger.signing.sign_outgoing, forger.signing.link_id = WRONG, True, link_id
    forger.signing.timestamp = 1 << 47
    return M.MAVLink_param_set_message(1, 1, PARAM, 39.0, REAL32).pack(forger)


def test_a_forged_future_timestamp_does_not_lock_the_sender_out(signed):
    sim = signed
    sim.gcs.mav.param_set_send(1, 1, PARAM, 40.0, REAL32)
    sim.advance(0.2)
    link_id = sim.gcs.mav.signing.link_id
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.sendto(forged_future_packet(255, 190, link_id), ("127.0.0.1", sim.ports[0]))
        sim.advance(0.2)
    assert param(sim) == 40.0 and sim.endpoint.signing.counts["bad signature"] == 1
    sim.gcs.mav.param_set_send(1, 1, PARAM, 41.0, REAL32)
    sim.advance(0.2)
    assert param(sim) == 41.0  # the genuine sender's next packet is still newer than its stream's last


def test_pymavlink_alone_would_lock_the_sender_out():
    """Why CheckedMAVLink: pymavlink records the stream's timestamp before it compares the signature."""
    sender = new_codec(255, 190)
    apply_signing(sender, KEY, link_id=0)
    genuine = [M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(sender) for _ in range(2)]
    forged = forged_future_packet(255, 190, 0)
    for cls, locked_out in ((mavlink.MAVLink, True), (CheckedMAVLink, False)):
        rx = cls(None, 1, 1)
        rx.robust_parsing = True
        rx.signing.secret_key = KEY
        rx.signing.timestamp = signing_timestamp()
        got = [rx.parse_buffer(buf)[0].get_type() for buf in (genuine[0], forged, genuine[1])]
        assert got == ["HEARTBEAT", "BAD_DATA", "BAD_DATA" if locked_out else "HEARTBEAT"], cls


def signature_ok(buf: bytes, key: bytes) -> bool:
    """The MAVLink 2 signature check written out from the spec: SHA-256(key + packet without signature)[:6]."""
    return bool(buf[2] & M.MAVLINK_IFLAG_SIGNED) and hashlib.sha256(key + buf[:-6]).digest()[:6] == buf[-6:]


def test_the_vehicles_messages_carry_valid_signatures_with_rising_timestamps(signed):
    sim = signed
    msgs = sim.advance(3.0)
    assert len(msgs) > 100
    stamps = []
    for m in msgs:
        buf = bytes(m.get_msgbuf())
        assert signature_ok(buf, KEY), m.get_type()
        assert buf[-13] == 0  # link id: the vehicle's link 1 is its channel 0
        stamps.append(int.from_bytes(buf[-12:-6], "little"))
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert abs(stamps[-1] - signing_timestamp()) < 5 * TICKS_PER_S  # on the wall clock, not one tick per packet
    # an independent receiver: pymavlink's own codec with the key and no unsigned callback accepts them all
    rx = mavlink.MAVLink(None, 1, 1)
    rx.robust_parsing = True
    rx.signing.secret_key = KEY
    rx.signing.timestamp = signing_timestamp()
    assert all(rx.parse_buffer(bytes(m.get_msgbuf()))[0].get_type() == m.get_type() for m in msgs)


def test_radio_status_passes_unsigned_as_in_ardupilot(signed):
    sim = signed
    radio = udp_client(sim.ports[0], None, 51)
    sim.extra.append(radio)
    radio.mav.radio_status_send(200, 190, 100, 50, 40, 0, 0)
    msgs = sim.advance(0.3)
    assert any(m.get_type() == "RADIO_STATUS" and m.get_srcSystem() == 51 for m in msgs)  # routed to the GCS
    assert sum(sim.endpoint.signing.counts.values()) == 0


def setup_signing(conn, key: bytes, stamp: int | None = None, target: int = 1) -> None:
    conn.mav.setup_signing_send(target, 1, list(key), signing_timestamp() if stamp is None else stamp)


def test_setup_signing_over_any_link_while_there_is_no_key():
    sim = InProcess(links=2)
    extra = []
    try:
        assert not sim.endpoint.signing.enabled
        operator = udp_client(sim.ports[1], None, 210)
        extra.append(operator)
        setup_signing(operator, KEY)
        sim.advance(0.3)
        assert sim.endpoint.signing.key == KEY
        before = param(sim)
        sim.gcs.mav.param_set_send(1, 1, PARAM, 42.0, REAL32)  # sim.gcs has no key: now refused
        msgs = sim.advance(0.3)
        assert param(sim) == before and sim.endpoint.signing.counts["unsigned"] >= 1
        assert rejection_texts(msgs)  # the unsigned GCS still shows what the vehicle says (unchecked)
        apply_signing(operator, KEY)
        operator.mav.param_set_send(1, 1, PARAM, 43.0, REAL32)
        sim.advance(0.3)
        assert param(sim) == 43.0
    finally:
        for conn in extra:
            conn.close()
        sim.close()


def test_with_a_key_only_a_signed_setup_signing_is_accepted(signed):
    sim = signed
    new = key_from_passphrase("new-horse")
    intruder = udp_client(sim.ports[0], None, 211)
    forger = udp_client(sim.ports[1], WRONG, 212)
    sim.extra += [intruder, forger]
    setup_signing(intruder, new)
    setup_signing(forger, new)
    sim.advance(0.3)
    signing = sim.endpoint.signing
    assert signing.key == KEY and signing.counts["unsigned"] == 1 and signing.counts["bad signature"] == 1
    setup_signing(sim.gcs, new)  # signed with the current key: the operator changes the key
    sim.advance(0.3)
    assert signing.key == new
    sim.gcs.mav.param_set_send(1, 1, PARAM, 44.0, REAL32)  # still signing with the old key
    sim.advance(0.3)
    assert param(sim) != 44.0 and signing.counts["bad signature"] == 2
    apply_signing(sim.gcs, new)
    setup_signing(sim.gcs, bytes(32), stamp=0)  # zeros and timestamp 0: signing off (MAVProxy's `signing remove`)
    sim.advance(0.3)
    assert not signing.enabled
    intruder.mav.param_set_send(1, 1, PARAM, 45.0, REAL32)
    sim.advance(0.3)
    assert param(sim) == 45.0


def test_setup_signing_is_never_forwarded(signed):
    sim = signed
    listener = udp_client(sim.ports[0], KEY, 213)
    sim.extra.append(listener)
    listener.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # now a peer of link 1
    sim.advance(0.2)
    setup_signing(sim.gcs, KEY, target=0)  # broadcast: handled by the vehicle, sent nowhere else
    sim.gcs.mav.param_set_send(0, 0, PARAM, 46.0, REAL32)  # a broadcast that is forwarded, for comparison
    sim.advance(0.3)
    got = []
    while (m := listener.recv_match(blocking=False)) is not None:
        got.append(m.get_type())
    assert "PARAM_SET" in got and "SETUP_SIGNING" not in got
