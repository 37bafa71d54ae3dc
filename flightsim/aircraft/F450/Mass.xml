<?xml version="1.0" ?>
<!--
  xdrone's copy of Mass.xml.
  From the JSBSim project's F450 quadcopter (https://github.com/JSBSim-Team/jsbsim,
  aircraft/F450, as shipped in the jsbsim 1.3.3 Python package), Copyright the JSBSim
  developers, distributed under the GNU Lesser General Public License 2.1 or later (LGPL);
  see jsbsim's LICENSE.txt. Unchanged.
-->
<mass_balance>
  <emptywt unit="KG">1.4</emptywt>
  <location name="CG" unit="M">
    <x>0.0</x>
    <y>0.0</y>
    <z>0.0</z>
  </location>
  <ixx unit="KG*M2">0.0190</ixx>
  <iyy unit="KG*M2">0.0190</iyy>
  <izz unit="KG*M2">0.0252</izz>
  <ixy unit="KG*M2">0.0</ixy>
  <ixz unit="KG*M2">0.0</ixz>
  <iyz unit="KG*M2">0.0</iyz>
</mass_balance>

