"""The JSBSim F450 quadcopter: loading, our own initial condition, stick inputs, the true state.

The model is the project's own copy of JSBSim's F450 (LGPL, credited in the files), in
`flightsim/aircraft/F450/`: the same airframe, motors and rate loop, on skids instead of wheels
(STRUCTURE contacts in Gear.xml, so a parked drone does not roll away in wind). Engines, propellers
and the sensor systems it references still come from the `jsbsim` package's folders. Its inner rate loop (a PID per
axis in FlightControl.xml) runs only with `fcs/ScasEngage` = 1; each stick input in [-1, 1]
times 0.75 is the body-rate request in rad/s (so 0.75 rad/s is the largest rate). Throttle is
collective, added to every motor by the mixer; the model hovers at about 0.41-0.42.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
from dataclasses import dataclass

import jsbsim

FT = 0.3048  # metres per foot
STICK_RATE_GAIN = 0.75  # rad/s per unit stick (FlightControl.xml pure_gain refRoll/refPitch/refYaw)
AIRCRAFT_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "aircraft")
"""Our aircraft folder (F450/F450.xml and its parts); JSBSim's root stays the package's for engines and systems."""
SETTLE_S = 1.0  # seconds the model rests on its skids, wind still, before reset() returns
REST_HEIGHT_M = 0.1523  # CG height above ground when resting on the gear (Gear.xml contacts at z = -0.1524 m)


@dataclass
class F450Config:
    """Where the model starts and how fast it is integrated."""

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    ground_alt_m: float = 488.0
    """Ground elevation (MSL) at home, metres."""
    heading_deg: float = 0.0
    rate_hz: float = 240.0


def _load_quiet(root: str) -> "jsbsim.FGFDMExec":
    """Create the FDM and load the F450 with JSBSim's console output suppressed.

    Why: loading prints a banner, an "INCOMPATIBLE CFG FILE" warning (the F450 file says
    version 3.0, this JSBSim expects 2.0; the model still flies correctly) and a dozen
    "Failed to tie property fcs/accel*/..." lines from sensor components sharing names. None of
    it is actionable by a user, and the C++ code writes straight to fd 1/2 (below Python's
    sys.stdout) or, depending on the build, through Python's sys.stdout/sys.stderr; so both
    the file descriptors and the Python streams are redirected during the load. C stdio buffers
    when stdout is not a terminal, so it is flushed into /dev/null before the descriptors are
    put back (or it would surface later, at the next flush).
    """
    saved = os.dup(1), os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    sink = io.StringIO()
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            fdm = jsbsim.FGFDMExec(root, None)
            fdm.set_debug_level(0)
            fdm.set_aircraft_path(AIRCRAFT_DIR)  # absolute, so not taken relative to root
            ok = fdm.load_model("F450")
        if not ok:
            raise RuntimeError("JSBSim could not load the F450 model:\n" + sink.getvalue()[-2000:])
    finally:
        _flush_c_stdio()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)
    return fdm


def _flush_c_stdio() -> None:
    """fflush(NULL): push out whatever C/C++ code buffered on stdout/stderr."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no libc symbol table (unusual platforms): nothing to flush
        pass


class F450:
    """One JSBSim F450 at a home position: `step()` advances one 1/rate_hz tick."""

    def __init__(self, config: F450Config | None = None) -> None:
        self.config = config or F450Config()
        self.dt = 1.0 / self.config.rate_hz
        self.fdm = _load_quiet(jsbsim.get_default_root_dir())
        pm = self.fdm.get_property_manager()
        node = pm.get_node
        # Property nodes read/written directly: much cheaper than fdm["name"] string lookups.
        self._n_lat = node("position/lat-geod-rad", False)
        self._n_lon = node("position/long-gc-rad", False)
        self._n_hsl = node("position/h-sl-ft", False)
        self._n_agl = node("position/h-agl-ft", False)
        self._n_vn = node("velocities/v-north-fps", False)
        self._n_ve = node("velocities/v-east-fps", False)
        self._n_vd = node("velocities/v-down-fps", False)
        self._n_phi = node("attitude/phi-rad", False)
        self._n_theta = node("attitude/theta-rad", False)
        self._n_psi = node("attitude/psi-rad", False)
        self._n_p = node("velocities/p-rad_sec", False)
        self._n_q = node("velocities/q-rad_sec", False)
        self._n_r = node("velocities/r-rad_sec", False)
        self._n_ax = node("accelerations/a-pilot-x-ft_sec2", False)
        self._n_ay = node("accelerations/a-pilot-y-ft_sec2", False)
        self._n_az = node("accelerations/a-pilot-z-ft_sec2", False)
        self._n_ail = node("fcs/aileron-cmd-norm", False)
        self._n_ele = node("fcs/elevator-cmd-norm", False)
        self._n_rud = node("fcs/rudder-cmd-norm", False)
        self._n_thr = node("fcs/throttle-cmd-norm", False)
        # STRUCTURE contacts (skids) are contact/unit[i], not gear/unit[i]; JSBSim's gear/wow counts only wheels.
        self._n_wow = [node(f"contact/unit{'' if i == 0 else f'[{i}]'}/WOW", False) for i in range(3)]
        if any(n is None for n in self._n_wow):
            raise RuntimeError("the F450 model has no skid contacts contact/unit[0..2] (not our aircraft folder?)")
        self._n_wn = node("atmosphere/wind-north-fps", False)
        self._n_we = node("atmosphere/wind-east-fps", False)
        self._n_wd = node("atmosphere/wind-down-fps", False)
        self.run = self.fdm.run  # bound once: the 240 Hz loop calls it directly
        # bound once too: read, and written, at every control step
        self._imu_getters = tuple(n.get_double_value for n in (self._n_phi, self._n_theta, self._n_psi, self._n_p,
                                                               self._n_q, self._n_r, self._n_ax, self._n_ay, self._n_az))
        self._stick_setters = tuple(n.set_double_value for n in (self._n_ail, self._n_ele, self._n_rud, self._n_thr))
        self.reset()

    def reset(self) -> None:
        """Put the model at rest on the ground at home, heading north, motors off."""
        c = self.config
        f = self.fdm
        f.set_dt(self.dt)  # must precede run_ic, or the IC is integrated at the default 120 Hz
        f["ic/lat-geod-deg"] = c.lat_deg
        f["ic/long-gc-deg"] = c.lon_deg
        f["ic/terrain-elevation-ft"] = c.ground_alt_m / FT
        f["ic/h-agl-ft"] = REST_HEIGHT_M / FT
        f["ic/psi-true-deg"] = c.heading_deg
        f["ic/theta-deg"] = 0.0
        f["ic/phi-deg"] = 0.0
        for k in ("ic/u-fps", "ic/v-fps", "ic/w-fps", "ic/p-rad_sec", "ic/q-rad_sec", "ic/r-rad_sec"):
            f[k] = 0.0
        self.set_sticks(0.0, 0.0, 0.0, 0.0)
        self.set_wind_ned(0.0, 0.0, 0.0)
        f.run_ic()
        # Let the skids take the weight before anything else happens. The IC puts the contacts
        # just touching; while the springs compress JSBSim's friction is dynamic (sliding), and a
        # wind applied from the first tick keeps it sliding at a few mm/s for tens of seconds
        # (5 cm in 20 s at 8 m/s). Once at rest the static friction holds it. Rate loop off
        # meanwhile (its integrators would wind up against the ground); the clock restarts at 0.
        run = f.run
        for _ in range(int(SETTLE_S / self.dt)):
            run()
        f.set_sim_time(0.0)
        f["fcs/ScasEngage"] = 1.0  # the F450's rate loop is inert without it
        self.ground_msl_m = c.ground_alt_m

    # --- inputs
    def set_sticks(self, roll: float, pitch: float, yaw: float, throttle: float) -> None:
        """Stick inputs: roll/pitch/yaw in [-1, 1] (x 0.75 = body-rate request, rad/s), throttle in [0, 1]."""
        ail, ele, rud, thr = self._stick_setters
        ail(roll)
        ele(pitch)
        rud(yaw)
        thr(throttle)

    def set_wind_ned(self, north: float, east: float, down: float) -> None:
        """Wind velocity (the air's motion, towards NED) in m/s, through JSBSim's atmosphere."""
        self._n_wn.set_double_value(north / FT)
        self._n_we.set_double_value(east / FT)
        self._n_wd.set_double_value(down / FT)

    # --- true state
    @property
    def time_s(self) -> float:
        """JSBSim simulation time."""
        return self.fdm.get_sim_time()

    def lat_lon_rad(self) -> tuple[float, float]:
        """True geodetic latitude and longitude in radians."""
        return self._n_lat.get_double_value(), self._n_lon.get_double_value()

    def alt_msl_m(self) -> float:
        """True altitude of the CG above mean sea level, metres."""
        return self._n_hsl.get_double_value() * FT

    def height_agl_m(self) -> float:
        """True height of the CG above the ground minus its resting height (0 when landed)."""
        return self._n_agl.get_double_value() * FT - REST_HEIGHT_M

    def velocity_ned(self) -> tuple[float, float, float]:
        """True velocity NED, m/s."""
        return (self._n_vn.get_double_value() * FT, self._n_ve.get_double_value() * FT,
                self._n_vd.get_double_value() * FT)

    def attitude(self) -> tuple[float, float, float]:
        """True roll, pitch, yaw (rad)."""
        return self._n_phi.get_double_value(), self._n_theta.get_double_value(), self._n_psi.get_double_value()

    def body_rates(self) -> tuple[float, float, float]:
        """True body rates p, q, r (rad/s)."""
        return self._n_p.get_double_value(), self._n_q.get_double_value(), self._n_r.get_double_value()

    def specific_force_body(self) -> tuple[float, float, float]:
        """What an accelerometer at the CG measures, body axes, m/s/s (about (0, 0, -9.8) at rest)."""
        return (self._n_ax.get_double_value() * FT, self._n_ay.get_double_value() * FT,
                self._n_az.get_double_value() * FT)

    def inertial(self) -> tuple[float, float, float, float, float, float, float, float, float]:
        """(roll, pitch, yaw rad, p, q, r rad/s, specific force x, y, z m/s/s): what an IMU reads, in one call."""
        phi, theta, psi, p, q, r, ax, ay, az = self._imu_getters
        return phi(), theta(), psi(), p(), q(), r(), ax() * FT, ay() * FT, az() * FT

    def on_ground(self) -> bool:
        """True when a skid contact carries weight."""
        for n in self._n_wow:
            if n.get_double_value() > 0.5:
                return True
        return False

    def throttle(self) -> float:
        """The collective throttle command in [0, 1]."""
        return self._n_thr.get_double_value()


def bare_loop_rate(seconds: float = 10.0, throttle: float = 0.415) -> float:
    """Real-time factor of a bare F450 loop (only run() calls): the benchmark's reference."""
    import time

    m = F450()
    m.set_sticks(0.0, 0.0, 0.0, throttle)
    run = m.run
    n = int(seconds * m.config.rate_hz)
    t0 = time.perf_counter()
    for _ in range(n):
        run()
    return seconds / (time.perf_counter() - t0)

