"""When the vehicle takes the flight from the pilot: it left GUIDED (a failsafe, or another's mode change).

ArduCopter-style vehicles announce their own mode changes with the reason, "Mode RTL (battery
failsafe)", besides the failsafe's own text ("Battery 1 is low 14.58V used 2640 mAh"); a mode
change commanded by a ground station comes without one ("Mode LOITER"). The pilot's search can
only go on in GUIDED, so it ends there and says why (learner/flight/ending.py).
"""

from __future__ import annotations

import time

from mavclient.errors import ModeTakenOver

COPTER_MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17}
MODE_NAMES = {number: name for name, number in COPTER_MODES.items()}
TEXTS_WAIT_S = 0.5
"""Wall-clock seconds to wait for the vehicle's reason once the heartbeat shows another mode (the text may trail it)."""
RECENT_S = 30.0
"""Simulated seconds of the vehicle's texts handed on with the change (the failsafe's text comes just before it)."""


def mode_name(mode: int) -> str:
    """ArduCopter's name of a custom mode number ("mode 13" for one this client does not know)."""
    return MODE_NAMES.get(mode, f"mode {mode}")


def takeover(link) -> ModeTakenOver | None:
    """The vehicle's leaving GUIDED as an error to raise, or None while it flies in GUIDED (or never said its mode).

    A fence recovery's BRAKE is not a takeover: the vehicle hands back to GUIDED by itself once inside.
    """
    s = link.state
    if s.mode in (-1, COPTER_MODES["GUIDED"]):
        return None
    said = f"Mode {mode_name(s.mode)}"
    deadline = time.monotonic() + TEXTS_WAIT_S
    while not any(text.startswith(said) for _, _, text in s.texts[-5:]) and time.monotonic() < deadline:
        link.pump(0.05)
    recent = [text for when, _, text in s.texts if when >= s.time_s - RECENT_S]
    modes = [text for text in recent if text.startswith("Mode ")]
    if s.mode == COPTER_MODES["BRAKE"] and modes and "fence" in modes[-1].lower():
        return None
    return ModeTakenOver(s.mode, mode_name(s.mode), recent)
