"""Flight modes with ArduCopter's custom_mode numbers, one module each."""

from __future__ import annotations

from autopilot.modes.auto import Auto
from autopilot.modes.base import Mode
from autopilot.modes.brake import Brake
from autopilot.modes.guided import Guided
from autopilot.modes.land import Land
from autopilot.modes.loiter import Loiter
from autopilot.modes.rtl import Rtl
from autopilot.modes.stabilize import Stabilize

STABILIZE, AUTO, GUIDED, LOITER, RTL, LAND, BRAKE = 0, 3, 4, 5, 6, 9, 17

MODE_CLASSES: dict[int, type[Mode]] = {
    cls.number: cls for cls in (Stabilize, Auto, Guided, Loiter, Rtl, Land, Brake)
}
MODE_NAMES: dict[int, str] = {n: cls.name for n, cls in MODE_CLASSES.items()}
MODE_NUMBERS: dict[str, int] = {name: n for n, name in MODE_NAMES.items()}

__all__ = ["Mode", "MODE_CLASSES", "MODE_NAMES", "MODE_NUMBERS",
           "STABILIZE", "AUTO", "GUIDED", "LOITER", "RTL", "LAND", "BRAKE"]
