"""Cascaded control: reference trajectory -> position -> velocity -> attitude -> JSBSim's rate loop.

The loops run at the control rate (20 Hz by default, VehicleConfig.control_rate_hz) on the ESTIMATED state; their output
is the F450's stick inputs, which its own rate PIDs (240 Hz, inside JSBSim) track. The angle loop closes at about
1 Hz of bandwidth, so 20 Hz samples it 20 times over (docs/vehicle-speed.md has the 20 against 60 Hz figures).

Why a reference trajectory: the F450's rate loop is limited to 0.75 rad/s per axis, so the lean
angle (and with it the horizontal acceleration) can only change at about g x 0.75 = 7 m/s^3.
A plain cascade that asks for a step in lean angle winds into that limit and oscillates. So a
target is first turned into a jerk-limited path (an S-curve: the time-optimal rest-to-rest
profile under jerk, acceleration and speed limits), and the cascade tracks it with the path's
acceleration and jerk as feedforward. When a new target arrives while the path is still moving,
the path first brakes to a stop under the same limits (a square-root law on velocity, as in
ArduPilot's shape_vel_accel) and then plans the S-curve from there: it never overshoots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G = 9.80665
PI, TWO_PI = math.pi, 2.0 * math.pi
cos, sin, atan2, hypot = math.cos, math.sin, math.atan2, math.hypot  # bound once: the control step calls them often
IDLE_THROTTLE = 0.08  # spins the props well below the ~0.41 hover point


@dataclass
class Gains:
    """Controller gains and limits (the PSC_/ATC_/WPNAV_ parameters in SI units), and the plant's stick scale."""

    stick_rate_gain: float
    """Body rate (rad/s) the airframe's own rate loop flies per unit stick: a property of the plant,
    so whoever builds the aircraft fills it in (autopilot.hal.Aircraft.stick_rate_gain)."""
    pos_xy_p: float = 1.5
    vel_xy_p: float = 3.0
    vel_xy_i: float = 0.5
    pos_z_p: float = 1.5
    vel_z_p: float = 4.0
    vel_z_i: float = 1.5
    ang_rp_p: float = 6.0
    ang_yaw_p: float = 2.0
    hover_throttle: float = 0.412
    speed_xy: float = 5.0
    speed_up: float = 2.5
    speed_dn: float = 1.5
    accel_xy: float = 3.0
    jerk_xy: float = 5.0
    angle_max: float = math.radians(30.0)
    lead_s: float = 0.0
    """Feed the attitude loop the path's acceleration this far ahead (tuning showed 0 is best with the jerk feedforward)."""

    def set_from_params(self, params) -> None:
        """Take the PSC_/ATC_/MOT_/WPNAV_/ANGLE_MAX parameters (ArduPilot's units: cm/s, centidegrees)."""
        p = params.get
        self.pos_xy_p, self.vel_xy_p, self.vel_xy_i = p("PSC_POSXY_P"), p("PSC_VELXY_P"), p("PSC_VELXY_I")
        self.pos_z_p, self.vel_z_p, self.vel_z_i = p("PSC_POSZ_P"), p("PSC_VELZ_P"), p("PSC_VELZ_I")
        self.ang_rp_p = 0.5 * (p("ATC_ANG_RLL_P") + p("ATC_ANG_PIT_P"))
        self.ang_yaw_p = p("ATC_ANG_YAW_P")
        self.hover_throttle = p("MOT_THST_HOVER")
        self.speed_xy = p("WPNAV_SPEED") / 100.0
        self.speed_up = p("WPNAV_SPEED_UP") / 100.0
        self.speed_dn = p("WPNAV_SPEED_DN") / 100.0
        self.accel_xy = p("WPNAV_ACCEL") / 100.0
        self.jerk_xy = p("PSC_JERK_XY")
        self.angle_max = math.radians(p("ANGLE_MAX") / 100.0)

    def __setattr__(self, name: str, value) -> None:
        object.__setattr__(self, name, value)
        if name != "_loop":
            object.__setattr__(self, "_loop", None)  # a gain changed: the step's constants are computed again

    def loop(self) -> tuple:
        """What one control step reads, in one tuple: computed again only after a gain changed."""
        loop = self.__dict__.get("_loop")
        if loop is None:
            loop = (self.pos_xy_p, self.vel_xy_p, self.vel_xy_i, self.pos_z_p, self.vel_z_p, self.vel_z_i,
                    self.ang_rp_p, self.ang_yaw_p, self.hover_throttle, self.lead_s, G * math.tan(self.angle_max),
                    1.0 / self.stick_rate_gain, -self.speed_up - 0.5, self.speed_dn + 0.5)
            object.__setattr__(self, "_loop", loop)
        return loop


@dataclass
class Setpoint:
    """What the modes ask of the controller: a position (NED), yaw, and optional overrides."""

    north: float = 0.0
    east: float = 0.0
    down: float = 0.0
    yaw: float = 0.0
    climb_rate: float | None = None
    """If set, vertical velocity (m/s, positive DOWN) replaces the vertical position loop."""
    speed_xy: float | None = None
    """Horizontal speed limit for this setpoint (None = the gain's speed_xy)."""
    motors_off: bool = False
    """Disarmed: every output zero."""
    idle: bool = False
    """Armed on the ground with nothing to do: motors at idle, no attitude commands."""
    on_ground: bool = False
    """Still on the gear (taking off): no lean commands, they could only wind up integrators."""


def sqrt_controller(error: float, p: float, accel: float) -> float:
    """ArduPilot's square-root controller: linear near zero, constant-deceleration far away."""
    if p <= 0.0:
        return math.copysign(math.sqrt(2.0 * accel * abs(error)), error)
    linear = accel / (p * p)
    if abs(error) <= linear:
        return p * error
    return math.copysign(math.sqrt(2.0 * accel * (abs(error) - 0.5 * linear)), error)


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def scurve_segments(distance: float, vmax: float, amax: float, jmax: float) -> list[tuple[float, float]]:
    """Time-optimal rest-to-rest profile as (duration, jerk) segments under speed/accel/jerk limits."""
    d = abs(distance)
    if d <= 0.0:
        return []

    def accel_time(v: float) -> tuple[float, float]:
        # (jerk-phase time, constant-accel time) to reach speed v from rest
        if v * jmax <= amax * amax:
            return math.sqrt(v / jmax), 0.0
        return amax / jmax, v / amax - amax / jmax

    tj, ta = accel_time(vmax)
    span = 2.0 * tj + ta  # time to reach vmax; the distance to get there and stop again is vmax * span
    if vmax * span <= d:
        v, tc = vmax, (d - vmax * span) / vmax
    else:
        # vmax not reached: solve for the peak speed, first without an accel plateau
        v = (d * math.sqrt(jmax) / 2.0) ** (2.0 / 3.0)
        if v * jmax > amax * amax:
            r = amax / jmax
            v = 0.5 * amax * (-r + math.sqrt(r * r + 4.0 * d / amax))
        tj, ta = accel_time(v)
        tc = 0.0
    j = jmax
    segs = [(tj, j), (ta, 0.0), (tj, -j), (tc, 0.0), (tj, -j), (ta, 0.0), (tj, j)]
    return [(t, jj) for t, jj in segs if t > 1e-9]


class Path:
    """The reference the cascade tracks: position/velocity/acceleration/jerk along 3 axes."""

    def __init__(self) -> None:
        self.p = [0.0, 0.0, 0.0]
        self.v = [0.0, 0.0, 0.0]
        self.a = [0.0, 0.0, 0.0]
        self.j = [0.0, 0.0, 0.0]
        self.target: tuple[float, float, float] | None = None
        self.reached = False
        """True once the path has arrived at the target and stopped (nothing left to compute)."""
        self._plan: list[tuple[float, float, float, float, float, float]] | None = None
        """Per segment: (start time, duration, jerk, distance, speed, accel at its start)."""
        self._t = 0.0
        self._origin = (0.0, 0.0, 0.0)
        self._dir = (0.0, 0.0, 0.0)
        self._seg = 0
        self._stopping = False
        self._speed_xy = 5.0

    def reset(self, pos: list[float]) -> None:
        """At rest at pos, no target."""
        self.p = list(pos)
        self.v = [0.0, 0.0, 0.0]
        self.a = [0.0, 0.0, 0.0]
        self.j = [0.0, 0.0, 0.0]
        self.target = None
        self.reached = False
        self._plan = None

    def at_rest(self) -> bool:
        """True when the path is (almost) stationary."""
        return (abs(self.v[0]) + abs(self.v[1]) + abs(self.v[2]) < 0.05
                and abs(self.a[0]) + abs(self.a[1]) + abs(self.a[2]) < 0.2)

    def set_target(self, target: tuple[float, float, float], g: Gains, speed_xy: float) -> None:
        """New target: an S-curve along the straight line if at rest, else brake to a stop first."""
        self.target = target
        self.reached = False
        self._plan = None
        self._speed_xy = speed_xy
        if not self.at_rest():
            self._stopping = True
            return
        self._stopping = False
        self.v = [0.0, 0.0, 0.0]  # "at rest" allows a few cm/s: the plan starts from exactly zero
        self.a = [0.0, 0.0, 0.0]
        dn, de, dd = target[0] - self.p[0], target[1] - self.p[1], target[2] - self.p[2]
        dist = math.sqrt(dn * dn + de * de + dd * dd)
        if dist < 1e-4:
            self.p = list(target)
            self.reached = True
            return
        u = (dn / dist, de / dist, dd / dist)
        uxy = math.hypot(u[0], u[1])
        vmax = speed_xy / uxy if uxy > 1e-6 else 1e9
        if abs(u[2]) > 1e-6:
            vmax = min(vmax, (g.speed_up if u[2] < 0 else g.speed_dn) / abs(u[2]))
        segs = scurve_segments(dist, vmax, g.accel_xy, g.jerk_xy)
        # precompute the state at the start of each segment
        plan = []
        s = sv = sa = 0.0
        t0 = 0.0
        for dur, jerk in segs:
            plan.append((t0, dur, jerk, s, sv, sa))
            s += sv * dur + sa * dur * dur / 2.0 + jerk * dur ** 3 / 6.0
            sv += sa * dur + jerk * dur * dur / 2.0
            sa += jerk * dur
            t0 += dur
        self._plan = plan
        self._total = t0
        self._t = 0.0
        self._seg = 0
        self._origin = (self.p[0], self.p[1], self.p[2])
        self._dir = u

    def advance(self, dt: float, g: Gains, speed_xy: float) -> None:
        """Move the reference on by dt."""
        if self.target is None or self.reached:
            return
        plan = self._plan
        if plan is None:
            self._advance_stopping(dt, g)
            return
        # along the planned S-curve (inline: this runs every control step of a move)
        self._t = t = self._t + dt
        if t >= self._total:
            self.p = list(self.target)
            self.v = [0.0, 0.0, 0.0]
            self.a = [0.0, 0.0, 0.0]
            self.j = [0.0, 0.0, 0.0]
            self._plan = None
            self.reached = True
            return
        i = self._seg
        while i + 1 < len(plan) and t >= plan[i + 1][0]:
            i += 1
        self._seg = i
        t0, _, jerk, s, sv, sa = plan[i]
        tau = t - t0
        s += sv * tau + sa * tau * tau / 2.0 + jerk * tau ** 3 / 6.0
        sv += sa * tau + jerk * tau * tau / 2.0
        sa += jerk * tau
        o, u = self._origin, self._dir
        self.p = [o[0] + u[0] * s, o[1] + u[1] * s, o[2] + u[2] * s]
        self.v = [u[0] * sv, u[1] * sv, u[2] * sv]
        self.a = [u[0] * sa, u[1] * sa, u[2] * sa]
        self.j = [u[0] * jerk, u[1] * jerk, u[2] * jerk]

    def _advance_stopping(self, dt: float, g: Gains) -> None:
        # retargeted in motion: come to a jerk-limited stop first, then plan from rest
        _stop_step(self.p, self.v, self.a, self.j, g.accel_xy, g.jerk_xy, dt)
        if self.at_rest():
            self.v = [0.0, 0.0, 0.0]
            self.a = [0.0, 0.0, 0.0]
            self.j = [0.0, 0.0, 0.0]
            self.set_target(self.target, g, self._speed_xy)

    def stopping_point(self, g: Gains, dt: float = 1.0 / 60.0) -> tuple[float, float, float]:
        """Where the path comes to rest if asked to stop now (the same braking it would fly)."""
        if self._plan is None and self.at_rest():
            return self.p[0], self.p[1], self.p[2]
        p, v, a, j = list(self.p), list(self.v), list(self.a), [0.0, 0.0, 0.0]
        for _ in range(int(20.0 / dt)):
            _stop_step(p, v, a, j, g.accel_xy, g.jerk_xy, dt)
            if abs(v[0]) + abs(v[1]) + abs(v[2]) < 0.05 and abs(a[0]) + abs(a[1]) + abs(a[2]) < 0.2:
                break
        return p[0], p[1], p[2]


def _stop_step(p: list[float], v: list[float], a: list[float], j: list[float],
               amax: float, jmax: float, dt: float) -> None:
    """One step of jerk-limited braking to zero velocity on each axis (ArduPilot's shape_vel_accel idea)."""
    kpa = jmax / amax
    for k in range(3):
        # square-root law on the velocity error: the acceleration reaches 0 just as the velocity does
        at = _clip(sqrt_controller(-v[k], kpa, jmax), -amax, amax)
        da = _clip(at - a[k], -jmax * dt, jmax * dt)
        j[k] = da / dt
        a[k] += da
        p[k] += v[k] * dt + 0.5 * a[k] * dt * dt
        v[k] += a[k] * dt


class Controller:
    """Turns a Setpoint and the estimated state into F450 stick inputs."""

    def __init__(self, gains: Gains) -> None:
        self.gains = gains
        self.path = Path()
        self.reset()

    def reset(self) -> None:
        """Clear integrators and the path (on arming, landing, idling)."""
        self.i_n = self.i_e = 0.0
        self.i_z = 0.0
        self.path.target = None
        self._active = False
        self.throttle = 0.0

    @property
    def active(self) -> bool:
        """True while flying a path (not idle, not disarmed)."""
        return self._active

    def update(self, sp: Setpoint, pos: list[float], vel: list[float], att: tuple[float, float, float],
               dt: float) -> tuple[float, float, float, float]:
        """One control step; returns (roll, pitch, yaw, throttle) stick inputs for the F450."""
        g = self.gains
        if sp.motors_off or sp.idle:
            self.reset()
            self.throttle = 0.0 if sp.motors_off else IDLE_THROTTLE
            return 0.0, 0.0, 0.0, self.throttle
        path = self.path
        if not self._active:
            path.reset(pos)
            self._active = True
        climb = sp.climb_rate
        if climb is not None:
            speed_xy = g.speed_xy if sp.speed_xy is None else min(sp.speed_xy, g.speed_xy)
            # vertical velocity mode (landing): the path only runs horizontally
            path.p[2], path.v[2], path.a[2], path.j[2] = pos[2], 0.0, 0.0, 0.0
            tgt = (sp.north, sp.east, pos[2])
            if path.target is None or abs(tgt[0] - path.target[0]) + abs(tgt[1] - path.target[1]) > 1e-6:
                path.set_target(tgt, g, speed_xy)
            else:
                path.target = tgt
            path.advance(dt, g, speed_xy)
        else:
            tgt = (sp.north, sp.east, sp.down)
            if path.target != tgt:
                path.set_target(tgt, g, g.speed_xy if sp.speed_xy is None else min(sp.speed_xy, g.speed_xy))
            if not path.reached:  # at rest on the target the reference stays where it is
                path.advance(dt, g, g.speed_xy if sp.speed_xy is None else min(sp.speed_xy, g.speed_xy))
        roll, pitch, yaw = att
        pp, pv, pa, pj = path.p, path.v, path.a, path.j
        jn, je = pj[0], pj[1]
        (pos_xy_p, vel_xy_p, vel_xy_i, pos_z_p, vel_z_p, vel_z_i, ang_rp_p, ang_yaw_p, hover, lead, amax, k,
         lo, hi) = g._loop or g.loop()  # the cached tuple without a call, once computed
        # --- horizontal: path + position/velocity feedback -> acceleration
        vn_c = pv[0] + pos_xy_p * (pp[0] - pos[0])
        ve_c = pv[1] + pos_xy_p * (pp[1] - pos[1])
        evn, eve = vn_c - vel[0], ve_c - vel[1]
        ilim = 4.0  # m/s/s: enough to hold against a 20 m/s wind
        i_n = self.i_n + vel_xy_i * evn * dt
        i_e = self.i_e + vel_xy_i * eve * dt
        # inline clamps: this runs at the control rate and a function call per clamp is measurable
        self.i_n = i_n = -ilim if i_n < -ilim else ilim if i_n > ilim else i_n
        self.i_e = i_e = -ilim if i_e < -ilim else ilim if i_e > ilim else i_e
        an = pa[0] + jn * lead + vel_xy_p * evn + i_n
        ae = pa[1] + je * lead + vel_xy_p * eve + i_e
        a = hypot(an, ae)
        if a > amax:
            an, ae = an * amax / a, ae * amax / a
        # --- acceleration -> lean angles (rotate into the heading frame)
        cy, sy = cos(yaw), sin(yaw)
        a_fwd = an * cy + ae * sy
        a_right = -an * sy + ae * cy
        pitch_c = -atan2(a_fwd, G)
        roll_c = atan2(a_right * cos(pitch_c), G)
        # lean-rate feedforward from the path's jerk (small-angle: d(lean)/dt = jerk / g)
        jf = jn * cy + je * sy
        jr = -jn * sy + je * cy
        q_ff, p_ff = -jf / G, jr / G
        # --- vertical: path + feedback -> acceleration -> throttle
        if climb is None:
            vd_c = pv[2] + pos_z_p * (pp[2] - pos[2])
            ad_ff = pa[2]
        else:
            vd_c = climb
            ad_ff = 0.0
        vd_c = lo if vd_c < lo else hi if vd_c > hi else vd_c
        evd = vd_c - vel[2]
        i_z = self.i_z + vel_z_i * evd * dt
        self.i_z = i_z = -3.0 if i_z < -3.0 else 3.0 if i_z > 3.0 else i_z
        ad = ad_ff + vel_z_p * evd + i_z  # desired downward acceleration
        tilt = cos(roll) * cos(pitch)
        thr = hover * (1.0 - ad / G) / (tilt if tilt > 0.5 else 0.5)
        thr = 0.05 if thr < 0.05 else 0.95 if thr > 0.95 else thr
        self.throttle = thr
        if sp.on_ground:
            self.i_n = self.i_e = 0.0
            return 0.0, 0.0, 0.0, thr
        # --- attitude -> body-rate requests (the F450's sticks), within the rate limit of its loop
        yaw_err = (sp.yaw - yaw + PI) % TWO_PI - PI
        roll_s = (p_ff + ang_rp_p * (roll_c - roll)) * k
        pitch_s = (q_ff + ang_rp_p * (pitch_c - pitch)) * k
        yaw_s = ang_yaw_p * yaw_err * k
        roll_s = -1.0 if roll_s < -1.0 else 1.0 if roll_s > 1.0 else roll_s
        pitch_s = -1.0 if pitch_s < -1.0 else 1.0 if pitch_s > 1.0 else pitch_s
        yaw_s = -1.0 if yaw_s < -1.0 else 1.0 if yaw_s > 1.0 else yaw_s
        return roll_s, pitch_s, yaw_s, thr

