"""`--signing PASSPHRASE` on `xdrone vehicle` and `xdrone station` as a user runs them, and MAVProxy's `signing`.

MAVProxy types `signing setup PASSPHRASE` at its prompt (its SETUP_SIGNING goes out unsigned, so
a vehicle that already has the key refuses it, as ArduPilot would; MAVProxy then signs with the
same key) and its next commands are obeyed.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil

from protocol.signing import apply_signing, key_from_passphrase
from test_clients_mavproxy import MavProxy
from test_mavlink_support import VehicleProcess
from xdrone.scenario.processes import free_udp_port

M = mavutil.mavlink
XDRONE = [sys.executable, "-m", "xdrone.cli"]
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


class SignedObserver:
    """A pymavlink client on the vehicle's second link, signing with the key, recording PARAM_VALUE and texts."""

    def __init__(self, port: int, key: bytes) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=254, source_component=190,
                                               dialect="ardupilotmega")
        apply_signing(self.conn, key)
        self.params: list[tuple[str, float]] = []
        self.texts: list[str] = []
        self.rejected = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        last_hb = 0.0
        while not self._stop.is_set():
            if time.monotonic() - last_hb > 0.5:
                last_hb = time.monotonic()
                self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "BAD_DATA" and str(getattr(msg, "reason", "")).startswith("Invalid signature"):
                self.rejected += 1  # anything from the vehicle that is not signed with the key
            elif kind == "PARAM_VALUE":
                self.params.append((msg.param_id, msg.param_value))
            elif kind == "STATUSTEXT":
                self.texts.append(msg.text)

    def wait(self, cond, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return
            time.sleep(0.05)
        raise AssertionError(f"never saw {what}; params {self.params[-5:]}, texts {self.texts[-5:]}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.conn.close()


@pytest.mark.slow
def test_mavproxy_signing_setup_then_commands_work(tmp_path):
    veh = VehicleProcess("--signing", PASSPHRASE, links=2, speedup="max")
    mp = obs = None
    try:
        obs = SignedObserver(veh.ports[1], key_from_passphrase(PASSPHRASE))
        mp = MavProxy(f"udpout:127.0.0.1:{veh.ports[0]}", tmp_path)
        mp.expect(r"Detected vehicle 1:1")  # MAVProxy without a key reads signed messages unchecked
        # its unsigned requests (heartbeats, the parameter download) are refused, and the vehicle says so
        obs.wait(lambda: "Signing: rejected unsigned message on link 1" in mp.out, 20, "the rejection text")
        mp.send("signing setup " + PASSPHRASE)
        mp.expect(r"Sent secret_key")
        mp.expect(r"Setup signing key")
        mp.send("param fetch")
        mp.expect(r"Received \d+ parameters", timeout=30)
        mp.send("param set FENCE_ALT_MAX 31")
        obs.wait(lambda: ("FENCE_ALT_MAX", 31.0) in obs.params, 20, "the signed PARAM_SET's echo")
        deadline = time.monotonic() + 30
        while True:  # the pre-arm checks pass once GPS and the estimator have settled
            mp.send("arm throttle")
            m = mp.expect(r"COMPONENT_ARM_DISARM: (ACCEPTED|FAILED)")
            if m.group(1) == "ACCEPTED" or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert m.group(1) == "ACCEPTED"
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
