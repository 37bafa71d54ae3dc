<?xml version="1.0" ?>
<!--
  xdrone's copy of FlightControl.xml.
  From the JSBSim project's F450 quadcopter (https://github.com/JSBSim-Team/jsbsim,
  aircraft/F450, as shipped in the jsbsim 1.3.3 Python package), Copyright the JSBSim
  developers, distributed under the GNU Lesser General Public License 2.1 or later (LGPL);
  see jsbsim's LICENSE.txt.
  Changed (xdrone): an "Attitude" channel ahead of the pilot inputs. With fcs/attitude-engage = 1 the
  roll and pitch rate requests come from a lean-angle loop here, at the model's rate (240 Hz), instead of
  from the aileron/elevator sticks: rate = clip(ff + kp * (target - attitude), +-0.75 rad/s), where the
  autopilot sets fcs/roll-target-rad, fcs/pitch-target-rad, the rate feedforwards fcs/roll-rate-ff-rps and
  fcs/pitch-rate-ff-rps, and kp (fcs/attitude-kp, ATC_ANG_RLL_P). ArduCopter runs its attitude controller
  at the loop rate too; a Python step between JSBSim ticks at 240 Hz would cost more than the physics.
  With fcs/attitude-engage = 0 (the default) the model flies exactly as JSBSim's own.
-->
<flight_control name="FCS: quad-copter">
  <property value="0.0">fcs/attitude-engage</property>
  <property value="0.0">fcs/roll-target-rad</property>
  <property value="0.0">fcs/pitch-target-rad</property>
  <property value="0.0">fcs/roll-rate-ff-rps</property>
  <property value="0.0">fcs/pitch-rate-ff-rps</property>
  <property value="6.0">fcs/attitude-kp</property>

  <channel name="Attitude">
    <summer name="fcs/errPhiAtt_rad">
      <input>fcs/roll-target-rad</input>
      <input>-attitude/phi-rad</input>
    </summer>
    <pure_gain name="fcs/angRoll_rps">
      <input>fcs/errPhiAtt_rad</input>
      <gain>fcs/attitude-kp</gain>
    </pure_gain>
    <summer name="fcs/attRoll_rps">
      <input>fcs/angRoll_rps</input>
      <input>fcs/roll-rate-ff-rps</input>
    </summer>
    <pure_gain name="fcs/attRoll_norm">
      <input>fcs/attRoll_rps</input>
      <gain>1.3333333333333333</gain>
      <clipto>
        <min>-1.0</min>
        <max>1.0</max>
      </clipto>
    </pure_gain>
    <switch name="fcs/rollStick_norm">
      <default value="fcs/aileron-cmd-norm"/>
      <test value="fcs/attRoll_norm">
        fcs/attitude-engage GE 0.5
      </test>
    </switch>

    <summer name="fcs/errThetaAtt_rad">
      <input>fcs/pitch-target-rad</input>
      <input>-attitude/theta-rad</input>
    </summer>
    <pure_gain name="fcs/angPitch_rps">
      <input>fcs/errThetaAtt_rad</input>
      <gain>fcs/attitude-kp</gain>
    </pure_gain>
    <summer name="fcs/attPitch_rps">
      <input>fcs/angPitch_rps</input>
      <input>fcs/pitch-rate-ff-rps</input>
    </summer>
    <pure_gain name="fcs/attPitch_norm">
      <input>fcs/attPitch_rps</input>
      <gain>1.3333333333333333</gain>
      <clipto>
        <min>-1.0</min>
        <max>1.0</max>
      </clipto>
    </pure_gain>
    <switch name="fcs/pitchStick_norm">
      <default value="fcs/elevator-cmd-norm"/>
      <test value="fcs/attPitch_norm">
        fcs/attitude-engage GE 0.5
      </test>
    </switch>
  </channel>

  <channel name="Pilot_Inputs">
    <summer name="pilotRoll_norm">
      <input>fcs/rollStick_norm</input>
      <input>fcs/roll-trim-cmd-norm</input>
      <clipto>
        <min>-1.0</min>
        <max>1.0</max>
      </clipto>
      <output>fcs/pilotRoll_norm</output>
    </summer>
    <summer name="pilotPitch_norm">
      <input>fcs/pitchStick_norm</input>
      <input>fcs/pitch-trim-cmd-norm</input>
      <clipto>
        <min>-1.0</min>
        <max>1.0</max>
      </clipto>
      <output>fcs/pilotPitch_norm</output>
    </summer>
    <summer name="pilotYaw_norm">
      <input>fcs/rudder-cmd-norm</input>
      <input>fcs/yaw-trim-cmd-norm</input>
      <clipto>
        <min>-1.0</min>
        <max>1.0</max>
      </clipto>
      <output>fcs/pilotYaw_norm</output>
    </summer>

    <pure_gain name="refPhi_rad">
      <input>fcs/pilotRoll_norm</input>
      <gain>0.75</gain>
      <!-- <output>fcs/refPhi_rad</output> -->
      <output>fcs/refRoll_rps</output>
    </pure_gain>
    <pure_gain name="refTheta_rad">
      <input>fcs/pilotPitch_norm</input>
      <gain>0.75</gain>
      <!-- <output>fcs/refTheta_rad</output> -->
      <output>fcs/refPitch_rps</output>
    </pure_gain>
    <pure_gain name="refYaw_rps">
      <input>fcs/pilotYaw_norm</input>
      <gain>0.75</gain>
      <output>fcs/refYaw_rps</output>
    </pure_gain>
  </channel>

  <property value="0.0"> fcs/ScasEngage </property>
  <property>fcs/refPhi_rad</property>
  <property>fcs/refTheta_rad</property>

  <!-- <channel name="InnerLoop-Attitude">
    <summer>
      <input>fcs/refPhi_rad</input>
      <input>-attitude/phi-rad</input>
      <output>fcs/errPhi_rad</output>
    </summer>

    <pure_gain>
      <input>fcs/errPhi_rad</input>
      <gain>fcs/ScasEngage</gain>
      <output>fcs/errPhi_rad</output>
    </pure_gain>

    <pid name="fcs/refRoll_rps">
      <input>fcs/errPhi_rad</input>
      <kp>0.500</kp>
      <ki>0.000</ki>
      <kd>0.000</kd>
    </pid>

    <summer>
      <input>fcs/refTheta_rad</input>
      <input>-attitude/theta-rad</input>
      <output>fcs/errTheta_rad</output>
    </summer>

    <pure_gain>
      <input>fcs/errTheta_rad</input>
      <gain>fcs/ScasEngage</gain>
      <output>fcs/errTheta_rad</output>
    </pure_gain>

    <pid name="fcs/refPitch_rps">
      <input>fcs/errTheta_rad</input>
      <kp>0.500</kp>
      <ki>0.000</ki>
      <kd>0.000</kd>
    </pid>
  </channel> -->

  <channel name="InnerLoop-Rates">
    <summer>
      <input>fcs/refRoll_rps</input>
      <input>-velocities/pi-rad_sec</input>
      <!-- <input>-sensor/imu/gyroX_rps</input> -->
      <output>fcs/errRoll_rps</output>
    </summer>

    <pure_gain>
      <input>fcs/errRoll_rps</input>
      <gain>fcs/ScasEngage</gain>
      <output>fcs/errRoll_rps</output>
    </pure_gain>

    <pid name="fcs/cmdRoll_rps">
      <input>fcs/errRoll_rps</input>
      <kp>0.150</kp>
      <ki>0.050</ki>
      <kd>0.003</kd>
    </pid>

    <summer>
      <input>fcs/refPitch_rps</input>
      <input>-velocities/qi-rad_sec</input>
      <!-- <input>-sensor/imu/gyroY_rps</input> -->
      <output>fcs/errPitch_rps</output>
    </summer>

    <pure_gain>
      <input>fcs/errPitch_rps</input>
      <gain>fcs/ScasEngage</gain>
      <output>fcs/errPitch_rps</output>
    </pure_gain>

    <pid name="fcs/cmdPitch_rps">
      <input>fcs/errPitch_rps</input>
      <kp>0.150</kp>
      <ki>0.050</ki>
      <kd>0.003</kd>
    </pid>

    <summer>
      <input>fcs/refYaw_rps</input>
      <!-- <input>-velocities/ri-rad_sec</input> -->
      <input>-sensor/imu/gyroZ_rps</input>
      <output>fcs/errYaw_rps</output>
    </summer>

    <pure_gain>
      <input>fcs/errYaw_rps</input>
      <gain>fcs/ScasEngage</gain>
      <output>fcs/errYaw_rps</output>
    </pure_gain>

    <pid name="fcs/cmdYaw_rps">
      <input>fcs/errYaw_rps</input>
      <kp>0.300</kp>
      <ki>0.100</ki>
      <kd>0.000</kd>
    </pid>
  </channel>

  <channel name="Control Mixer">
    <pure_gain name="cmdHeave_mps_2_FR">
      <input>fcs/throttle-cmd-norm</input>
      <gain>1.0</gain>
      <output>fcs/cmdHeave_nd_2_FR</output>
    </pure_gain>
    <pure_gain name="cmdRoll_rps_2_FR">
      <input>fcs/cmdRoll_rps</input>
      <gain>-1.0</gain>
      <output>fcs/cmdRoll_rps_2_FR</output>
    </pure_gain>
    <pure_gain name="cmdPitch_rps_2_FR">
      <input>fcs/cmdPitch_rps</input>
      <gain>1.0</gain>
      <output>fcs/cmdPitch_rps_2_FR</output>
    </pure_gain>
    <pure_gain name="cmdYaw_rps_2_FR">
      <input>fcs/cmdYaw_rps</input>
      <gain>1.0</gain>
      <output>fcs/cmdYaw_rps_2_FR</output>
    </pure_gain>
    <summer name="cmdFR_nd">
      <input>fcs/cmdHeave_nd_2_FR</input>
      <input>fcs/cmdRoll_rps_2_FR</input>
      <input>fcs/cmdPitch_rps_2_FR</input>
      <input>fcs/cmdYaw_rps_2_FR</input>
      <output>fcs/cmdFR_nd</output>
    </summer>

    <pure_gain name="cmdHeave_mps_2_AL">
      <input>fcs/throttle-cmd-norm</input>
      <gain>1.0</gain>
      <output>fcs/cmdHeave_nd_2_AL</output>
    </pure_gain>
    <pure_gain name="cmdRoll_rps_2_AL">
      <input>fcs/cmdRoll_rps</input>
      <gain>1.0</gain>
      <output>fcs/cmdRoll_rps_2_AL</output>
    </pure_gain>
    <pure_gain name="cmdPitch_rps_2_AL">
      <input>fcs/cmdPitch_rps</input>
      <gain>-1.0</gain>
      <output>fcs/cmdPitch_rps_2_AL</output>
    </pure_gain>
    <pure_gain name="cmdYaw_rps_2_AL">
      <input>fcs/cmdYaw_rps</input>
      <gain>1.0</gain>
      <output>fcs/cmdYaw_rps_2_AL</output>
    </pure_gain>
    <summer name="cmdAL_nd">
      <input>fcs/cmdHeave_nd_2_AL</input>
      <input>fcs/cmdRoll_rps_2_AL</input>
      <input>fcs/cmdPitch_rps_2_AL</input>
      <input>fcs/cmdYaw_rps_2_AL</input>
      <output>fcs/cmdAL_nd</output>
    </summer>

    <pure_gain name="cmdHeave_mps_2_FL">
      <input>fcs/throttle-cmd-norm</input>
      <gain>1.0</gain>
      <output>fcs/cmdHeave_nd_2_FL</output>
    </pure_gain>
    <pure_gain name="cmdRoll_rps_2_FL">
      <input>fcs/cmdRoll_rps</input>
      <gain>1.0</gain>
      <output>fcs/cmdRoll_rps_2_FL</output>
    </pure_gain>
    <pure_gain name="cmdPitch_rps_2_FL">
      <input>fcs/cmdPitch_rps</input>
      <gain>1.0</gain>
      <output>fcs/cmdPitch_rps_2_FL</output>
    </pure_gain>
    <pure_gain name="cmdYaw_rps_2_FL">
      <input>fcs/cmdYaw_rps</input>
      <gain>-1.0</gain>
      <output>fcs/cmdYaw_rps_2_FL</output>
    </pure_gain>
    <summer name="cmdFL_nd">
      <input>fcs/cmdHeave_nd_2_FL</input>
      <input>fcs/cmdRoll_rps_2_FL</input>
      <input>fcs/cmdPitch_rps_2_FL</input>
      <input>fcs/cmdYaw_rps_2_FL</input>
      <output>fcs/cmdFL_nd</output>
    </summer>

    <pure_gain name="cmdHeave_mps_2_AR">
      <input>fcs/throttle-cmd-norm</input>
      <gain>1.0</gain>
      <output>fcs/cmdHeave_nd_2_AR</output>
    </pure_gain>
    <pure_gain name="cmdRoll_rps_2_AR">
      <input>fcs/cmdRoll_rps</input>
      <gain>-1.0</gain>
      <output>fcs/cmdRoll_rps_2_AR</output>
    </pure_gain>
    <pure_gain name="cmdPitch_rps_2_AR">
      <input>fcs/cmdPitch_rps</input>
      <gain>-1.0</gain>
      <output>fcs/cmdPitch_rps_2_AR</output>
    </pure_gain>
    <pure_gain name="cmdYaw_rps_2_AR">
      <input>fcs/cmdYaw_rps</input>
      <gain>-1.0</gain>
      <output>fcs/cmdYaw_rps_2_AR</output>
    </pure_gain>
    <summer name="cmdAR_nd">
      <input>fcs/cmdHeave_nd_2_AR</input>
      <input>fcs/cmdRoll_rps_2_AR</input>
      <input>fcs/cmdPitch_rps_2_AR</input>
      <input>fcs/cmdYaw_rps_2_AR</input>
      <output>fcs/cmdAR_nd</output>
    </summer>
  </channel>

  <property value="0.0">fcs/cmdFR_ext_nd</property>
  <property value="0.0">fcs/cmdAL_ext_nd</property>
  <property value="0.0">fcs/cmdFL_ext_nd</property>
  <property value="0.0">fcs/cmdAR_ext_nd</property>

  <channel name="External Input Summations">
    <summer>
      <input>fcs/cmdFR_nd</input>
      <input>fcs/cmdFR_ext_nd</input>
      <output>fcs/cmdEscFR_nd</output>
    </summer>
    <summer>
      <input>fcs/cmdAL_nd</input>
      <input>fcs/cmdAL_ext_nd</input>
      <output>fcs/cmdEscAL_nd</output>
    </summer>
    <summer>
      <input>fcs/cmdFL_nd</input>
      <input>fcs/cmdFL_ext_nd</input>
      <output>fcs/cmdEscFL_nd</output>
    </summer>
    <summer>
      <input>fcs/cmdAR_nd</input>
      <input>fcs/cmdAR_ext_nd</input>
      <output>fcs/cmdEscAR_nd</output>
    </summer>
  </channel>
</flight_control>
