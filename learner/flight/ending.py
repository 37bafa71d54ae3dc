"""Why a search ended, in the words the pilot prints, logs (`ended_by`) and sends to the station.

A search ends at its goal (episodes, a step limit, finds), at the mission's step budget, or when the
vehicle takes the flight from the pilot: a failsafe switches it to RTL or LAND, or a ground station
switches it to another mode. The vehicle's own change is announced as "Mode RTL (battery failsafe)";
an operator's comes without a reason.
"""

from __future__ import annotations

import re

from mavclient.errors import ModeTakenOver

EPISODES, STEP_LIMIT, FINDS, STEP_BUDGET = "episodes", "step limit", "finds", "step budget"
FAILSAFES = {"battery failsafe": "battery failsafe", "gcs failsafe": "GCS failsafe", "ekf failsafe": "EKF failsafe",
             "fence breach": "fence breach"}
"""The reason in the vehicle's "Mode X (reason)" text -> ended_by."""
FAILSAFE_TEXTS = (("Battery 1 is", "battery failsafe"), ("GCS Failsafe", "GCS failsafe"),
                  ("EKF Failsafe", "EKF failsafe"), ("EKF variance", "EKF failsafe"), ("Fence breached", "fence breach"))
"""A failsafe's own text, for a vehicle whose mode-change text was lost or never sent."""
MODE_TEXT = re.compile(r"^Mode (\w+)(?: \((.+)\))?$")
WHAT_MODE_DOES = {"RTL": "is bringing the vehicle home", "LAND": "is landing the vehicle",
                  "BRAKE": "has stopped the vehicle", "LOITER": "holds the vehicle where it is"}


def takeover_cause(exc: ModeTakenOver) -> str:
    """ended_by of a takeover: "battery failsafe", "GCS failsafe", ... or "mode change to X by the operator"."""
    for text in reversed(exc.texts):
        m = MODE_TEXT.match(text)
        if m and m.group(1) == exc.mode_name:
            why = m.group(2)
            if why is None:
                return f"mode change to {exc.mode_name} by the operator"
            return FAILSAFES.get(why.lower(), f"mode change to {exc.mode_name} ({why})")
    for text in reversed(exc.texts):
        for start, cause in FAILSAFE_TEXTS:
            if text.startswith(start):
                return cause
    return f"mode change to {exc.mode_name} by the operator"


def takeover_sentence(cause: str, mode_name: str) -> str:
    """What the vehicle now does and why: "the battery failsafe is bringing the vehicle home"."""
    if cause.endswith("by the operator"):
        return f"the operator switched the vehicle to {mode_name}"
    if cause.startswith("mode change"):
        return f"the vehicle switched to {mode_name} on its own ({cause.split('(', 1)[-1].rstrip(')')})"
    return f"the {cause} {WHAT_MODE_DOES.get(mode_name, f'switched the vehicle to {mode_name}')}"


def end_line(step: int, sentence: str) -> str:
    """The one line that says where and why the search ended."""
    return f"search ended at step {step}: {sentence}"


def budget_sentence(budget: int) -> str:
    """The step budget's end."""
    return f"the step budget of {budget} step{'s' if budget != 1 else ''} is spent"
