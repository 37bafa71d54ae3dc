"""Real ground-station clients show the station's explanations: MAVProxy and MAVSDK-Python 4.x.

Each client runs as its own process; a pymavlink pilot in the test sends real decisions to
`xdrone station`, which sends its texts to the client as well as back to the pilot.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from introspection.replay import replay_log
from protocol.mavlink import connect, mavlink
from synthetic import decisions
from xdrone.scenario.processes import end_process
from station_support import MAVSDK_CLIENT, Pilot
from xdrone.scenario.processes import free_udp_port

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
ENV = dict(os.environ, PYTHONPATH=str(ROOT))


def _stop(proc: subprocess.Popen) -> None:
    end_process(proc, 10, (signal.SIGTERM, signal.SIGKILL))


def _station(pilot_port: int, client_port: int, tmp_path: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "xdrone.cli", "station", "--connect", f"udpin:127.0.0.1:{pilot_port}",
                             "--connect", f"udpout:127.0.0.1:{client_port}", "--no-console",
                             "--tlog", str(tmp_path / "s.tlog"), *extra], cwd=ROOT, env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
@pytest.mark.skipif(not (VENV_BIN / "mavproxy.py").exists() and shutil.which("mavproxy.py") is None,
                    reason="MAVProxy not installed")
def test_mavproxy_prints_the_explanations(tmp_path):
    pilot_port, mp_port = free_udp_port(), free_udp_port()
    mavproxy = str(VENV_BIN / "mavproxy.py") if (VENV_BIN / "mavproxy.py").exists() else "mavproxy.py"
    mp = subprocess.Popen([sys.executable, mavproxy, f"--master=udpin:127.0.0.1:{mp_port}", "--non-interactive",
                           f"--state-basedir={tmp_path}", f"--logfile={tmp_path / 'mp.tlog'}"], cwd=tmp_path, env=ENV,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    station = _station(pilot_port, mp_port, tmp_path)
    pilot = Pilot(pilot_port)
    try:
        pilot.wait_for_station(timeout=30)
        pilot.explain(list(decisions(4, seed=21)))
        time.sleep(1.0)  # MAVProxy prints what it has received
    finally:
        pilot.close()
        _stop(station)
        _stop(mp)
    out = mp.stdout.read()
    mp.stdout.close()
    station.stderr.close()
    for text in pilot.whole:  # short forms and the chunked long texts, reassembled by MAVProxy
        assert text in out, f"MAVProxy did not print {text!r}"




@pytest.mark.slow
def test_mavsdk_status_text_receives_the_explanations(tmp_path):
    pytest.importorskip("mavsdk.asyncio")
    pilot_port, sdk_port = free_udp_port(), free_udp_port()
    script = tmp_path / "client.py"
    script.write_text(MAVSDK_CLIENT)
    client = subprocess.Popen([sys.executable, str(script), str(sdk_port), "60"], env=ENV,
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    # MAVSDK attaches to an autopilot and shows only texts from that system: the stand-in vehicle
    # (1/1) sends heartbeats, and the station runs as component 190 of the vehicle's system.
    vehicle = connect(f"udpout:127.0.0.1:{sdk_port}", 1, 1)
    station = _station(pilot_port, sdk_port, tmp_path, "--sysid", "1")
    pilot = Pilot(pilot_port, station=(1, 190))
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(client.stdout), daemon=True)  # ends at EOF
    reader.start()
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and "READY\n" not in lines:
            vehicle.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4)
            time.sleep(0.2)
        assert "READY\n" in lines, "MAVSDK did not find the vehicle"
        pilot.wait_for_station(timeout=30)
        pilot.explain(list(decisions(3, seed=22)))
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not all(f"TEXT {t}\n" in lines for t in pilot.whole):
            vehicle.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4)
            time.sleep(0.2)
    finally:
        pilot.close()
        vehicle.close()
        _stop(station)
        _stop(client)
        reader.join(timeout=10)
        station.stderr.close()
        client.stdout.close()
    texts = [line[5:].rstrip("\n") for line in lines if line.startswith("TEXT ")]
    for text in pilot.whole:
        assert text in texts, f"MAVSDK did not deliver {text!r}; got {texts}"
    # The replay recognises a station running under the vehicle's system id too.
    assert replay_log(tmp_path / "s.tlog").live_match() is True
