<!-- The floor the robots stand on and the boxes rest on, its lights and cameras.

     Built on dm-control's composer arena (elliptic cones, noslip); the task
     adds the robot, the box and the place target. Units: metres, radians. -->
<mujoco model="arena">
  <!-- dm-control's composer arena settings (composer/arena.xml): elliptic
       friction cones and noslip iterations keep a grasped box from creeping. -->
  <compiler angle="radian" boundmass="1e-5" boundinertia="1e-11"/>
  <option timestep="0.002" cone="elliptic" noslip_iterations="5" noslip_tolerance="0"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <map znear="0.01"/>
    <headlight diffuse="0.45 0.45 0.45" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <quality shadowsize="4096"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.15 0.2 0.3"
             width="256" height="256"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.62 0.64 0.66" rgb2="0.52 0.54 0.57"
             width="512" height="512" mark="edge" markrgb="0.44 0.46 0.49"/>
    <material name="floor" texture="floor" texrepeat="6 6" texuniform="true" reflectance="0.02"/>
    <material name="target" rgba="0.1 0.75 0.3 0.45"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.9 -0.6 2.5" dir="-0.3 0.2 -1" diffuse="0.55 0.55 0.55"
           specular="0.15 0.15 0.15" castshadow="true"/>
    <light name="fill" pos="-0.8 0.8 1.8" dir="0.4 -0.4 -1" diffuse="0.25 0.25 0.25"
           specular="0 0 0" castshadow="false"/>
    <!-- friction and contact softness of the floor: dm-control's manipulation arena -->
    <geom name="floor" type="plane" size="1.5 1.5 0.1" material="floor" friction="0.6"
          solimp="0.95 0.99 0.001" solref="0.002 1"/>
  </worldbody>
</mujoco>
