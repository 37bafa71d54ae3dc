"""The flown path for Google Earth (KML through simplekml, as PX4 Flight Review exports it)."""

from __future__ import annotations

import bisect
from pathlib import Path

import simplekml

from xdrone.review.data import Review

MAX_POINTS = 5000
"""Points kept of the path (evenly thinned beyond this): Google Earth slows down on a long track."""


def write_kml(r: Review, out: Path) -> Path:
    """The vehicle's GPS track as one line (absolute altitude), with the finds and the failsafes as placemarks."""
    if not r.track:
        raise ValueError("the log has no GPS position (GLOBAL_POSITION_INT) to draw")
    kml = simplekml.Kml(name=f"Flight review: {r.path.name}")
    every = max(1, len(r.track) // MAX_POINTS)
    points = r.track[::every]
    line = kml.newlinestring(name="flown path", coords=[(lon, lat, alt) for _, lat, lon, alt in points])
    line.altitudemode = simplekml.AltitudeMode.absolute
    line.extrude = 0
    line.style.linestyle.width = 3
    line.style.linestyle.color = simplekml.Color.red
    times = [p[0] for p in r.track]
    for ev in r.events:
        if ev.kind not in ("find", "failsafe", "end"):
            continue
        _, lat, lon, alt = r.track[min(bisect.bisect_left(times, ev.t), len(r.track) - 1)]
        kml.newpoint(name=ev.text[:60], coords=[(lon, lat, alt)]).altitudemode = simplekml.AltitudeMode.absolute
    out.parent.mkdir(parents=True, exist_ok=True)
    kml.save(str(out))
    return out
