"""The link-fault relay (`xdrone relay`, the linkfaults package): its fault model, its scheduler, real sockets, the CLI."""

from __future__ import annotations

import json
import math
import signal
import socket
import subprocess
import time

import pytest

from protocol.errors import XdroneError
from protocol.mavlink import connect, mavlink, new_codec
from linkfaults.engine import Relay, parse_endpoint
from linkfaults.model import REORDER_HOLD_S, DirectionFaults, FaultConfig, parse_duration, parse_percent
from xdrone.scenario.processes import XDRONE, end_process, free_udp_port

N = 10_000


def run_model(config: FaultConfig, n: int = N, payload=lambda i: i.to_bytes(4, "big"), dt: float = 0.001):
    """Feed n datagrams, one every dt seconds of the model's clock; (deliveries, model) with deliveries in
    delivery order as (due, received_at, bytes)."""
    model = DirectionFaults(config)
    out = []
    for i in range(n):
        now = i * dt
        out += [(due, now, data) for due, data in model.expire(now)]
        out += [(due, now, data) for due, data in model.schedule(payload(i), now)]
    out += [(due, n * dt + 1, data) for due, data in model.expire(n * dt + 10)]
    out.sort(key=lambda x: x[0])  # stable: equal due times keep the model's order, as the relay's heap does
    return out, model


def binomial_ok(count: int, n: int, p: float) -> bool:
    """Within 4.5 standard deviations of n*p (a correct model fails this about once in 150 000 seeds)."""
    return abs(count - n * p) <= 4.5 * math.sqrt(n * p * (1 - p))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_loss_rate_is_within_binomial_bounds(seed):
    out, model = run_model(FaultConfig(loss=0.2, seed=seed))
    c = model.counts
    assert binomial_ok(c.dropped, N, 0.2), c
    assert c.received == N and c.sent == len(out) == N - c.dropped


def test_the_pattern_is_the_seeds_and_not_the_traffics():
    config = FaultConfig(loss=0.2, duplicate=0.05, reorder=0.02, corrupt=0.01, jitter_s=0.01, latency_s=0.05, seed=7)

    def fates(payload):
        m = DirectionFaults(config)
        return [len(m.schedule(payload(i), i * 0.001)) for i in range(2000)]

    small = fates(lambda i: bytes([i % 256]))
    assert small == fates(lambda i: bytes(200 + i % 50))  # other sizes and bytes: the same fates
    assert small != [len(DirectionFaults(FaultConfig(**{**config.__dict__, "seed": 8})).schedule(b"x", i * 0.001))
                     for i in range(2000)]
    forward, back = DirectionFaults(config, "forward"), DirectionFaults(config, "back")
    assert [len(forward.schedule(b"x", 0)) for _ in range(500)] != [len(back.schedule(b"x", 0)) for _ in range(500)]


def test_jitter_never_reorders_and_latency_is_in_the_due_times():
    out, model = run_model(FaultConfig(latency_s=0.1, jitter_s=0.02, seed=3), n=2000)
    received = [int.from_bytes(d, "big") for _, _, d in out]
    assert received == list(range(2000))  # a FIFO link: jitter alone never reorders
    delays = [due - at for due, at, _ in out]
    assert all(0.08 - 1e-9 <= d <= 0.12 + 1e-9 for d in delays)
    assert max(delays) - min(delays) > 0.02  # the jitter is there
    exact, _ = run_model(FaultConfig(latency_s=0.1, seed=3), n=100)
    assert all(due - at == pytest.approx(0.1) for due, at, _ in exact)


def test_a_reordered_datagram_comes_right_after_the_next_one():
    out, model = run_model(FaultConfig(reorder=0.05, seed=4), n=4000)
    order = [int.from_bytes(d, "big") for _, _, d in out]
    assert sorted(order) == list(range(4000))  # nothing lost, nothing added
    swaps = [(a, b) for a, b in zip(order, order[1:]) if b < a]
    assert swaps and all(a == b + 1 for a, b in swaps)  # each one overtaken by exactly the next datagram
    assert len(swaps) == model.counts.reordered
    assert binomial_ok(model.counts.reordered, 4000, 0.05 * 0.95)  # held only when nothing is already held
    # A quiet link: nothing overtakes, so the held datagram goes on its own once the hold expires.
    m = DirectionFaults(FaultConfig(reorder=1.0, seed=1))
    assert m.schedule(b"a", 0.0) == [] and m.expire(REORDER_HOLD_S / 2) == []
    assert m.expire(REORDER_HOLD_S + 0.01) == [(REORDER_HOLD_S + 0.01, b"a")] and m.counts.held_late == 1


def test_duplicates_are_identical_copies_in_order():
    out, model = run_model(FaultConfig(duplicate=0.1, seed=5))
    order = [int.from_bytes(d, "big") for _, _, d in out]
    assert order == sorted(order)
    assert binomial_ok(model.counts.duplicated, N, 0.1)
    assert len(order) - len(set(order)) == model.counts.duplicated


def test_corruption_changes_bytes_and_mavlink_refuses_the_result():
    codec = new_codec()
    packet = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(codec))
    out, model = run_model(FaultConfig(corrupt=1.0, seed=6), n=300, payload=lambda i: packet)
    assert model.counts.corrupted == 300
    for _, _, data in out:
        changed = sum(a != b for a, b in zip(data, packet))
        assert len(data) == len(packet) and 1 <= changed <= 3
    parser = new_codec()
    parsed = [m for _, _, data in out for m in (parser.parse_buffer(data) or []) if m.get_type() == "HEARTBEAT"]
    assert len(parsed) < 10  # the CRC catches all but a corrupted field that MAVLink does not cover
    few, m2 = run_model(FaultConfig(corrupt=0.001, seed=6), payload=lambda i: packet)
    assert binomial_ok(m2.counts.corrupted, N, 0.001) and sum(d != packet for _, _, d in few) == m2.counts.corrupted


@pytest.mark.parametrize("call, message", [
    (lambda: FaultConfig(loss=1.5), "loss must be a percentage"),
    (lambda: parse_percent("lots", "--loss"), "--loss must be a percentage"),
    (lambda: parse_percent("101", "--duplicate"), "--duplicate must be a percentage in [0, 100]"),
    (lambda: parse_percent("nan", "--loss"), "--loss"),
    (lambda: parse_duration("fast", "--latency"), "--latency must be a duration"),
    (lambda: parse_duration("-5ms", "--jitter"), "--jitter must be a duration in"),
    (lambda: parse_duration("inf", "--latency"), "--latency"),
    (lambda: parse_endpoint("127.0.0.1:5", "udpin:", "--listen"), "--listen must be udpin:HOST:PORT"),
    (lambda: parse_endpoint("udpout:host:x", "udpout:", "--to"), "numeric port"),
])
def test_bad_values_name_the_option(call, message):
    with pytest.raises(XdroneError) as err:
        call()
    assert message in str(err.value)


def test_durations_and_percentages_parse():
    assert parse_duration("100ms", "x") == pytest.approx(0.1) and parse_duration("0.1s", "x") == pytest.approx(0.1)
    assert parse_duration("20", "x") == pytest.approx(0.02) and parse_duration(250, "x") == pytest.approx(0.25)
    assert parse_percent("20%", "x") == pytest.approx(0.2) and parse_percent(0.1, "x") == pytest.approx(0.001)


def recv_all(sock: socket.socket, n: int, timeout: float = 5.0) -> list[bytes]:
    """Up to n datagrams, waiting at most `timeout` wall-clock seconds in all."""
    got, deadline = [], time.monotonic() + timeout
    while len(got) < n and time.monotonic() < deadline:
        sock.settimeout(max(deadline - time.monotonic(), 0.01))
        try:
            got.append(sock.recvfrom(65535)[0])
        except TimeoutError:
            break
    return got


def udp(port: int = 0) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    return s


def test_relay_forwards_both_ways_with_real_sockets():
    server, client = udp(), udp()
    relay = Relay(("127.0.0.1", 0), server.getsockname(), FaultConfig(loss=0.3, latency_s=0.01, seed=9)).start()
    try:
        for i in range(300):
            client.sendto(i.to_bytes(2, "big"), ("127.0.0.1", relay.port))
        got = recv_all(server, 300, timeout=2.0)
        stats = relay.stats()["directions"]["forward"]
        assert len(got) == stats["out"] == 300 - stats["dropped"] and 50 < stats["dropped"] < 130
        assert [int.from_bytes(g, "big") for g in got] == sorted(int.from_bytes(g, "big") for g in got)
        # answers go back to the last sender
        for i in range(100):
            server.sendto(b"ack%d" % i, relay.back.getsockname())  # where the relay sent from
        back = recv_all(client, 100, timeout=2.0)
        assert len(back) == relay.stats()["directions"]["back"]["out"] and all(b.startswith(b"ack") for b in back)
    finally:
        stats = relay.stop()
        assert relay.stop() == stats  # a second stop is harmless
        server.close()
        client.close()


def test_mavlink_processes_talk_through_the_relay():
    """pymavlink on both ends: a vehicle-like udpin and a station-like udpout see each other's heartbeats."""
    server_port = free_udp_port()
    server = connect(f"udpin:127.0.0.1:{server_port}", 1, 1)
    with Relay(("127.0.0.1", 0), ("127.0.0.1", server_port), FaultConfig(latency_s=0.02, duplicate=0.5, seed=1)) as r:  # duplicates: pymavlink copes
        client = connect(f"udpout:127.0.0.1:{r.port}", 252, 190)
        try:
            deadline, seen = time.monotonic() + 10, set()
            while seen != {"server", "client"} and time.monotonic() < deadline:
                client.mav.heartbeat_send(6, 8, 0, 0, 4)
                if server.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1) is not None:
                    seen.add("server")
                    server.mav.heartbeat_send(2, 3, 0, 0, 4)
                if client.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1) is not None:
                    seen.add("client")
            assert seen == {"server", "client"}
        finally:
            client.close()
            server.close()


def test_cli_prints_counts_on_sigterm_and_writes_stats(tmp_path):
    server, client = udp(), udp()
    port = free_udp_port()
    stats_file = tmp_path / "stats.json"
    proc = subprocess.Popen([*XDRONE, "relay", "--listen", f"udpin:127.0.0.1:{port}", "--to",
                             f"udpout:127.0.0.1:{server.getsockname()[1]}", "--loss", "20", "--latency", "10ms",
                             "--seed", "3", "--stats", str(stats_file)], stdout=subprocess.PIPE, text=True)
    try:
        assert "ready" in proc.stdout.readline()
        for i in range(200):
            client.sendto(b"%d" % i, ("127.0.0.1", port))
        got = recv_all(server, 200, timeout=2.0)
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0
        doc = json.loads(stats_file.read_text())
        fwd = doc["directions"]["forward"]
        assert fwd["in"] == 200 and fwd["out"] == len(got) == 200 - fwd["dropped"]
        assert f"in 200, dropped {fwd['dropped']}" in out and "back" in out
    finally:
        end_process(proc)
        server.close()
        client.close()


@pytest.mark.parametrize("args, message", [
    (["--loss", "120"], "--loss must be a percentage in [0, 100]"),
    (["--latency", "soon"], "--latency must be a duration"),
    (["--listen", "127.0.0.1:9"], "--listen must be udpin:HOST:PORT"),
    (["--to", "udpin:127.0.0.1:9"], "--to must be udpout:HOST:PORT"),
])
def test_cli_bad_options_exit_2_in_one_line(args, message):
    base = {"--listen": "udpin:127.0.0.1:0", "--to": "udpout:127.0.0.1:9"}
    for i in range(0, len(args), 2):
        base[args[i]] = args[i + 1]
    res = subprocess.run([*XDRONE, "relay", *[x for kv in base.items() for x in kv]], capture_output=True, text=True,
                         timeout=30)
    assert res.returncode == 2
    assert message in res.stderr and res.stderr.strip().count("\n") == 0 and "Traceback" not in res.stderr
