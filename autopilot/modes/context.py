"""What a flight mode may read and do: the vehicle as the modes see it.

Modes import nothing of the vehicle: they are given a `ModeContext` (autopilot/modes/services.py
implements it) and talk to the vehicle only through these members, with explicit arguments.
"""

from __future__ import annotations

from typing import Protocol, Sequence

from autopilot.safety.fence import Fence
from autopilot.mission_items import Mission, MissionItem

Vec3 = tuple[float, float, float]


class Params(Protocol):
    """Read access to the parameter table."""

    def __getitem__(self, name: str) -> float:
        """The current value of a parameter."""


class ModeContext(Protocol):
    """The vehicle's services for the flight modes."""

    @property
    def params(self) -> Params:
        """The parameter table (read only)."""

    @property
    def mission(self) -> Mission:
        """The stored mission; AUTO moves its `current` pointer."""

    @property
    def fence(self) -> Fence:
        """The geofence (BRAKE finds its way back inside with it)."""

    @property
    def armed(self) -> bool:
        """Motors armed."""

    @property
    def landed(self) -> bool:
        """On the ground (not yet taken off, or touched down)."""

    @property
    def position(self) -> Sequence[float]:
        """Estimated position NED, m."""

    @property
    def velocity(self) -> Sequence[float]:
        """Estimated velocity NED, m/s."""

    def item_target(self, item: MissionItem, current: Vec3) -> Vec3:
        """Local NED target of a mission item (`current` fills what the item leaves open)."""

    def set_setpoint(self, north: float, east: float, down: float, climb_rate: float | None = None,
                     speed_xy: float | None = None) -> None:
        """Fly to a local NED point (climb_rate overrides the vertical loop, m/s down +)."""

    def set_idle(self) -> None:
        """Motors at idle if armed (off if disarmed), no attitude commands."""

    def stopping_point(self) -> Vec3:
        """Where the vehicle comes to rest if it brakes now."""

    def statustext(self, severity: int, text: str) -> None:
        """Tell the ground station (MAV_SEVERITY)."""

    def touchdown(self) -> None:
        """The landing detector fired: landed, disarm."""

    def mission_current_changed(self, seq: int) -> None:
        """AUTO's current item changed."""

    def mission_item_reached(self, seq: int) -> None:
        """AUTO reached an item."""

    def fence_returned(self, resume_mode: int | None, where: Vec3) -> None:
        """BRAKE is back inside the fence at `where`: resume `resume_mode` (LOITER if not resumable)."""

    def failsafe_hold_done(self) -> None:
        """BRAKE held for the GCS failsafe's FS_GCS_HOLD: land."""

    def takeoff_refusal(self, what: str = "Takeoff") -> str | None:
        """Why a takeoff must not start now (the wind above TKOFF_WIND_MAX), or None."""
