"""`--signing PASSPHRASE` on `xdrone vehicle` and `xdrone station` as a user runs them, and MAVProxy's `signing`.

MAVProxy types `signing setup PASSPHRASE` at its prompt (its SETUP_SIGNING goes out unsigned, so
a vehicle that already has the key refuses it, as ArduPilot would; MAVProxy then signs with the
same key) and its next commands are obeyed.
"""

from __future__ import annotations

import re
import subprocess

import pytest
from pymavlink import mavutil

from mavlink_support import VehicleProcess
from protocol.signing import key_from_passphrase
from xdrone.scenario.processes import XDRONE, free_udp_port

M = mavutil.mavlink
PASSPHRASE = "mailbox-42"


@pytest.mark.parametrize("command, bad", [(["vehicle", "--speedup", "max", "--duration", "0.1"], ""),
                                          (["station", "--no-console", "--duration", "0.1"], "two words")])
def test_a_bad_signing_value_is_one_line_and_exit_2(command, bad, tmp_path):
    res = subprocess.run([*XDRONE, *command, "--signing", bad], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--signing" in lines[0] and "passphrase" in lines[0], res.stderr
    assert "Traceback" not in res.stderr and "ready" not in res.stdout


def test_a_signed_vehicle_open_to_the_network_does_not_warn_and_says_it_signs():
    res = subprocess.run([*XDRONE, "vehicle", "--speedup", "max", "--duration", "0.5", "--signing", PASSPHRASE,
                          "--link", f"udpin:0.0.0.0:{free_udp_port('0.0.0.0')}"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "without MAVLink signing" not in res.stderr
    assert "MAVLink 2 signing" in res.stdout.splitlines()[0]
    assert "signing rejected 0 unsigned, 0 bad signature, 0 replayed" in res.stdout


@pytest.mark.slow
def test_mavproxy_signing_setup_then_commands_work(tmp_path, observer, mavproxy):
    veh = VehicleProcess("--signing", PASSPHRASE, links=2, speedup="max")
    mp = obs = None
    try:
        obs = observer(veh.ports[1], key_from_passphrase(PASSPHRASE))
        mp = mavproxy(f"udpout:127.0.0.1:{veh.ports[0]}", tmp_path)
        mp.expect(r"Detected vehicle 1:1")  # MAVProxy without a key reads signed messages unchecked
        # its unsigned requests (heartbeats, the parameter download) are refused, and the vehicle says so
        obs.wait(lambda _: "Signing: rejected unsigned message on link 1" in mp.out, 20, "the rejection text")
        mp.send("signing setup " + PASSPHRASE)
        mp.expect(r"Sent secret_key")
        mp.expect(r"Setup signing key")
        mp.send("param fetch")
        mp.expect(r"Received \d+ parameters", timeout=30)
        mp.send("param set FENCE_ALT_MAX 31")
        obs.wait(lambda _: ("FENCE_ALT_MAX", 31.0) in obs.params, 20, "the signed PARAM_SET's echo")
        assert mp.arm() == "ACCEPTED"
        assert obs.rejected == 0  # everything the vehicle sent carried a valid signature
        assert obs.texts.count("Signing: rejected unsigned message on link 1") == 1
        assert mp.out.count("Signing: rejected unsigned message on link 1") == 1
    finally:
        if obs is not None:
            obs.close()
        if mp is not None:
            mp.close()
        code = veh.stop()
    out = veh.output()
    assert code == 0, out
    assert "Traceback" not in out
    rejected = re.search(r"signing rejected (\d+) unsigned, 0 bad signature, 0 replayed", out)
    assert rejected and int(rejected.group(1)) >= 2, out  # at least MAVProxy's first heartbeat and its SETUP_SIGNING
