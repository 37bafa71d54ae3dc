"""The parameter table: ArduPilot-like names, types, limits, validation and the `param save` file format.

Names are at most 16 characters (the MAVLink `param_id` field). Where ArduPilot has a parameter
for the same job its name and units are kept (FENCE_ALT_MAX in m, WPNAV_SPEED in cm/s, RTL_ALT in
cm, ...), so a MAVProxy user finds what they expect. Values take effect live: subscribers
(`ParamTable.subscribe`) are called after every successful set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

# MAV_PARAM_TYPE values (kept numeric so this module needs no pymavlink)
PARAM_TYPE_INT32 = 6
PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its default, limits, type, allowed values and a description."""

    name: str
    default: float
    min: float
    max: float
    description: str
    units: str = ""
    is_int: bool = False
    values: tuple[float, ...] = ()
    """Allowed discrete values (empty = any value in [min, max])."""

    @property
    def mav_type(self) -> int:
        """MAV_PARAM_TYPE used in PARAM_VALUE."""
        return PARAM_TYPE_INT32 if self.is_int else PARAM_TYPE_REAL32


def _p(name: str, default: float, lo: float, hi: float, desc: str, units: str = "",
       is_int: bool = False, values: tuple[float, ...] = ()) -> ParamSpec:
    return ParamSpec(name, float(default), float(lo), float(hi), desc, units, is_int, values)


def default_specs(square_size: float = 40.0) -> list[ParamSpec]:
    """The vehicle's parameters in table order; the fence box defaults to the task square."""
    return [
        # --- arming
        _p("ARMING_CHECK", 1, 0, 1, "Pre-arm checks: 1 = all, 0 = none (arm is then always allowed)", is_int=True),
        _p("DISARM_DELAY", 10, 0, 127, "Seconds armed and idle on the ground before auto-disarm (0 = never)", "s",
           is_int=True),
        # --- geofence
        _p("FENCE_ENABLE", 1, 0, 1, "Geofence on (1) or off (0)", is_int=True),
        _p("FENCE_TYPE", 5, 0, 5, "Bitmask: 1 = max altitude, 4 = the box (stands in for ArduPilot's polygon)",
           is_int=True, values=(0, 1, 4, 5)),
        _p("FENCE_ACTION", 4, 0, 4, "On breach: 0 report only, 1 RTL, 2 land, 4 brake and return inside",
           is_int=True, values=(0, 1, 2, 4)),
        _p("FENCE_ALT_MAX", 30, 1, 1000, "Maximum altitude above home", "m"),
        _p("FENCE_MARGIN", 1.0, 0, 10, "Distance outside the fence tolerated before a breach (home is a corner)", "m"),
        _p("FENCE_N_MIN", 0, -1000, 1000, "Fence box south edge, north from home", "m"),
        _p("FENCE_N_MAX", square_size, -1000, 1000, "Fence box north edge, north from home", "m"),
        _p("FENCE_E_MIN", 0, -1000, 1000, "Fence box west edge, east from home", "m"),
        _p("FENCE_E_MAX", square_size, -1000, 1000, "Fence box east edge, east from home", "m"),
        # --- failsafe
        _p("FS_GCS_ENABLE", 7, 0, 7, "GCS heartbeat loss: 0 off, 1 RTL, 5 land, 7 brake (hold) then land",
           is_int=True, values=(0, 1, 5, 7)),
        _p("FS_GCS_TIMEOUT", 5, 2, 120, "Wall-clock seconds without a GCS heartbeat before the failsafe", "s"),
        _p("FS_GCS_HOLD", 3, 0, 120, "Action 7: seconds (simulation) to hold before landing", "s"),
        _p("FS_EKF_ACTION", 1, 0, 3, "EKF failsafe (no position estimate, or its variances over FS_EKF_THRESH, for "
           "1 s): 0 report only, 1 land, 3 land even from STABILIZE", is_int=True, values=(0, 1, 3)),
        _p("FS_EKF_THRESH", 0.8, 0, 1, "EKF failsafe variance threshold (EKF_STATUS_REPORT ratios; 0 = off)"),
        _p("GUID_ALT_MIN", 1.0, 0, 100, "GUIDED position targets lower than this above home are refused (a target in "
           "the ground would fly the drone into it)", "m"),
        _p("TKOFF_WIND_MAX", 10, 0, 30, "Takeoff is refused when the measured wind (10 s mean) is above this "
           "(0 = no limit); above it the F450's takeoff lean nears ANGLE_MAX (docs/faults/weather.md)", "m/s"),
        # --- navigation speeds
        _p("WPNAV_SPEED", 500, 20, 2000, "Maximum horizontal speed in GUIDED/AUTO", "cm/s"),
        _p("WPNAV_SPEED_UP", 250, 10, 1000, "Maximum climb rate", "cm/s"),
        _p("WPNAV_SPEED_DN", 150, 10, 500, "Maximum descent rate", "cm/s"),
        _p("WPNAV_ACCEL", 300, 50, 1000, "Maximum horizontal acceleration", "cm/s/s"),
        _p("WPNAV_RADIUS", 50, 5, 1000, "AUTO: a waypoint is reached within this distance", "cm"),
        _p("LAND_SPEED", 50, 30, 200, "Final descent rate in LAND", "cm/s"),
        _p("LAND_ALT_LOW", 300, 100, 10000, "Altitude below which LAND slows to LAND_SPEED", "cm"),
        _p("RTL_ALT", 1500, 200, 10000, "RTL: climb to at least this height above home before returning", "cm"),
        _p("RTL_SPEED", 0, 0, 2000, "RTL horizontal speed, 0 = WPNAV_SPEED", "cm/s"),
        _p("RTL_LOIT_TIME", 2000, 0, 60000, "RTL: time hovering above home before landing", "ms"),
        _p("ANGLE_MAX", 3000, 1000, 8000, "Maximum lean angle", "cdeg"),
        _p("MOT_THST_HOVER", 0.412, 0.2, 0.8, "Hover throttle (the F450 in JSBSim hovers at about 0.41)"),
        # --- controller gains
        _p("PSC_POSXY_P", 1.5, 0, 10, "Horizontal position P gain (m/s per m)"),
        _p("PSC_VELXY_P", 3.0, 0, 20, "Horizontal velocity P gain (m/s/s per m/s)"),
        _p("PSC_VELXY_I", 0.5, 0, 10, "Horizontal velocity I gain"),
        _p("PSC_POSZ_P", 1.5, 0, 10, "Vertical position P gain"),
        _p("PSC_VELZ_P", 4.0, 0, 20, "Vertical velocity P gain (m/s/s per m/s)"),
        _p("PSC_VELZ_I", 1.5, 0, 10, "Vertical velocity I gain"),
        _p("PSC_JERK_XY", 5.0, 0.5, 7.0, "Jerk limit of the path (the F450's 0.75 rad/s rate limit allows about 7)", "m/s/s/s"),
        _p("ATC_ANG_RLL_P", 6.0, 0, 20, "Roll angle P gain (rad/s per rad)"),
        _p("ATC_ANG_PIT_P", 6.0, 0, 20, "Pitch angle P gain (rad/s per rad)"),
        _p("ATC_ANG_YAW_P", 2.0, 0, 20, "Yaw angle P gain (rad/s per rad)"),
        # --- estimator
        _p("EK3_POSNE_M_NSE", 0.05, 0.001, 10, "Estimator: GPS horizontal position noise", "m"),
        _p("EK3_VELNE_M_NSE", 0.1, 0.001, 5, "Estimator: GPS velocity noise", "m/s"),
        _p("EK3_ALT_M_NSE", 0.1, 0.001, 10, "Estimator: barometer altitude noise", "m"),
        _p("EK3_ACC_P_NSE", 0.5, 0.001, 10, "Estimator: accelerometer process noise", "m/s/s"),
        # --- battery (ArduCopter's monitor and failsafe; the voltages suit the simulated 4S pack)
        _p("BATT_CAPACITY", 3300, 100, 50000, "Battery capacity", "mAh"),
        _p("BATT_LOW_VOLT", 14.6, 0, 60, "Low battery failsafe below this voltage for BATT_LOW_TIMER (0 = off)", "V"),
        _p("BATT_CRT_VOLT", 14.2, 0, 60, "Critical battery failsafe below this voltage for BATT_LOW_TIMER (0 = off)",
           "V"),
        _p("BATT_LOW_MAH", 0, 0, 50000, "Low battery failsafe when less than this is left (0 = off)", "mAh"),
        _p("BATT_CRT_MAH", 0, 0, 50000, "Critical battery failsafe when less than this is left (0 = off)", "mAh"),
        _p("BATT_LOW_TIMER", 10, 0, 120, "Seconds (simulated) below a voltage before its failsafe (0 = no voltage "
           "failsafes)", "s", is_int=True),
        _p("BATT_FS_LOW_ACT", 2, 0, 2, "Low battery action: 0 none (report only), 1 land, 2 RTL (ArduCopter's "
           "default is 0)", is_int=True),
        _p("BATT_FS_CRT_ACT", 1, 0, 2, "Critical battery action: 0 none, 1 land, 2 RTL (ArduCopter's default is 0)",
           is_int=True),
        # --- telemetry links (ArduPilot sets a radio's rate with SERIALn_BAUD)
        _p("SR_BUDGET_BPS", 250000, 0, 10000000, "Wall-clock bandwidth of each link, as a radio's baud rate limits "
           "it: telemetry is skipped when spent, texts wait (0 = unlimited)", "B/s", is_int=True),
        # --- simulation (ArduPilot SITL names)
        _p("SIM_GPS_NOISE", 0.02, 0, 10, "GPS position noise (1 sigma)", "m"),
        _p("SIM_GPS_VNOISE", 0.02, 0, 5, "GPS velocity noise (1 sigma)", "m/s"),
        _p("SIM_GPS_HZ", 5, 1, 50, "GPS update rate", "Hz", is_int=True),
        _p("SIM_GPS_NUMSATS", 12, 0, 30, "GPS satellites in view (fewer than 6 gives no 3D fix)", is_int=True),
        _p("SIM_BARO_RND", 0.05, 0, 5, "Barometer altitude noise (1 sigma)", "m"),
        _p("SIM_ACC_RND", 0.05, 0, 5, "Accelerometer noise (1 sigma)", "m/s/s"),
        _p("SIM_GYR_RND", 0.002, 0, 1, "Gyro noise (1 sigma)", "rad/s"),
        _p("SIM_RNG_NOISE", 0.0, 0, 10, "Mailbox range sensor noise (1 sigma)", "m"),
        _p("SIM_WIND_SPD", 0, 0, 40, "Steady wind speed", "m/s"),
        _p("SIM_WIND_DIR", 0, 0, 360, "Direction the steady wind blows FROM", "deg"),
        _p("SIM_WIND_TURB", 0, 0, 10, "Gust amplitude (1 sigma)", "m/s"),
        _p("SIM_GPS_DISABLE", 0, 0, 1, "1 = the GPS delivers no fix (a dropout; settable in flight)", is_int=True),
        _p("SIM_BATT_VOLTAGE", 16.8, 0, 60, "Simulated pack's resting voltage: setting it re-initialises the charge "
           "(constant voltage when SIM_BATT_CAP_AH is 0)", "V"),
        _p("SIM_BATT_CAP_AH", 3.3, 0, 50, "Simulated pack's capacity (0 = unlimited, constant voltage); setting it "
           "re-initialises the charge", "Ah"),
        _p("SIM_BATT_RES_OHM", 0.03, 0, 1, "Simulated pack's internal resistance (voltage sag under load)", "Ohm"),
    ]


class ParamTable:
    """Ordered parameters with validated get/set, live subscribers and file loading."""

    def __init__(self, specs: Iterable[ParamSpec] | None = None) -> None:
        self._specs: dict[str, ParamSpec] = {}
        for spec in specs if specs is not None else default_specs():
            if len(spec.name) > 16:
                raise ValueError(f"parameter name {spec.name!r} is longer than 16 characters")
            self._specs[spec.name] = spec
        self._names = list(self._specs)
        self._index = {n: i for i, n in enumerate(self._names)}
        self._values: dict[str, float] = {n: s.default for n, s in self._specs.items()}
        self._subscribers: list[Callable[[str, float], None]] = []

    # --- lookup
    def names(self) -> list[str]:
        """Parameter names in table order (the PARAM_VALUE index order)."""
        return list(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def index(self, name: str) -> int:
        """Table index of a parameter (KeyError if unknown)."""
        return self._index[name]

    def name_at(self, index: int) -> str:
        """Name of the parameter at a table index (IndexError if out of range)."""
        if not 0 <= index < len(self._names):
            raise IndexError(f"parameter index {index} out of range 0..{len(self._names) - 1}")
        return self._names[index]

    def spec(self, name: str) -> ParamSpec:
        """The spec (limits, type, description) of a parameter."""
        return self._specs[name]

    def get(self, name: str) -> float:
        """Current value (KeyError with a reason if unknown)."""
        try:
            return self._values[name]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}") from None

    def items(self) -> list[tuple[str, float]]:
        """(name, value) pairs in table order."""
        return [(n, self._values[n]) for n in self._names]

    # --- validation and setting
    def validate(self, name: str, value: float) -> float:
        """Return the value as stored, or raise ValueError saying why it is refused."""
        spec = self._specs.get(name)
        if spec is None:
            raise ValueError(f"unknown parameter {name!r}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise ValueError(f"{name}: {value!r} is not a finite number")
        if spec.is_int:
            if abs(v - round(v)) > 1e-6:
                raise ValueError(f"{name}: {value!r} must be an integer")
            v = float(round(v))
        if v < spec.min:
            raise ValueError(f"{name}: {v:g} is below the minimum {spec.min:g}")
        if v > spec.max:
            raise ValueError(f"{name}: {v:g} is above the maximum {spec.max:g}")
        if spec.values and v not in spec.values:
            allowed = ", ".join(f"{a:g}" for a in spec.values)
            raise ValueError(f"{name}: {v:g} is not one of {allowed}")
        return v

    def set(self, name: str, value: float) -> float:
        """Validate and set one parameter, notify subscribers; returns the stored value."""
        v = self.validate(name, value)
        self._values[name] = v
        for fn in list(self._subscribers):
            fn(name, v)
        return v

    def set_many(self, values: dict[str, float]) -> None:
        """Set several parameters atomically: all are validated before any is changed."""
        checked = {n: self.validate(n, v) for n, v in values.items()}
        for n, v in checked.items():
            self.set(n, v)

    def reset_defaults(self) -> None:
        """Put every parameter back to its default."""
        self.set_many({n: s.default for n, s in self._specs.items()})

    def subscribe(self, fn: Callable[[str, float], None]) -> None:
        """Call fn(name, value) after each successful set (that is how changes take effect live)."""
        self._subscribers.append(fn)

    # --- files (MAVProxy `param save` format: "NAME VALUE" per line, '#' comments)
    @staticmethod
    def parse_file(text: str, source: str = "<params>") -> dict[str, float]:
        """Parse `param save` text into {name: value}; ValueError with file:line on a malformed line."""
        out: dict[str, float] = {}
        for lineno, raw in enumerate(text.splitlines(), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.replace(",", " ").replace("\t", " ").split()
            if len(parts) < 2:
                raise ValueError(f"{source}:{lineno}: expected 'NAME VALUE', got {raw.strip()!r}")
            name, value = parts[0], parts[1]
            try:
                out[name] = float(value)
            except ValueError:
                raise ValueError(f"{source}:{lineno}: {name}: {value!r} is not a number") from None
        return out

    def load_file(self, path: str | Path) -> int:
        """Load a `param save` file atomically; returns the number of values set.

        Raises ValueError naming the file and line of the first unknown name or bad value;
        nothing is changed in that case.
        """
        p = Path(path)
        try:
            text = p.read_text()
        except OSError as exc:
            raise ValueError(f"cannot read parameter file {p}: {exc.strerror}") from None
        values = self.parse_file(text, str(p))
        lines = {}
        for lineno, raw in enumerate(text.splitlines(), 1):
            tok = raw.split("#", 1)[0].replace(",", " ").split()
            if tok:
                lines.setdefault(tok[0], lineno)
        for name, value in values.items():
            try:
                self.validate(name, value)
            except ValueError as exc:
                raise ValueError(f"{p}:{lines.get(name, 0)}: {exc}") from None
        self.set_many(values)
        return len(values)

    def save_text(self) -> str:
        """The table in `param save` format."""
        return "".join(f"{n:<16} {self._fmt(n)}\n" for n in self._names)

    def _fmt(self, name: str) -> str:
        v = self._values[name]
        return str(int(v)) if self._specs[name].is_int else f"{v:.6g}"
