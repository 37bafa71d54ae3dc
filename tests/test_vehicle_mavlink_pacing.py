"""Wall-clock pacing of ground-station links, the bandwidth budget, texts before telemetry."""

from __future__ import annotations

from autopilot.mavlink.pacing import LinkPacer
from autopilot.mavlink.streams import StreamSchedule


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class FakePeer:
    def __init__(self, link) -> None:
        self.link = link
        self.got: list[bytes] = []

    def send(self, buf: bytes) -> None:
        self.got.append(buf)


class FakeLink:
    def __init__(self) -> None:
        self.peers = [FakePeer(self)]

    def send_all(self, buf: bytes, exclude=None) -> None:
        for p in self.peers:
            if p is not exclude:
                p.send(buf)


def test_a_paced_stream_keeps_its_rate_in_wall_clock_time_at_any_speedup():
    s = StreamSchedule({1: 4.0}, wall_cap_hz=200.0)
    assert s.paced
    sent = 0
    for i in range(2000):  # 10 wall-clock seconds at 100x: 1000 simulated seconds
        wall = i * 0.005
        sent += len(s.due(wall * 100.0, wall))
    assert 38 <= sent <= 42  # 4 a wall-clock second, not 4 a simulated second (4000)


def test_a_paced_stream_at_real_time_keeps_its_simulated_rate():
    s = StreamSchedule({1: 4.0}, wall_cap_hz=200.0)
    sent = sum(len(s.due(i * 0.005, i * 0.005)) for i in range(2000))
    assert 39 <= sent <= 41


def test_a_client_asking_with_set_message_interval_gets_simulated_rates():
    s = StreamSchedule({1: 4.0}, wall_cap_hz=200.0)
    assert s.set_interval_us(1, 50000)  # 20 Hz, as the pilot asks
    assert not s.paced
    sent = 0
    for i in range(200):  # 1 wall-clock second at 100x: 100 simulated seconds
        wall = i * 0.005
        sent += len(s.due(wall * 100.0, wall))
    assert sent >= 150  # about one per look: capped by the 200 Hz look rate only, as before (not 4)


def test_texts_wait_for_the_budget_and_go_before_telemetry_never_dropped():
    clock, link, stats = Clock(), FakeLink(), {}
    pacer = LinkPacer(link, lambda: 1000.0, clock, stats)  # 1000 bytes a second, bucket >= 1024
    clock.t = 10.0
    texts = [bytes([i]) * 300 for i in range(10)]
    for t in texts:
        pacer.push(t)
    got = link.peers[0].got
    assert 0 < len(got) < 10  # the burst the bucket holds went at once, the rest waits
    assert not pacer.telemetry_ok(40)  # texts waiting: telemetry is skipped
    for _ in range(40):
        clock.t += 0.1
        pacer.flush()
    assert got == texts  # every one, in order
    clock.t += 1.0
    assert pacer.telemetry_ok(40)


def test_telemetry_is_skipped_when_the_budget_is_spent():
    clock, link = Clock(), FakeLink()
    pacer = LinkPacer(link, lambda: 2000.0, clock, {})
    clock.t = 1.0
    sent = 0
    for i in range(1000):  # one wall-clock second, 100-byte samples offered at 1 kHz
        clock.t = 1.0 + i * 0.001
        sent += pacer.telemetry_ok(100)
    assert 20 <= sent <= 35  # ~2000 B/s plus the initial bucket


def test_zero_budget_is_unlimited():
    clock, link = Clock(), FakeLink()
    pacer = LinkPacer(link, lambda: 0.0, clock, {})
    for i in range(100):
        pacer.push(b"x" * 200)
    assert len(link.peers[0].got) == 100 and pacer.telemetry_ok(10_000)


def test_a_reply_to_one_peer_goes_to_that_peer_only():
    clock, link = Clock(), FakeLink()
    other = FakePeer(link)
    link.peers.append(other)
    pacer = LinkPacer(link, lambda: 0.0, clock, {})
    pacer.push(b"reply", to=other)
    pacer.push(b"routed", exclude=other)
    assert other.got == [b"reply"] and link.peers[0].got == [b"routed"]
