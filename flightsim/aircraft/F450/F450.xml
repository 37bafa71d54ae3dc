<?xml version="1.0" ?>
<!--
  xdrone's copy of F450.xml.
  From the JSBSim project's F450 quadcopter (https://github.com/JSBSim-Team/jsbsim,
  aircraft/F450, as shipped in the jsbsim 1.3.3 Python package), Copyright the JSBSim
  developers, distributed under the GNU Lesser General Public License 2.1 or later (LGPL);
  see jsbsim's LICENSE.txt. Changed by this project: the landing gear (Gear.xml) is a multirotor's skids, not wheels.
-->
<fdm_config name="F450" release="ALPHA" version="3.0">
    <fileheader/>

    <metrics file="Metrics.xml"/>

    <mass_balance file="Mass.xml"/>

    <ground_reactions file="Gear.xml"/>

    <propulsion file="Propulsion.xml"/>

    <system file="Effectors.xml"/>

    <flight_control file="FlightControl.xml"/>

    <system file="SensorImu.xml"/>
    <system file="SensorBaro.xml"/>
    <system file="SensorGps.xml"/>

    <aerodynamics file="Aero.xml"/>

</fdm_config>
