"""The vehicle and the station listen on this machine only by default; beyond it is explicit, and it says so."""

from __future__ import annotations

import subprocess

import pytest

from xdrone.commands.vehicle import DEFAULT_LINKS, listens_beyond_machine
from xdrone.scenario.processes import XDRONE, free_udp_port

WARNING = "open to the network without MAVLink signing"


def test_default_links_are_loopback_only():
    assert DEFAULT_LINKS and all(link.split(":")[1] == "127.0.0.1" for link in DEFAULT_LINKS)
    assert not any(listens_beyond_machine(link) for link in DEFAULT_LINKS)


@pytest.mark.parametrize("link, exposed", [
    ("udpin:0.0.0.0:14550", True), ("udp:192.168.1.5:14550", True), ("tcpin:0.0.0.0:5760", True),
    ("0.0.0.0:14550", True), ("udpin:[::]:14550", True),
    ("udpin:127.0.0.1:14550", False), ("udpin:localhost:14550", False), ("tcpin:127.0.0.1:5760", False),
    ("udpout:10.0.0.2:14550", False), ("tcp:10.0.0.2:5760", False), ("/dev/ttyUSB0", False),
])
def test_which_links_listen_beyond_the_machine(link, exposed):
    assert listens_beyond_machine(link) is exposed


def run_vehicle(link: str) -> subprocess.CompletedProcess:
    return subprocess.run([*XDRONE, "vehicle", "--speedup", "max", "--duration", "0.5", "--link", link],
                          capture_output=True, text=True, timeout=120)


def test_listening_on_every_interface_is_said_once_at_start():
    res = run_vehicle(f"udpin:0.0.0.0:{free_udp_port('0.0.0.0')}")
    assert res.returncode == 0, res.stderr
    assert res.stderr.count(WARNING) == 1 and "0.0.0.0" in res.stderr
    assert "ready" in res.stdout


def test_loopback_link_says_nothing():
    res = run_vehicle(f"udpin:127.0.0.1:{free_udp_port()}")
    assert res.returncode == 0, res.stderr
    assert WARNING not in res.stderr and "ready on udpin:127.0.0.1" in res.stdout


STATION_WARNING = "xdrone station: warning: open to the network without MAVLink signing"


def run_station(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*XDRONE, "station", "--no-console", "--duration", "0.3", *args],
                          capture_output=True, text=True, timeout=60)


def test_the_station_listens_on_this_machine_only_by_default():
    from xdrone.commands.station import DEFAULT_CONNECT

    assert DEFAULT_CONNECT.startswith("udpin:127.0.0.1:") and not listens_beyond_machine(DEFAULT_CONNECT)


def test_a_station_open_to_the_network_without_signing_says_so_once(tmp_path):
    res = run_station("--connect", f"udpin:0.0.0.0:{free_udp_port('0.0.0.0')}", "--tlog", str(tmp_path / "a.tlog"))
    assert res.returncode == 0, res.stderr
    assert res.stderr.count(STATION_WARNING) == 1
    res = run_station("--connect", f"udpin:127.0.0.1:{free_udp_port()}", "--tlog", str(tmp_path / "b.tlog"))
    assert res.returncode == 0, res.stderr
    assert STATION_WARNING not in res.stderr
