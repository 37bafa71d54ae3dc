"""Questions put to the ground station: "why not MOVE at STEP?", typed in its console or sent over MAVLink.

Both forms are answered from the same record (the newest explanation of each step number in this
session) by the explanation's own counterfactual (`Explanation.why_not`, as `xdrone why` answers
from a log).

Over MAVLink any ground station asks with a COMMAND_LONG addressed to the station's component
(target_component = the station's, 190 by default; target_system = the station's or 0):

    command = ASK_WHY_COMMAND (MAV_CMD_USER_2, 31011)
    param1  = the step number (as the explanations count it; -1 = the latest decision)
    param2  = the move asked about, as an action index: 0 left (west), 1 right (east),
              2 forward (north), 3 backward (south)  (protocol.actions.ACTIONS)

The station answers with the text as STATUSTEXT (INFO; MAVLink 2 chunks when long), then a
COMMAND_ACK with MAV_RESULT_ACCEPTED; for an unknown step, an unknown move or the move that was
made, a STATUSTEXT (WARNING) giving the reason and a COMMAND_ACK with MAV_RESULT_DENIED.
"""

from __future__ import annotations

import math
from typing import Any

from introspection.explainer import Explanation
from protocol.actions import ACTIONS, action_index
from protocol.mavlink import mavlink
from protocol.statustext import TextIds, statustext_messages

ASK_WHY_COMMAND = mavlink.MAV_CMD_USER_2
"""The COMMAND_LONG a ground station sends to ask the station why a move was not made."""
LATEST = -1
"""param1 meaning "the latest decision"."""
USAGE = "ask: why [STEP] ACTION   e.g. why 12 right"
MOVES_HELP = ", ".join(f"{i} {name}" for i, name in enumerate(ACTIONS))


class Questions:
    """The newest explanation of each step, and the answers to "why not MOVE at STEP?" about them."""

    def __init__(self, limit: int = 100_000) -> None:
        self._by_step: dict[int, Explanation] = {}
        self._limit = limit
        self.last: Explanation | None = None
        self.asked = 0
        """Questions that arrived over MAVLink."""

    def add(self, explanation: Explanation) -> None:
        """Remember a decision's explanation under its step number (a later episode's replaces it)."""
        step = explanation.decision.step
        self._by_step.pop(step, None)  # re-inserted last: the oldest step is the one dropped at the limit
        self._by_step[step] = explanation
        self.last = explanation
        if len(self._by_step) > self._limit:
            self._by_step.pop(next(iter(self._by_step)))

    def ask(self, step: int | None, instead: int) -> tuple[bool, str]:
        """(answered, text) for "why not ACTIONS[instead] at `step`?" (None or LATEST: the latest decision)."""
        if self.last is None:
            return False, "no decision yet"
        if step is None or step == LATEST:
            step = self.last.decision.step
        explanation = self._by_step.get(step)
        if explanation is None:
            return False, f"no decision at step {step} in this session"
        if explanation.decision.action == instead:
            return False, f"at step {step} I did move {ACTIONS[instead]}"
        return True, f"Step {step}, why not {ACTIONS[instead]}? {explanation.why_not(instead)[1]}."

    def answer_typed(self, question: str) -> str:
        """The answer to a typed question "why [not] [STEP] ACTION" (STEP defaults to the latest decision)."""
        words = question.strip().lower().replace("?", " ").split()
        if words and words[0] == "why":
            words = words[1:]
        if words[:1] == ["not"]:
            words = words[1:]
        if not words or len(words) > 2:
            return USAGE
        if self.last is None:
            return "no decision yet"
        try:
            step = int(words[0]) if len(words) == 2 else None
            instead = action_index(words[-1])
        except ValueError as exc:
            return str(exc) if "action" in str(exc) else USAGE
        return self.ask(step, instead)[1]

    @staticmethod
    def addressed(msg: Any, sysid: int, compid: int) -> bool:
        """True for an ASK_WHY_COMMAND COMMAND_LONG addressed to this station's component."""
        return (msg.get_type() == "COMMAND_LONG" and msg.command == ASK_WHY_COMMAND
                and msg.target_component == compid and msg.target_system in (0, sysid))

    def command_reply(self, msg: Any, text_ids: TextIds) -> list[Any]:
        """The STATUSTEXT answer and the COMMAND_ACK for an ASK_WHY_COMMAND (DENIED with a reason when unanswerable)."""
        self.asked += 1
        ok, text = self._command_answer(msg.param1, msg.param2)
        severity = mavlink.MAV_SEVERITY_INFO if ok else mavlink.MAV_SEVERITY_WARNING
        out = statustext_messages(text if ok else f"why: {text}", text_ids, severity)
        result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
        out.append(mavlink.MAVLink_command_ack_message(ASK_WHY_COMMAND, result, 0, 0,
                                                       msg.get_srcSystem(), msg.get_srcComponent()))
        return out

    def _command_answer(self, param1: float, param2: float) -> tuple[bool, str]:
        if not _whole(param1) or param1 < LATEST:
            return False, f"param1 must be a step number (or {LATEST} for the latest), not {param1:g}"
        if not _whole(param2) or not 0 <= param2 < len(ACTIONS):
            return False, f"param2 must be a move index ({MOVES_HELP}), not {param2:g}"
        return self.ask(int(param1), int(param2))


def _whole(value: float) -> bool:
    return math.isfinite(value) and float(value).is_integer()
