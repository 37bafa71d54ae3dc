"""The pilot signs: it flies `xdrone vehicle --signing PASS` with the right passphrase only."""

from __future__ import annotations

import subprocess

import pytest

from mavclient.vehicle_link import LinkError, VehicleLink
from protocol.signing import key_from_passphrase
from xdrone.scenario.processes import XDRONE

pytestmark = pytest.mark.slow


def test_the_pilot_flies_a_signing_vehicle_with_the_right_passphrase_only(vehicle_process):
    signed_vehicle = vehicle_process("--signing", "kestrel").ports[0]
    wrong = VehicleLink(f"udpout:127.0.0.1:{signed_vehicle}", wall_timeout_s=2.0, notice=lambda text: None,
                        signing_key=key_from_passphrase("sparrow"))
    try:
        with pytest.raises(LinkError, match="no vehicle heartbeat"):
            wrong.wait_heartbeat()  # every message of the vehicle fails its signature check here, and ours there
    finally:
        wrong.close()
    notices: list[str] = []
    right = VehicleLink(f"udpout:127.0.0.1:{signed_vehicle}", notice=notices.append,
                        signing_key=key_from_passphrase("kestrel"))
    try:
        right.wait_heartbeat()
        assert right.in_lockstep, notices  # the grant and its answer were signed and taken
        right.set_mode("GUIDED")
        right.arm()
        right.takeoff(2.0)
        assert right.state.armed and -right.state.down >= 1.9
    finally:
        right.close()


def test_a_bad_passphrase_is_one_line_and_exit_2():
    res = subprocess.run([*XDRONE, "fly", "--model", "nowhere.zip", "--signing", "two words"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "xdrone fly: error: --signing: the signing passphrase must not contain spaces "
        "(MAVProxy's `signing setup` takes one word)"]
