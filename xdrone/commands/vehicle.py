"""`xdrone vehicle`: the simulated ArduCopter-compatible vehicle (JSBSim F450) on MAVLink links.

Prints one line starting "xdrone vehicle: ready" with the links once it is listening (launchers
wait for it), runs until Ctrl-C or SIGTERM (or --duration simulated seconds), then closes the
links and prints one closing line.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from protocol.errors import XdroneError
from protocol.mavlink import listens_beyond_machine  # noqa: F401  (re-exported: tests and the station use it)
from protocol.signing import add_signing_argument, signing_key
from xdrone.help_text import note_default

LOCKSTEP_BOOT_S = 120.0
"""With --lockstep, wall-clock seconds the vehicle waits at boot for the first grant (a pilot loads its model meanwhile)."""

DEFAULT_LINKS = ("udpout:127.0.0.1:14550", "udpin:127.0.0.1:14540")
"""This machine only: as ArduPilot's SITL does, the vehicle sends to UDP 14550, where QGroundControl (and
MAVProxy's `--master=udpin:127.0.0.1:14550`) listen, and it listens on 14540 for the pilot (`xdrone fly`'s
default). Listening beyond this machine is the operator's explicit choice (a --connect on another address)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `xdrone vehicle`."""
    from flightsim.sensors import SensorConfig

    sensors = SensorConfig()
    parser.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                        help="home = the square's south-west corner: latitude, longitude (deg), ground altitude "
                             "MSL (m); default 47.397742,8.545594,488")
    parser.add_argument("--connect", "--link", dest="link", action="append", metavar="CONN",
                        help="pymavlink connection string, repeatable (udpin:HOST:PORT serves any number of "
                             "clients, udpout:HOST:PORT, tcpin:HOST:PORT, tcp:HOST:PORT, serial device); "
                             f"default {' and '.join(DEFAULT_LINKS)} (QGroundControl on UDP 14550 connects by itself; "
                             "this machine only: a listening link on another address, e.g. udpin:0.0.0.0:14550, is "
                             "open to the network)")
    parser.add_argument("--speedup", default="1", metavar="N|max",
                        help="simulation speed: 1 = real time, N times real time, or max (default 1)")
    parser.add_argument("--params", metavar="FILE", help="parameter file (MAVProxy `param save` format; default: none, ArduCopter's defaults)")
    parser.add_argument("--mailbox-seed", type=_int, default=0, metavar="N", help="seed of random mailbox positions (default 0)")
    parser.add_argument("--mailboxes", metavar="N,E;N,E", help="fixed mailbox positions in metres from home, in order (default: random from --mailbox-seed)")
    parser.add_argument("--respawn", action="store_true",
                        help="non-episodic task: a found mailbox is replaced by a new one (default off: episodic)")
    parser.add_argument("--square", type=float, default=40.0, metavar="M", help="side of the search square in metres (default 40)")
    parser.add_argument("--start", default=None, metavar="N,E",
                        help="where the drone stands at boot, metres north,east of home, strictly inside the square "
                             "(home, the south-west corner, is on the fence); default the square's centre")
    parser.add_argument("--gps-noise", type=float, metavar="M", help=f"GPS horizontal noise, 1 sigma in metres (default {sensors.gps_noise_m:g})")
    parser.add_argument("--baro-noise", type=float, metavar="M", help=f"barometer noise, 1 sigma in metres (default {sensors.baro_noise_m:g})")
    parser.add_argument("--range-noise", type=float, metavar="M", help=f"mailbox range sensor noise, 1 sigma in metres (default {sensors.range_noise_m:g})")
    parser.add_argument("--sensor-seed", type=_int, default=0, metavar="N", help="seed of the sensor noise (default 0)")
    parser.add_argument("--wind-speed", type=float, default=0.0, metavar="M/S", help="steady wind speed in m/s (default 0: calm)")
    parser.add_argument("--wind-dir", type=float, default=0.0, metavar="DEG", help="direction the wind blows from, degrees from north (default 0)")
    parser.add_argument("--wind-gust", type=float, default=0.0, metavar="M/S", help="gust strength, 1 sigma in m/s (default 0: no gusts)")
    parser.add_argument("--wind-seed", type=_int, default=1, metavar="N", help="seed of the gusts (default 1)")
    parser.add_argument("--control-rate", type=float, default=None, metavar="HZ",
                        help="rate of the estimator's predictor, the modes and the position/velocity/attitude loops: "
                             "10, 20 (default), 30, 40, 60, 80, 120 or 240 Hz (a divisor of the 240 Hz physics and a "
                             "multiple of the 10 Hz checks); lower runs faster, see docs/vehicle-speed.md")
    parser.add_argument("--stream-cap", type=float, default=None, metavar="HZ",
                        help="wall-clock ceiling of each telemetry stream per link (default 200; matters at "
                             "high speedups, so slow clients are not flooded)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after this many simulated seconds (default: run until stopped)")
    parser.add_argument("--verbose", action="store_true", help="print the vehicle's STATUSTEXT messages (default off)")
    parser.add_argument("--lockstep", action="store_true",
                        help="hold simulated time at boot until a pilot grants it (MAV_CMD_USER_1, docs/interfaces.md), "
                             f"at most {LOCKSTEP_BOOT_S:g} wall-clock s: a seeded flight then repeats exactly (default off)")
    add_signing_argument(parser)
    note_default(parser, "--signing", "none: unsigned")


def _int(text: str) -> int:
    """An integer option that also takes integral floats ("3", "3.0", "1e+06")."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not v.is_integer():
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer")
    return int(v)


def _float_list(text: str, n: int, what: str) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise XdroneError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise XdroneError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return values


def _mailboxes(text: str | None) -> list[tuple[float, float]]:
    if not text:
        return []
    out = []
    for chunk in text.split(";"):
        if chunk.strip():
            n, e = _float_list(chunk, 2, "--mailboxes entries")
            out.append((n, e))
    return out


def _nonneg(value: float | None, name: str) -> None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise XdroneError(f"{name} must be a non-negative number, got {value!r}")


def build_config(args: argparse.Namespace):
    """VehicleConfig from the options; XdroneError (one line) when an option is invalid."""
    from autopilot.vehicle import VehicleConfig
    from flightsim.sensors import SensorConfig
    from flightsim.wind import WindConfig
    from flightsim.world import WorldConfig

    for name in ("gps_noise", "baro_noise", "range_noise", "wind_speed", "wind_gust"):
        _nonneg(getattr(args, name), "--" + name.replace("_", "-"))
    if not (math.isfinite(args.wind_dir)):
        raise XdroneError(f"--wind-dir must be a number of degrees, got {args.wind_dir!r}")
    if not (math.isfinite(args.square) and args.square > 0):
        raise XdroneError(f"--square must be a positive number of metres, got {args.square!r}")
    try:
        world = WorldConfig(size=args.square, mailboxes=_mailboxes(args.mailboxes), respawn=args.respawn)
    except ValueError as exc:
        raise XdroneError(f"--mailboxes: {exc}") from None
    sensors = SensorConfig(seed=args.sensor_seed)
    if args.gps_noise is not None:
        sensors.gps_noise_m = args.gps_noise
    if args.baro_noise is not None:
        sensors.baro_noise_m = args.baro_noise
    if args.range_noise is not None:
        sensors.range_noise_m = args.range_noise
    wind = WindConfig(speed_mps=args.wind_speed, from_deg=args.wind_dir % 360.0, gust_sigma_mps=args.wind_gust,
                      seed=args.wind_seed)
    config = VehicleConfig(world=world, mailbox_seed=args.mailbox_seed, sensors=sensors, wind=wind)
    if args.start:
        n, e = _float_list(args.start, 2, "--start")
        if not (0.0 < n < world.size and 0.0 < e < world.size):
            raise XdroneError(f"--start {args.start!r} is not inside the square: north and east must be between 0 "
                              f"and {world.size:g} m (exclusive; home, the south-west corner, is on the fence)")
        config.start_ne = (n, e)
    else:
        config.start_ne = (world.size / 2.0, world.size / 2.0)
    if args.control_rate is not None:
        from autopilot.flight_loop import control_rates

        rates = control_rates(config.physics_rate_hz)
        if args.control_rate not in rates:
            raise XdroneError(f"--control-rate must be one of {', '.join(f'{r:g}' for r in rates)} Hz "
                              f"(a divisor of the 240 Hz physics and a multiple of the 10 Hz checks), got "
                              f"{args.control_rate:g}")
        config.control_rate_hz = float(args.control_rate)
    if args.home:
        lat, lon, alt = _float_list(args.home, 3, "--home")
        if not (-90 < lat < 90 and -180 <= lon <= 180):
            raise XdroneError(f"--home latitude/longitude out of range: {args.home!r}")
        config.home_lat, config.home_lon, config.home_alt = lat, lon, alt
    if args.params:
        if not os.path.isfile(args.params):
            raise XdroneError(f"--params: no such file {args.params!r}")
        config.param_file = args.params
    return config


def _link_error(name: str, exc: Exception) -> str:
    """One line that names the connection string a link could not be opened from."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if name in text:
        return text
    return (f"--link {name!r} is not a connection string that can be opened ({text}); use udpin:HOST:PORT, "
            "udpout:HOST:PORT, tcpin:HOST:PORT, tcp:HOST:PORT or a serial device")


def run(args: argparse.Namespace) -> int:
    """Run the vehicle until Ctrl-C, SIGTERM or --duration."""
    from autopilot.mavlink.endpoint import Endpoint
    from autopilot.mavlink.links import open_link
    from autopilot.mavlink.streams import WALL_CAP_HZ
    from autopilot.runner import Runner, install_signal_handlers, parse_speedup

    if str(args.speedup).strip().lower().lstrip("+") in ("inf", "infinity"):
        raise XdroneError(f"--speedup {args.speedup}: an infinite speed is not a speed; "
                          "give 'max' (as fast as the machine can) or a finite positive number")
    try:
        speedup = parse_speedup(args.speedup)
    except ValueError as exc:
        raise XdroneError(str(exc)) from None
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise XdroneError(f"--duration must be a positive number of seconds, got {args.duration!r}")
    cap = WALL_CAP_HZ if args.stream_cap is None else args.stream_cap
    if not (math.isfinite(cap) and cap > 0):
        raise XdroneError(f"--stream-cap must be a positive number of Hz, got {args.stream_cap!r}")
    config = build_config(args)
    key = signing_key(args)

    from autopilot.mavlink.signing import VehicleSigning
    from autopilot.vehicle import Vehicle

    try:
        vehicle = Vehicle(config)
    except ValueError as exc:  # e.g. a bad line in the parameter file
        raise XdroneError(str(exc).splitlines()[0]) from None
    links = []
    try:
        for name in args.link or DEFAULT_LINKS:
            links.append(open_link(name))
    except ValueError as exc:
        for link in links:
            link.close()
        raise XdroneError(_link_error(name, exc)) from None

    endpoint = Endpoint(vehicle, links, wall_cap_hz=cap, signing=VehicleSigning(key))
    if args.verbose:
        vehicle.on_statustext.connect(
            lambda sev, text: print(f"[{vehicle.time_s:9.2f}] {text}", flush=True))
    exposed = [name for name in args.link or DEFAULT_LINKS if listens_beyond_machine(name)]
    if exposed and key is None:
        print(f"xdrone vehicle: warning: open to the network without MAVLink signing on {', '.join(exposed)}: "
              "anyone who can reach this machine can arm and fly the vehicle", file=sys.stderr, flush=True)
    runner = Runner(vehicle, endpoint, speedup, lockstep_boot_s=LOCKSTEP_BOOT_S if args.lockstep else 0.0)
    install_signal_handlers(runner)
    speed = "max" if speedup is None else f"{speedup:g}x"
    signed = ", MAVLink 2 signing" if key is not None else ""
    print(f"xdrone vehicle: ready on {' '.join(link.describe() for link in links)} (speedup {speed}{signed}, "
          f"home {config.home_lat:.6f},{config.home_lon:.6f},{config.home_alt:g}, "
          f"start {config.start_ne[0]:g},{config.start_ne[1]:g} m from home)", flush=True)
    wall0 = time.monotonic()
    try:
        runner.run(args.duration)
    except KeyboardInterrupt:  # a second Ctrl-C while stopping
        pass
    finally:
        endpoint.close()
    wall = time.monotonic() - wall0
    stats = endpoint.stats
    rejected = f"; signing rejected {endpoint.signing.summary()}" if endpoint.signing.enabled else ""
    try:
        print(f"xdrone vehicle: stopped after {vehicle.time_s:.1f} s simulated in {wall:.1f} s "
              f"({vehicle.time_s / max(wall, 1e-9):.1f}x real time); MAVLink {stats['received']} received, "
              f"{stats['dropped']} dropped (unparsed or looped), {stats['handler_errors']} handler errors{rejected}",
              flush=True)
    except (BrokenPipeError, OSError):  # whoever read our output has gone: nothing to tell
        pass
    return 0
