"""The Vehicle's mission as the mission protocol's MissionStore."""

from __future__ import annotations

from autopilot.mavlink.dialect import mavlink as M
from autopilot.mavlink.mission_protocol import GLOBAL_FRAMES
from autopilot.mission_items import MissionItem

# the vehicle numbers its modes as ArduCopter's custom_mode does, and the dialect names those
GUIDED = M.COPTER_MODE_GUIDED
RELATIVE_ALT_FRAMES = frozenset(GLOBAL_FRAMES - {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT})


class VehicleMissionStore:
    """Stores, lists, clears the Vehicle's mission; refusal reasons are already sent by the Vehicle."""

    def __init__(self, vehicle) -> None:
        self.v = vehicle

    def items(self) -> list[MissionItem]:
        """The mission for download, item 0 = the current home."""
        return list(self.v.mission_items())

    def replace(self, items: list[MissionItem]) -> tuple[int, str | None]:
        """Store an uploaded mission; MAV_MISSION_RESULT and no text (the Vehicle said why)."""
        res = self.v.set_mission(list(items))
        return (M.MAV_MISSION_ACCEPTED if res.ok else M.MAV_MISSION_INVALID), None

    def clear(self) -> None:
        """Delete the mission."""
        self.v.clear_mission()

    def set_current(self, seq: int) -> str | None:
        """MISSION_SET_CURRENT (the Vehicle reports a refusal itself)."""
        self.v.set_mission_current(seq)
        return None

    def guided(self, item: MissionItem) -> int:
        """MISSION_ITEM with current=2 (MAVProxy's `guided` command): fly there in GUIDED."""
        if self.v.mode != GUIDED or item.frame not in GLOBAL_FRAMES:
            return M.MAV_MISSION_ERROR
        res = self.v.set_position_target_global(item.x, item.y, item.z, None,
                                                relative_alt=item.frame in RELATIVE_ALT_FRAMES)
        return M.MAV_MISSION_ACCEPTED if res.ok else M.MAV_MISSION_ERROR
