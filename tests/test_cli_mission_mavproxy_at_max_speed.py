"""MAVProxy on an extra link of a `--speedup max` mission shows every explanation the station sent.

As a user runs it: `xdrone mission m.toml --link udpout:...` with MAVProxy listening on that link
(`--target-system=1 --target-component=0`, so it shows the station's texts, routed through the
vehicle, as well as the autopilot's). The explanations the station sent are read back from the
session tlog with the replay; each must be in MAVProxy's output.

XDRONE_SPEED_SEEDS="2 3 4 5 6" runs the check with other mission seeds.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from introspection.replay import replay_log
from xdrone.scenario.processes import end_process, free_udp_ports

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "mission_files" / "models" / "episodic-history" / "model.zip"
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
SEEDS = [int(s) for s in os.environ.get("XDRONE_SPEED_SEEDS", "2").split()]


def _mission(tmp_path: Path, seed: int) -> Path:
    path = tmp_path / "m.toml"
    path.write_text(f"""
[mission]
name = "mavproxy-max"
task = "episodic"
seed = {seed}
model = "{MODEL}"
speedup = "max"
[sensors]
range_noise = 0  # a history agent learnt on an exact range sensor and needs one (its path grows 3x at 0.3 m)
[world]
mailboxes = [[14.5, 16.5]]
[flight]
start = [10, 10]
[expect]
found_within_steps = 40
""")
    return path


@pytest.mark.parametrize("seed", SEEDS)
def test_mavproxy_at_max_speed_shows_every_explanation(tmp_path, seed):
    (mp_port,) = free_udp_ports(1)
    mission_file = _mission(tmp_path, seed)
    out: list[str] = []
    mavproxy = subprocess.Popen(
        [sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{mp_port}", "--target-system=1",
         "--target-component=0", "--non-interactive", f"--state-basedir={tmp_path}",
         f"--logfile={tmp_path / 'mp.tlog'}"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    reader = threading.Thread(target=lambda: out.extend(mavproxy.stdout), daemon=True)
    reader.start()
    mission = None
    try:
        time.sleep(1.0)  # MAVProxy listening before the vehicle starts sending
        t0 = time.monotonic()
        mission = subprocess.run([sys.executable, "-m", "xdrone.cli", "mission", str(mission_file),
                                  "--out", str(tmp_path / "out"), "--no-review", "--link", f"udpout:127.0.0.1:{mp_port}"],
                                 capture_output=True, text=True, timeout=300)
        wall = time.monotonic() - t0
        replay = replay_log(tmp_path / "out" / "session.tlog")
        shorts = [e.short for e in replay.explanations]
        longs = [e.long for e in replay.explanations]
        deadline = time.monotonic() + 20  # MAVProxy may still be printing what it received
        while time.monotonic() < deadline and not all(s in "".join(out) for s in shorts + longs):
            time.sleep(0.2)
    finally:
        end_process(mavproxy, 15, (signal.SIGTERM, signal.SIGKILL))
        reader.join(timeout=10)
    assert mission.returncode == 0, mission.stdout[-2000:] + mission.stderr[-2000:]
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    printed = "".join(out)
    missing_short = [s for s in shorts if s not in printed]
    missing_long = [s for s in longs if s not in printed]
    print(f"seed {seed}: mission wall {wall:.1f} s (report {report.get('wall_time_s')}), "
          f"{len(shorts) - len(missing_short)}/{len(shorts)} short, "
          f"{len(longs) - len(missing_long)}/{len(longs)} long")
    assert shorts, "the station sent no explanation"
    assert not missing_short, f"MAVProxy did not print {len(missing_short)} short texts, e.g. {missing_short[:2]}"
    assert not missing_long, f"MAVProxy did not print {len(missing_long)} long texts, e.g. {missing_long[:2]}"
