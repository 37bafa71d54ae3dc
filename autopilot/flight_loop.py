"""The tick scheduler: physics every tick, the sensor -> estimator -> mode -> controller loop at the control rate,
range, find, fence, failsafe and auto-disarm checks at SLOW_RATE_HZ (ArduCopter's scheduler table, in three rows)."""

from __future__ import annotations

from autopilot.control import Controller
from autopilot.estimator import Estimator
from autopilot.hal import Aircraft
from autopilot.mav_enums import GPS_FIX_3D
from autopilot.modes.switch import ModeSwitch
from autopilot.safety.reactions import Safety
from autopilot.state import FlightState

SLOW_RATE_HZ = 10.0
"""Rate of the range sensor, find detection, fence-breach and failsafe checks (simulated)."""
TAKEOFF_DETECT_M = 0.3
"""Airborne once the estimate is this high with the motors driving (ArduCopter's land detector, inverted)."""


def control_rates(physics_rate_hz: float) -> tuple[float, ...]:
    """The control rates, ascending, that step the physics in whole ticks and the SLOW_RATE_HZ checks in whole steps."""
    n = int(round(physics_rate_hz))
    return tuple(float(n // d) for d in range(n, 0, -1) if n % d == 0 and (n // d) % SLOW_RATE_HZ == 0)


def control_ticks(physics_rate_hz: float, control_rate_hz: float) -> int:
    """Physics ticks per control step."""
    return max(1, int(round(physics_rate_hz / control_rate_hz)))


class FlightLoop:
    """Advances one vehicle in simulated time."""

    def __init__(self, aircraft: Aircraft, state: FlightState, estimator: Estimator, controller: Controller,
                 modes: ModeSwitch, safety: Safety, home_alt_msl: float, physics_rate_hz: float,
                 control_rate_hz: float) -> None:
        self.aircraft = aircraft
        self.state = state
        self.estimator = estimator
        self.controller = controller
        self.modes = modes
        self.safety = safety
        self.home_alt_msl = home_alt_msl
        self.dt = aircraft.dt
        self.ctrl_div = control_ticks(physics_rate_hz, control_rate_hz)
        self.ctrl_dt = self.ctrl_div * self.dt
        self.slow_div = max(1, int(round(control_rate_hz / SLOW_RATE_HZ)))
        self.slow_dt = self.slow_div * self.ctrl_dt
        self._slow_count = 0
        self.tick = 0

    @property
    def time_s(self) -> float:
        """Simulation seconds since boot."""
        return self.tick * self.dt

    def step(self) -> None:
        """One physics tick; the estimator/controller run on every control-rate boundary."""
        self.aircraft.run(1)
        self.tick += 1
        if self.tick % self.ctrl_div == 0:
            self._control_step()

    def run_for(self, seconds: float) -> None:
        """Advance the simulation by `seconds` (rounded to whole ticks)."""
        run = self.aircraft.run
        div = self.ctrl_div
        tick = self.tick
        end = tick + int(round(seconds / self.dt))
        # whole control periods in one call: the per-tick Python cost is just the physics
        while tick < end:
            k = div - tick % div
            if k > end - tick:
                k = end - tick
            run(k)
            tick += k
            self.tick = tick
            if tick % div == 0:
                self._control_step()

    def _control_step(self) -> None:
        dt = self.ctrl_dt
        ac, st, est = self.aircraft, self.state, self.estimator
        att, gyro, f = ac.read_imu()
        st.est_att, st.gyro = att, gyro
        est.predict_imu(f, att, dt)
        t = self.tick * self.dt
        if ac.gps_due(t):
            r, baro_alt = ac.sample_gps(t)
            if r.fix_type >= GPS_FIX_3D:
                est.update_gps(r.north, r.east, r.vn, r.ve, r.vd, self.home_alt_msl - baro_alt)
            else:
                est.update_baro(self.home_alt_msl - baro_alt)
        self._slow_count += 1
        if self._slow_count >= self.slow_div:
            self._slow_count = 0
            self._slow_step()
        # published after the slow checks, which so see this step's prediction without its GPS correction:
        # kept that way so that runs stay bit-identical
        st.est_pos = est.pos
        st.est_vel = est.vel
        # mode -> setpoint -> controller -> sticks
        self.modes.current.update(dt)
        sp = st.sp
        sp.on_ground = st.landed
        st.sticks = sticks = self.controller.update(sp, st.est_pos, st.est_vel, att, dt)
        ac.actuate(sticks, st.armed, dt)
        # takeoff detection: airborne once clearly above the ground with the motors driving
        if st.landed and st.armed and -st.est_pos[2] > TAKEOFF_DETECT_M and not sp.idle:
            st.landed = False

    def _slow_step(self) -> None:
        """Work at SLOW_RATE_HZ: range and find, landing after a forced disarm, fence, failsafe, auto-disarm."""
        st = self.state
        self.aircraft.sense_mailbox()
        if not st.armed and not st.landed and self.aircraft.on_ground():
            st.landed = True  # disarmed in the air (forced): down once the gear carries it
        self.safety.check()
        # ArduCopter checks auto-disarm at 10 Hz too (its scheduler's arm_motors_check); seconds count as well
        self.safety.auto_disarm(self.slow_dt)
