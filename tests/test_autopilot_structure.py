"""The vehicle's split by job holds: the simulation stays behind hal.Aircraft, the modes behind ModeContext."""

from __future__ import annotations

import ast
from pathlib import Path

from autopilot.safety.fence import Fence
from autopilot.mission_items import Mission
from autopilot.modes.brake import FAILSAFE, Brake
from autopilot.modes.land import Land

AUTOPILOT = Path(__file__).resolve().parents[1] / "autopilot"


def _imported(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_only_the_sitl_package_uses_flightsim() -> None:
    """The autopilot reaches the simulated aircraft only through autopilot.hal.Aircraft."""
    users = sorted(str(p.relative_to(AUTOPILOT)) for p in AUTOPILOT.rglob("*.py")
                   if any(m.split(".")[0] == "flightsim" for m in _imported(p)))
    assert users and all(u.startswith("sitl/") for u in users), users


def test_the_modes_know_the_vehicle_only_as_a_mode_context() -> None:
    """No flight mode imports the vehicle or its parts: they are handed a ModeContext.

    modes/services.py (the vehicle's side of the ModeContext) and modes/switch.py (where modes change) are
    the vehicle's half of the mode interface, so they are the parts here, not modes."""
    vehicle_side = {"services.py", "switch.py"}
    parts = {"autopilot.vehicle", "autopilot.safety.reactions", "autopilot.safety.arming", "autopilot.modes.switch",
             "autopilot.modes.services", "autopilot.flight_loop", "autopilot.sitl"}
    modes = [p for p in (AUTOPILOT / "modes").glob("*.py") if p.name not in vehicle_side]
    assert vehicle_side <= {p.name for p in (AUTOPILOT / "modes").glob("*.py")} and len(modes) >= 8
    for path in modes:
        assert not _imported(path) & parts, path.name


class FakeContext:
    """Just enough of a vehicle for a mode: a vehicle sinking onto the ground."""

    def __init__(self) -> None:
        self.params = {"LAND_SPEED": 50.0, "LAND_ALT_LOW": 1000.0, "WPNAV_SPEED_DN": 150.0, "FS_GCS_HOLD": 1.0}
        self.mission = Mission()
        self.fence = Fence()
        self.armed, self.landed = True, False
        self.position, self.velocity = [3.0, 4.0, -0.2], [0.0, 0.0, 0.0]
        self.calls: list[tuple] = []

    def stopping_point(self) -> tuple[float, float, float]:
        return 3.0, 4.0, -0.2

    def set_setpoint(self, *args, **kwargs) -> None:
        self.calls.append(("setpoint", args, kwargs))

    def set_idle(self) -> None:
        self.calls.append(("idle",))

    def touchdown(self) -> None:
        self.calls.append(("touchdown",))
        self.armed, self.landed = False, True

    def failsafe_hold_done(self) -> None:
        self.calls.append(("hold done",))


def test_land_descends_and_reports_touchdown_through_its_context() -> None:
    """LAND descends at LAND_SPEED over the stopping point and calls touchdown once still on the ground."""
    ctx = FakeContext()
    mode = Land(ctx)
    assert mode.enter() is None and mode.landing
    for _ in range(60):
        mode.update(1.0 / 60.0)
    assert ctx.calls[0] == ("setpoint", (3.0, 4.0, -0.2), {"climb_rate": 0.5})
    assert ctx.calls.count(("touchdown",)) == 1 and not mode.landing


def test_brake_takes_its_origin_as_an_argument() -> None:
    """The GCS failsafe's BRAKE holds FS_GCS_HOLD seconds, then says so (no hand-off through the vehicle)."""
    ctx = FakeContext()
    mode = Brake(ctx, origin=FAILSAFE)
    assert mode.enter() is None and mode.origin == FAILSAFE and mode.resume_mode is None
    for _ in range(61):
        mode.update(1.0 / 60.0)
    assert ("hold done",) in ctx.calls
