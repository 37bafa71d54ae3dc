"""Mission items: storage, validation, conversion to local targets, and the AUTO sequencer's bookkeeping.

Item 0 is home, as in ArduPilot: it is stored when uploaded (MAVProxy's `wp load` sends it
from the file) but never flown; AUTO starts at item 1, and a download returns the current
home in its place. Coordinates are stored as floats: degrees for the global frames (the
MAVLink endpoint converts MISSION_ITEM_INT's degE7), metres NED for MAV_FRAME_LOCAL_NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

# MAV_CMD
NAV_WAYPOINT = 16
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
DO_CHANGE_SPEED = 178
NAV_COMMANDS = (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF)
SUPPORTED_COMMANDS = NAV_COMMANDS + (DO_CHANGE_SPEED,)

# MAV_FRAME
FRAME_GLOBAL = 0
FRAME_LOCAL_NED = 1
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_GLOBAL_TERRAIN_ALT = 10
FRAME_GLOBAL_TERRAIN_ALT_INT = 11
GLOBAL_FRAMES = (FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT,
                 FRAME_GLOBAL_TERRAIN_ALT, FRAME_GLOBAL_TERRAIN_ALT_INT)
MSL_FRAMES = (FRAME_GLOBAL, FRAME_GLOBAL_INT)
SUPPORTED_FRAMES = GLOBAL_FRAMES + (FRAME_LOCAL_NED, FRAME_MISSION)


@dataclass
class MissionItem:
    """One mission item, as MISSION_ITEM(_INT) carries it (x/y in degrees for global frames)."""

    seq: int
    command: int
    frame: int = FRAME_GLOBAL_RELATIVE_ALT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1

    @property
    def is_nav(self) -> bool:
        """True for commands that move the vehicle."""
        return self.command in NAV_COMMANDS


def validate_items(items: list[MissionItem]) -> str | None:
    """None if the list can be stored, else the reason (seq numbers must run 0..n-1)."""
    for i, it in enumerate(items):
        if it.seq != i:
            return f"Mission: item {i} has seq {it.seq}, expected {i}"
        # param4 (yaw) may be NaN: MAVLink's "keep the current heading"
        if not all(math.isfinite(v) for v in (it.param1, it.param2, it.param3, it.x, it.y, it.z)):
            return f"Mission: item {i} has a non-finite field"
        if i == 0:
            continue  # home: whatever it says, it is replaced by the real home
        if it.command not in SUPPORTED_COMMANDS:
            return f"Mission: item {i} command {it.command} is not supported"
        if it.frame not in SUPPORTED_FRAMES:
            return f"Mission: item {i} frame {it.frame} is not supported"
        if it.frame in GLOBAL_FRAMES and not (-90.0 <= it.x <= 90.0 and -180.0 <= it.y <= 180.0):
            return f"Mission: item {i} lat/lon ({it.x}, {it.y}) out of range"
    return None


class Mission:
    """The stored mission and the AUTO pointer (current item)."""

    def __init__(self) -> None:
        self.items: list[MissionItem] = []
        self.current = 0

    @property
    def count(self) -> int:
        """Number of items including item 0 (home)."""
        return len(self.items)

    def set(self, items: list[MissionItem]) -> None:
        """Replace the mission (validated by the caller)."""
        self.items = [replace(it) for it in items]
        self.current = 1 if len(self.items) > 1 else 0

    def clear(self) -> None:
        """Remove every item."""
        self.items = []
        self.current = 0

    def item(self, seq: int) -> MissionItem | None:
        """The item at seq, None past the end."""
        return self.items[seq] if 0 <= seq < len(self.items) else None

    def has_nav_items(self) -> bool:
        """True when there is something for AUTO to fly."""
        return any(it.is_nav for it in self.items[1:])

    def first_nav(self, start: int = 1) -> MissionItem | None:
        """The first navigation item at or after `start`."""
        for it in self.items[max(start, 1):]:
            if it.is_nav:
                return it
        return None


def item_target_ned(item: MissionItem, to_ned, home_alt_msl: float,
                    current: tuple[float, float, float]) -> tuple[float, float, float]:
    """Local NED target of a nav item; lat=lon=0 means the current position, z=0 the current altitude.

    `to_ned(lat, lon, alt_msl)` converts a geodetic point to the local frame.
    """
    if item.frame == FRAME_LOCAL_NED:
        return item.x, item.y, item.z
    if item.frame == FRAME_MISSION:
        return current
    if item.x == 0.0 and item.y == 0.0:
        n, e = current[0], current[1]
    else:
        n, e, _ = to_ned(item.x, item.y, home_alt_msl)
    if item.z == 0.0 and item.command != NAV_TAKEOFF:
        d = current[2]
    elif item.frame in MSL_FRAMES:
        d = home_alt_msl - item.z
    else:
        d = -item.z
    return n, e, d
