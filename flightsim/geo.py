"""Latitude/longitude/altitude <-> local NED metres around a home point (flat earth, WGS84 radii).

The search square is 40 m wide, so a tangent-plane approximation is exact to well under a
millimetre there; it keeps the per-tick cost to a few float operations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_A = 6378137.0  # WGS84 semi-major axis, m
_E2 = 6.69437999014e-3  # WGS84 first eccentricity squared


@dataclass(frozen=True)
class GeoOrigin:
    """A home point and the metres-per-radian scale factors of its tangent plane."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        if not (-90.0 < self.lat_deg < 90.0 and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"home ({self.lat_deg}, {self.lon_deg}) is not a valid latitude/longitude")
        s = math.sin(math.radians(self.lat_deg))
        # cached because to_ned/to_lla run every telemetry tick
        object.__setattr__(self, "m_per_rad_lat", _A * (1 - _E2) / (1 - _E2 * s * s) ** 1.5)
        object.__setattr__(
            self, "m_per_rad_lon", _A / math.sqrt(1 - _E2 * s * s) * math.cos(math.radians(self.lat_deg))
        )

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """Local (north, east, down) metres of a geodetic point (alt above MSL)."""
        n = math.radians(lat_deg - self.lat_deg) * self.m_per_rad_lat
        e = math.radians(lon_deg - self.lon_deg) * self.m_per_rad_lon
        return n, e, self.alt_m - alt_m

    def to_lla(self, north: float, east: float, down: float) -> tuple[float, float, float]:
        """Geodetic (lat deg, lon deg, alt m MSL) of a local NED point."""
        lat = self.lat_deg + math.degrees(north / self.m_per_rad_lat)
        lon = self.lon_deg + math.degrees(east / self.m_per_rad_lon)
        return lat, lon, self.alt_m - down
