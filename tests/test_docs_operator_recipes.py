"""docs/python.md's example runs as written and prints what the page says; docs/ground-stations.md's recipes use
the vehicle's and the pilot's real defaults, and its log recipe shows the explanations."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from synthetic import write_log

ROOT = Path(__file__).resolve().parents[1]
TESTED = re.compile(r"<!-- tested -->\s*```python\n(.*?)```", re.S)
PRINTS = re.compile(r"It prints[^\n]*\n\s*```text\n(.*?)```", re.S)


def test_python_example_prints_what_the_page_says():
    text = (ROOT / "docs" / "python.md").read_text()
    blocks, printed = TESTED.findall(text), PRINTS.findall(text)
    assert len(blocks) == 1 and len(printed) == 1
    done = subprocess.run([sys.executable, "-c", blocks[0]], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout == printed[0]


def test_python_page_explains_every_field_of_the_state_column():
    from protocol.state import BELIEF_FIELDS, key_width

    text = (ROOT / "docs" / "python.md").read_text()
    row = re.search(r'row = "([-\d ]+)"', text).group(1).split()
    assert len(row) == key_width("belief") == 3 + 2 + len(BELIEF_FIELDS)
    assert "`12 8 27 0 -1 12 86 78 20 137 33`" in text and " ".join(row) == "12 8 27 0 -1 12 86 78 20 137 33"


def test_ground_station_recipes_match_the_defaults():
    from xdrone.commands.fly import DEFAULT_CONNECT
    from xdrone.commands.vehicle import DEFAULT_LINKS

    text = (ROOT / "docs" / "ground-stations.md").read_text()
    assert "udpout:127.0.0.1:14550" in DEFAULT_LINKS  # QGroundControl listens on 14550
    pilot_port = DEFAULT_CONNECT.rsplit(":", 1)[1]
    assert DEFAULT_CONNECT.startswith("udpout:") and f"udpin:127.0.0.1:{pilot_port}" in DEFAULT_LINKS
    for link in DEFAULT_LINKS:
        assert f"`{link}`" in text
    assert "mavproxy.py --master=udpin:127.0.0.1:14550" in text
    assert f"--connect udpout:127.0.0.1:{pilot_port}" in text  # the station shares the pilot's listening link


def test_mavlogdump_recipe_shows_the_explanations(tmp_path):
    tlog = write_log(tmp_path / "session.tlog", 3, with_station=True)
    tool = Path(sys.executable).parent / "mavlogdump.py"
    done = subprocess.run([sys.executable, str(tool), "--types", "STATUSTEXT", str(tlog)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "text : #0 " in done.stdout and "text : #2 " in done.stdout
