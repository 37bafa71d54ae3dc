"""The failsafes ArduCopter users expect, tested as ArduPilot's autotest tests them.

Each flight is `xdrone vehicle --speedup max` flown over real UDP by pymavlink (faults_support.Autotest):
BatteryFailsafe's two-stage subtest (low -> RTL, critical -> LAND, with BATTERY_STATUS.charge_state),
a GPS dropout ridden through on the IMU and one long enough for the EKF failsafe to land, and
GCSFailsafe's heartbeat loss. The battery's drain model is checked in-process against JSBSim's motors.
"""

from __future__ import annotations

import math
import re

import pytest
from pymavlink import mavutil

from autopilot.estimator import DEAD_RECKON_S
from autopilot.sitl.battery import AVIONICS_A, MOTOR_V, Battery, resting_voltage
from faults_support import MODES, Autotest
from flight_support import airborne, ready

M = mavutil.mavlink
BATTERY_TEXT = re.compile(r"^Battery 1 is (low|critical) \d+\.\d\dV used \d+ mAh$")


@pytest.fixture
def flight():
    at = Autotest()
    try:
        yield at
    finally:
        at.close()


@pytest.mark.slow
def test_battery_two_stage_failsafe_rtl_then_land(flight):
    """autotest BatteryFailsafe, "Two stage battery failsafe test with RTL and Land"."""
    at = flight
    assert at.wait_message("BATTERY_STATUS").charge_state == M.MAV_BATTERY_CHARGE_STATE_OK
    # a 3 s timer (ArduPilot's default is 10 s): at --speedup max the client sees the RTL a few simulated seconds
    # late, and with 10 s more below BATT_CRT_VOLT the RTL could reach home before the critical stage
    at.set_param("BATT_LOW_TIMER", 3)
    at.takeoff(5.0)
    at.goto(30.0, 30.0, -5.0)  # move away from home
    at.set_param("SIM_BATT_VOLTAGE", 14.8)  # a pack at ~12 %: below BATT_LOW_VOLT 14.6 under load
    low = at.wait_text("Battery 1 is low")
    assert BATTERY_TEXT.match(low), low
    status = at.wait_message("BATTERY_STATUS", lambda m: m.charge_state != M.MAV_BATTERY_CHARGE_STATE_OK)
    assert status.charge_state == M.MAV_BATTERY_CHARGE_STATE_LOW
    assert status.voltages[0] < 14600 and status.current_consumed > 0
    sys_status = at.wait_message("SYS_STATUS")
    assert sys_status.voltage_battery < 14600
    assert not sys_status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_BATTERY
    at.wait_mode("RTL")
    # Critical (BATT_CRT_VOLT 14.2) on the way home: set while the clock is held, or under load the RTL
    # could fly most of its 20-odd simulated seconds home before the client's PARAM_SET arrives.
    at.hold()
    try:
        at.set_param("SIM_BATT_VOLTAGE", 14.2)
    finally:
        at.release()
    crit = at.wait_text("Battery 1 is critical")
    assert BATTERY_TEXT.match(crit), crit
    at.wait_message("BATTERY_STATUS", lambda m: m.charge_state == M.MAV_BATTERY_CHARGE_STATE_CRITICAL)
    at.wait_mode("LAND")
    switched = at.position()  # where the client first saw LAND: the RTL's path home stops about here
    at.wait_disarmed()
    n, e, d = at.position()
    assert abs(d) < 0.3 and (n, e) != pytest.approx((0.0, 0.0), abs=2.0)  # landed on the way, not at home
    assert math.hypot(n - switched[0], e - switched[1]) < 3.0, (switched, (n, e))  # landed where it was
    # the failsafe holds until a reboot, as ArduPilot's: arming is refused with a reason
    at.change_mode("GUIDED")
    ack = at.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result != M.MAV_RESULT_ACCEPTED
    at.wait_text("PreArm: Battery failsafe")


@pytest.mark.slow
def test_gps_dropout_ridden_through_then_ekf_failsafe_lands(flight):
    """A short SIM_GPS_DISABLE is ridden through on the IMU; a long one lands ("EKF Failsafe")."""
    at = flight
    at.takeoff(5.0)
    at.goto(25.0, 22.0, -5.0)
    # short dropout: the fix and the absolute-position flags go, the flight goes on
    at.set_param("SIM_GPS_DISABLE", 1)
    lost = at.wait_message("GPS_RAW_INT", lambda m: m.fix_type < M.GPS_FIX_TYPE_3D_FIX).time_usec
    ekf = at.wait_message("EKF_STATUS_REPORT", lambda m: not m.flags & M.EKF_POS_HORIZ_ABS)
    assert ekf.flags & M.EKF_POS_HORIZ_REL and ekf.flags & M.EKF_VELOCITY_HORIZ  # dead reckoning
    at.set_param("SIM_GPS_DISABLE", 0)  # at once: at max speed a wall-clock stall of the client is simulated seconds
    back = at.wait_message("GPS_RAW_INT", lambda m: m.fix_type >= M.GPS_FIX_TYPE_3D_FIX).time_usec
    assert (back - lost) / 1e6 < DEAD_RECKON_S - 1.0, "the client stalled: the outage was not a short one"
    at.wait_message("EKF_STATUS_REPORT", lambda m: m.flags & M.EKF_POS_HORIZ_ABS)
    assert at.mode == MODES["GUIDED"] and not any("EKF" in t for t in at.texts)
    at.goto(22.0, 25.0, -5.0)  # still obeys
    # long dropout: the estimator gives the position up after DEAD_RECKON_S, the EKF failsafe lands
    since = len(at.texts)
    fixes = [at.sim_ms]  # times (ms) of samples that still had the fix: the loss came after the last one

    def lost_fix(m) -> bool:
        if m.fix_type >= M.GPS_FIX_TYPE_3D_FIX:
            fixes.append(m.time_usec / 1000.0)
            return False
        return True

    at.set_param("SIM_GPS_DISABLE", 1)
    t0 = at.wait_message("GPS_RAW_INT", lost_fix).time_usec / 1000.0
    at.wait_text("EKF variance", since=since)
    at.wait_text("EKF Failsafe: changed to LAND Mode", since=since)
    seen = at.sim_ms  # the client's clock when the text came: at or before the text's instant
    after = at.wait_message("GPS_RAW_INT", lambda m: m.time_usec / 1000.0 > seen).time_usec / 1000.0
    # 1 s of failed checks after DEAD_RECKON_S. At --speedup max the client sees telemetry paced in wall-clock
    # time, so its samples are simulated tenths (or more) apart: the loss lies between the last fix and t0, and
    # the text between `seen` and `after`; the bounds widen by exactly those gaps.
    measured = (seen - t0) / 1000.0
    slack = (t0 - fixes[-1] + after - seen) / 1000.0
    print(f"EKF failsafe {measured:.2f}-{measured + slack:.2f} s after the fix was lost")
    assert DEAD_RECKON_S - 0.5 < measured + slack and measured < DEAD_RECKON_S + 2.5, (measured, slack)
    at.wait_message("EKF_STATUS_REPORT", lambda m: m.flags & M.EKF_CONST_POS_MODE)
    at.wait_mode("LAND")
    at.wait_disarmed()
    # on the ground by the vehicle's own landed state and by the simulation's truth; the estimate's height drifts
    # on the barometer alone once the fix is gone (0.34 m seen), so it is no measure of having landed
    landed = at.wait_message("EXTENDED_SYS_STATE")
    assert landed.landed_state == M.MAV_LANDED_STATE_ON_GROUND
    at.watch_truth()
    # SIM_STATE's height is from home's altitude, which the GPS set at arming to within its noise (0.30 m seen)
    assert abs(at.truth[2]) < 0.5, at.truth


@pytest.mark.slow
def test_gcs_heartbeat_loss_brakes_and_clears(flight):
    """autotest GCSFailsafe: heartbeats stop -> the failsafe's action; they return -> "GCS Failsafe Cleared"."""
    at = flight
    at.set_param("FS_GCS_TIMEOUT", 2)
    at.set_param("FS_GCS_HOLD", 120)  # hold in BRAKE rather than land, to see the failsafe clear
    at.takeoff(3.0)
    at.heartbeats = False
    at.wait_text("GCS Failsafe: heartbeat lost, BRAKE then LAND", timeout=15)
    at.wait_mode("BRAKE")
    assert at.wait_message("HEARTBEAT").system_status == M.MAV_STATE_CRITICAL
    at.heartbeats = True
    at.wait_text("GCS Failsafe Cleared")
    at.change_mode("GUIDED")
    at.goto(21.0, 20.0, -3.0)


def test_the_pack_drains_with_the_current_the_motors_draw():
    """In-process: the battery's current is JSBSim's motors' (duty x motor current), and mAh integrate it."""
    v = airborne(5.0)
    b = v.battery
    fdm = v.sim.model.fdm
    v.run_for(5.0)
    duty = sum(fdm[f"fcs/throttle-pos-norm[{i}]"] * fdm[f"propulsion/engine[{i}]/current-amperes"] for i in range(4))
    resting = resting_voltage(b.pack_charge_pct)
    expected = AVIONICS_A + MOTOR_V * duty / (resting - b.resistance_ohm * b.current_a)
    assert b.current_a == pytest.approx(expected, rel=0.1)
    assert 8.0 < b.current_a < 16.0  # a 1.4 kg F450 hovers on about 12 A
    assert b.voltage_v == pytest.approx(resting - b.resistance_ohm * b.current_a, abs=0.01)  # the sag
    used0, t0 = b.consumed_mah, v.time_s
    amps = []
    for _ in range(100):
        v.run_for(0.1)
        amps.append(b.current_a)
    assert b.consumed_mah - used0 == pytest.approx(sum(amps) / len(amps) * (v.time_s - t0) / 3.6, rel=0.05)
    assert b.pack_charge_pct < 100.0 and b.remaining_pct < 100.0


def test_sim_batt_parameters_reinitialise_the_pack_as_in_ardupilot_sitl():
    v = ready()
    b = v.battery
    assert b.voltage_v == pytest.approx(16.8, abs=0.05) and b.current_a == pytest.approx(AVIONICS_A, abs=1e-3)
    v.params.set("SIM_BATT_VOLTAGE", 15.2)
    assert b.voltage_v == pytest.approx(15.2, abs=0.05) and 35.0 < b.pack_charge_pct < 45.0  # 3.80 V a cell
    used = b.consumed_mah
    v.params.set("WPNAV_SPEED", 400)  # any other set leaves the pack alone
    assert b.voltage_v == pytest.approx(15.2, abs=0.05) and b.consumed_mah == used
    v.params.set("SIM_BATT_CAP_AH", 0)  # unlimited: constant SIM_BATT_VOLTAGE
    v.run_for(5.0)
    assert b.voltage_v == 15.2
    assert Battery().voltage_v == pytest.approx(16.8)


def test_battery_failsafe_by_capacity_and_on_the_ground():
    """BATT_LOW_MAH triggers without a voltage timer; armed on the ground, a failsafe disarms (ArduCopter)."""
    v = ready()
    assert v.arm().ok
    v.params.set("BATT_LOW_MAH", 3300)  # less than the whole pack is left
    v.run_for(0.5)
    texts = [t for _, _, t in v.statustext_log]
    assert any(BATTERY_TEXT.match(t) and "low" in t for t in texts) and "Disarming: battery failsafe" in texts
    assert not v.armed and v.battery_charge_state == 2 and v.in_failsafe
    assert "PreArm: Battery failsafe" in v.prearm_failures()


def test_inverted_battery_thresholds_refuse_to_arm():
    v = ready()
    v.params.set("BATT_CRT_VOLT", 14.6)
    assert "PreArm: Battery 1 voltage failsafe critical >= low" in v.prearm_failures()
    assert not v.arm().ok


def test_battery_failsafe_report_only_keeps_flying():
    v = airborne(3.0)
    v.params.set_many({"BATT_FS_LOW_ACT": 0, "SIM_BATT_VOLTAGE": 14.8})
    v.run_for(15.0)
    assert v.battery_charge_state == 2 and v.mode_name == "GUIDED" and v.armed
