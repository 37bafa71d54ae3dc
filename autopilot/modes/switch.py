"""The one place flight modes change (ArduCopter's Copter::set_mode).

Every change, asked by a ground station or decided by the vehicle (failsafe, fence, mission
edits), goes through `ModeSwitch.change`: build the new mode, let it refuse, exit the old one,
announce "Mode X". A ground station's request (`request`) first checks what a command may ask.
"""

from __future__ import annotations

from typing import Callable

from autopilot.events import StatusTexts
from autopilot.mav_enums import ACCEPTED, SEV_INFO, SEV_WARNING, CommandResult, Result, as_int
from autopilot.modes import MODE_CLASSES, Mode
from autopilot.modes.context import ModeContext
from autopilot.state import FlightState


class ModeSwitch:
    """Holds the current mode and changes it."""

    def __init__(self, state: FlightState, texts: StatusTexts, has_position: Callable[[], bool]) -> None:
        self.state = state
        self.texts = texts
        self.has_position = has_position
        self.context: ModeContext | None = None
        self.current: Mode

    def start(self, context: ModeContext, number: int) -> None:
        """Boot into mode `number`; every later mode gets the same context."""
        self.context = context
        self.current = self.build(number)
        self.current.enter()

    def build(self, number: int) -> Mode:
        """A new, not yet entered, mode `number` with its default arguments."""
        assert self.context is not None, "ModeSwitch.start() first"
        return MODE_CLASSES[number](self.context)

    def change(self, new: Mode, why: str = "") -> str | None:
        """Enter `new` in place of the current mode and announce it; the refusal reason if it refuses."""
        reason = new.enter()
        if reason:
            return reason
        self.current.exit()
        self.current = new
        self.texts.send(SEV_INFO, f"Mode {new.name}" + (f" ({why})" if why else ""))
        return None

    def switch(self, new: Mode | int, why: str) -> bool:
        """The vehicle's own change (failsafe, fence, mission); a refusal is announced, False returned."""
        reason = self.change(self.build(new) if isinstance(new, int) else new, why)
        if reason:
            self.texts.send(SEV_WARNING, reason)
            return False
        return True

    def request(self, custom_mode: object) -> CommandResult:
        """A ground station's mode change (ArduCopter numbering), checked as a command."""
        number = as_int(custom_mode)
        refuse = self.texts.refuse
        if number is None:
            return refuse(f"Mode change failed: {custom_mode!r} is not a mode number")
        if number not in MODE_CLASSES:
            return refuse(f"Mode change failed: mode {number} is not supported", Result.UNSUPPORTED)
        if number == self.current.number:
            return ACCEPTED
        cls = MODE_CLASSES[number]
        # like ArduCopter, any mode may be chosen while disarmed: arming runs the position checks
        if cls.requires_position and self.state.armed and not self.has_position():
            return refuse(f"Mode change failed: {cls.name} requires position", Result.FAILED)
        reason = self.change(self.build(number))
        if reason:
            return refuse(reason, Result.FAILED)
        return ACCEPTED
