<?xml version="1.0" ?>
<!--
  xdrone's copy of Gear.xml.
  From the JSBSim project's F450 quadcopter (https://github.com/JSBSim-Team/jsbsim,
  aircraft/F450, as shipped in the jsbsim 1.3.3 Python package), Copyright the JSBSim
  developers, distributed under the GNU Lesser General Public License 2.1 or later (LGPL);
  see jsbsim's LICENSE.txt. Changed by this project: see the comment below.
-->
<!--
  Skids, not wheels. JSBSim's original has three BOGEY contacts (wheels) whose rolling friction
  along the body x axis is 0.02, so a parked F450 rolled away in any wind with a north or south
  component (169 m in 300 s in 6 m/s from the north). A quadcopter stands on skids: here the
  same three points (same places, springs and dampers, so the resting height is unchanged) are
  STRUCTURE contacts, whose Coulomb friction (static 0.8, dynamic 0.5) acts in every direction
  in the ground plane and which do not roll or steer.
-->
<ground_reactions>
	<!-- This is a fake point, JSBSim struggles with a 4-point ground trim -->
	<contact name="Front_Center" type="STRUCTURE"> 
		<location unit="M">
			<x> -0.1016 </x>
			<y> 0.0 </y>
			<z> -0.1524 </z>
		</location>
		<static_friction>0.8</static_friction>

		<dynamic_friction>0.5</dynamic_friction>


		<spring_coeff unit="N/M"> 3000 </spring_coeff>
		<damping_coeff unit="N/M/SEC"> 100 </damping_coeff>
	</contact>

	<contact name="Aft_Left" type="STRUCTURE">
		<location unit="M">
			<x> 0.1016 </x>
			<y> -0.1016 </y>
			<z> -0.1524 </z>
		</location>
		<static_friction>0.8</static_friction>

		<dynamic_friction>0.5</dynamic_friction>


		<spring_coeff unit="N/M"> 3000 </spring_coeff>
		<damping_coeff unit="N/M/SEC"> 100 </damping_coeff>
	</contact>

	<contact name="Aft_Right" type="STRUCTURE">
		<location unit="M">
			<x> 0.1016 </x>
			<y> 0.1016 </y>
			<z> -0.1524 </z>
		</location>
		<static_friction>0.8</static_friction>

		<dynamic_friction>0.5</dynamic_friction>


		<spring_coeff unit="N/M"> 3000 </spring_coeff>
		<damping_coeff unit="N/M/SEC"> 100 </damping_coeff>
	</contact>
</ground_reactions>
