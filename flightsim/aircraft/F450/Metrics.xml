<?xml version="1.0" ?>
<!--
  xdrone's copy of Metrics.xml.
  From the JSBSim project's F450 quadcopter (https://github.com/JSBSim-Team/jsbsim,
  aircraft/F450, as shipped in the jsbsim 1.3.3 Python package), Copyright the JSBSim
  developers, distributed under the GNU Lesser General Public License 2.1 or later (LGPL);
  see jsbsim's LICENSE.txt. Unchanged.
-->
<metrics>
    <wingarea unit="M2">0.016129</wingarea>
    <wingspan unit="M">0.127</wingspan>
    <chord unit="M">0.127</chord>
    <location name="AERORP" unit="M">
        <x>0.0</x>
        <y>0.0</y>
        <z>0.0</z>
    </location>

    <location name="EYEPOINT" unit="M">
        <x>0.0</x>
        <y>0.0</y>
        <z>0.0</z>
    </location>

    <location name="VRP" unit="M">
        <x>0.0</x>
        <y>0.0</y>
        <z>0.0</z>
    </location>
</metrics>

