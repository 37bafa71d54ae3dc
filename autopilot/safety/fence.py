"""The geofence: a box in the local frame (by default the task square) plus a maximum altitude.

Two different questions, answered with different tolerances:
- is a TARGET allowed? Inside the box widened by TARGET_TOLERANCE_M (so a move along an edge,
  computed from an estimate a millimetre outside it, is not refused) and not above the ceiling;
- is the vehicle in BREACH? Outside by more than FENCE_MARGIN. The margin matters because home
  is the square's south-west corner: a vehicle sitting at home is on two edges at once and
  estimate noise alone would otherwise put it "outside".
"""

from __future__ import annotations

from dataclasses import dataclass

TYPE_ALT_MAX = 1
TYPE_BOX = 4
# FENCE_ACTION, ArduCopter's numbers for what a breach makes the vehicle do (its 3 and 5, SmartRTL,
# are not offered: there is no SmartRTL here)
ACTION_REPORT_ONLY = 0
ACTION_RTL = 1
ACTION_LAND = 2
ACTION_BRAKE = 4
"""Brake, then (ours) fly back inside and resume; ArduCopter stays in BRAKE."""
TARGET_TOLERANCE_M = 0.25
"""How far outside the box a target may lie: estimate noise at an edge (centimetres) passes, while a
1 m move off the square (half a cell, 0.5 m, outside) is still refused. A quarter cell, the same
excursion a mission report tolerates; well within FENCE_MARGIN, so an accepted target never breaches."""


@dataclass
class FenceConfig:
    """The fence as the FENCE_* parameters describe it (metres, local NED, altitude up)."""

    enabled: bool = True
    type_mask: int = TYPE_ALT_MAX | TYPE_BOX
    n_min: float = 0.0
    n_max: float = 40.0
    e_min: float = 0.0
    e_max: float = 40.0
    alt_max: float = 30.0
    margin: float = 1.0
    action: int = ACTION_BRAKE

    @classmethod
    def from_params(cls, params) -> "FenceConfig":
        """Read the FENCE_* parameters."""
        p = params.get
        return cls(bool(p("FENCE_ENABLE")), int(p("FENCE_TYPE")), p("FENCE_N_MIN"), p("FENCE_N_MAX"),
                   p("FENCE_E_MIN"), p("FENCE_E_MAX"), p("FENCE_ALT_MAX"), p("FENCE_MARGIN"),
                   int(p("FENCE_ACTION")))


class Fence:
    """Checks targets and positions against the fence."""

    def __init__(self, config: FenceConfig | None = None) -> None:
        self.config = config or FenceConfig()

    def check_target(self, north: float, east: float, down: float) -> str | None:
        """None if the target is allowed, else the refusal reason (starts with 'Fence: ')."""
        c = self.config
        if not c.enabled:
            return None
        if c.type_mask & TYPE_BOX:
            t = min(TARGET_TOLERANCE_M, c.margin)
            if not (c.n_min - t <= north <= c.n_max + t and c.e_min - t <= east <= c.e_max + t):
                return (f"Fence: target N {north:.1f} E {east:.1f} is outside the box "
                        f"N {c.n_min:g}..{c.n_max:g} E {c.e_min:g}..{c.e_max:g} m")
        if c.type_mask & TYPE_ALT_MAX and -down > c.alt_max:
            return f"Fence: target altitude {-down:.1f} m is above FENCE_ALT_MAX {c.alt_max:g} m"
        return None

    def breach(self, north: float, east: float, down: float) -> str | None:
        """None when inside (with the margin), else which edge is breached and by how much."""
        c = self.config
        if not c.enabled:
            return None
        m = c.margin
        if c.type_mask & TYPE_BOX and not (c.n_min - m <= north <= c.n_max + m and c.e_min - m <= east <= c.e_max + m):
            # outside the box with its margin (checked first: this runs at 10 Hz and is almost always inside)
            for excess, edge in ((c.n_min - north, "south"), (north - c.n_max, "north"),
                                 (c.e_min - east, "west"), (east - c.e_max, "east")):
                if excess > m:
                    return f"{edge} edge by {excess:.1f} m"
        if c.type_mask & TYPE_ALT_MAX and -down - c.alt_max > m:
            return f"ceiling by {-down - c.alt_max:.1f} m"
        return None

    def inside_point(self, north: float, east: float, down: float, inset: float = 0.5) -> tuple[float, float, float]:
        """The nearest point at least `inset` metres inside the fence (where a breach returns to)."""
        c = self.config
        if c.type_mask & TYPE_BOX:
            north = min(max(north, c.n_min + inset), c.n_max - inset)
            east = min(max(east, c.e_min + inset), c.e_max - inset)
        if c.type_mask & TYPE_ALT_MAX:
            down = max(down, -(c.alt_max - inset))
        return north, east, down
