"""Cascaded control: position -> velocity -> acceleration/attitude -> JSBSim's body-rate loop.

The outer loops run at the control rate (60 Hz by default) on the ESTIMATED state; their
output is the F450's stick inputs, which its own rate PIDs (240 Hz, inside JSBSim) track.
Horizontal position uses ArduPilot's square-root controller, so a long move cruises at the
speed limit and brakes at the acceleration limit, while a short one (the agent's 1 m move)
is a well-damped linear response.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightsim.f450 import STICK_RATE_GAIN

G = 9.80665


@dataclass
class Gains:
    """Controller gains and limits (the PSC_/ATC_/WPNAV_ parameters in SI units)."""

    pos_xy_p: float = 2.0
    vel_xy_p: float = 3.0
    vel_xy_i: float = 0.5
    pos_z_p: float = 1.5
    vel_z_p: float = 3.0
    vel_z_i: float = 1.0
    ang_rp_p: float = 6.0
    ang_yaw_p: float = 2.0
    hover_throttle: float = 0.412
    speed_xy: float = 5.0
    speed_up: float = 2.5
    speed_dn: float = 1.5
    accel_xy: float = 5.0
    angle_max: float = math.radians(30.0)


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


IDLE_THROTTLE = 0.08  # spins the props well below the ~0.41 hover point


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


class Controller:
    """Turns a Setpoint and the estimated state into F450 stick inputs."""

    def __init__(self, gains: Gains | None = None) -> None:
        self.gains = gains or Gains()
        self.reset()

    def reset(self) -> None:
        """Clear integrators (on arming, on landing)."""
        self.i_n = self.i_e = 0.0
        self.i_z = 0.0
        self.vel_cmd = (0.0, 0.0, 0.0)
        self.accel_cmd = (0.0, 0.0, 0.0)
        self.att_cmd = (0.0, 0.0, 0.0)
        self.throttle = 0.0

    def update(self, sp: Setpoint, pos: list[float], vel: list[float], att: tuple[float, float, float],
               dt: float) -> tuple[float, float, float, float]:
        """One control step; returns (roll, pitch, yaw, throttle) stick inputs for the F450."""
        g = self.gains
        if sp.motors_off:
            self.reset()
            return 0.0, 0.0, 0.0, 0.0
        if sp.idle:
            self.reset()
            self.throttle = IDLE_THROTTLE
            return 0.0, 0.0, 0.0, IDLE_THROTTLE
        roll, pitch, yaw = att
        # --- horizontal: position -> velocity (sqrt controller on the error vector)
        en = sp.north - pos[0]
        ee = sp.east - pos[1]
        dist = math.hypot(en, ee)
        vmax = g.speed_xy if sp.speed_xy is None else min(sp.speed_xy, g.speed_xy)
        if dist > 1e-6:
            vs = min(sqrt_controller(dist, g.pos_xy_p, g.accel_xy), vmax)
            vn_c, ve_c = vs * en / dist, vs * ee / dist
        else:
            vn_c = ve_c = 0.0
        # --- velocity -> acceleration (PI, integrator clamped so it cannot wind up in a long move)
        evn, eve = vn_c - vel[0], ve_c - vel[1]
        ilim = 2.0
        self.i_n = _clip(self.i_n + g.vel_xy_i * evn * dt, -ilim, ilim)
        self.i_e = _clip(self.i_e + g.vel_xy_i * eve * dt, -ilim, ilim)
        an = g.vel_xy_p * evn + self.i_n
        ae = g.vel_xy_p * eve + self.i_e
        amax = min(g.accel_xy * 2.0, G * math.tan(g.angle_max))
        a = math.hypot(an, ae)
        if a > amax:
            an, ae = an * amax / a, ae * amax / a
        # --- acceleration -> lean angles (rotate into the heading frame)
        cy, sy = math.cos(yaw), math.sin(yaw)
        a_fwd = an * cy + ae * sy
        a_right = -an * sy + ae * cy
        pitch_c = -math.atan2(a_fwd, G)
        roll_c = math.atan2(a_right * math.cos(pitch_c), G)
        # --- vertical: position -> climb rate -> acceleration -> throttle
        if sp.climb_rate is None:
            vd_c = sqrt_controller(sp.down - pos[2], g.pos_z_p, 3.0)
        else:
            vd_c = sp.climb_rate
        vd_c = _clip(vd_c, -g.speed_up, g.speed_dn)
        evd = vd_c - vel[2]
        self.i_z = _clip(self.i_z + g.vel_z_i * evd * dt, -3.0, 3.0)
        ad = g.vel_z_p * evd + self.i_z  # desired downward acceleration
        tilt = max(math.cos(roll) * math.cos(pitch), 0.5)
        thr = _clip(g.hover_throttle * (1.0 - ad / G) / tilt, 0.05, 0.95)
        # --- attitude -> body-rate requests (the F450's sticks), with the rate limit of its loop
        k = 1.0 / STICK_RATE_GAIN
        yaw_err = (sp.yaw - yaw + math.pi) % (2.0 * math.pi) - math.pi
        roll_s = _clip(g.ang_rp_p * (roll_c - roll) * k, -1.0, 1.0)
        pitch_s = _clip(g.ang_rp_p * (pitch_c - pitch) * k, -1.0, 1.0)
        yaw_s = _clip(g.ang_yaw_p * yaw_err * k, -1.0, 1.0)
        if sp.on_ground:
            self.i_n = self.i_e = 0.0
            roll_s = pitch_s = yaw_s = 0.0
        self.vel_cmd = (vn_c, ve_c, vd_c)
        self.accel_cmd = (an, ae, ad)
        self.att_cmd = (roll_c, pitch_c, sp.yaw)
        self.throttle = thr
        return roll_s, pitch_s, yaw_s, thr
