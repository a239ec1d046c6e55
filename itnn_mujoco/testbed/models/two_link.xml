<!-- A planar two-link arm in the vertical x-z plane, driven by torque motors.

     The fast case for tests: two hinges about the world y axis, gravity acting,
     no gripper. Link lengths 0.4 m and 0.3 m; the tool site "tip" is at the end
     of the second link. qpos = 0 points the arm along +x (horizontal). -->
<mujoco model="two_link">
  <compiler angle="radian"/>  <!-- every angle below is in radians (MJCF's default is degrees) -->
  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.05" armature="0.05"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.25 0.35 0.55 1"/>
    <motor ctrllimited="true"/>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.5">
      <geom name="base" type="cylinder" size="0.04 0.03" euler="1.5708 0 0" rgba="0.3 0.3 0.3 1"/>
      <body name="link_1">
        <joint name="shoulder"/>
        <geom name="link_1" fromto="0 0 0 0.4 0 0" size="0.025" mass="1.0"/>
        <body name="link_2" pos="0.4 0 0">
          <joint name="elbow" range="-2.8 2.8" limited="true"/>
          <geom name="link_2" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.6"/>
          <site name="tip" pos="0.3 0 0" size="0.01" rgba="1 0.5 0 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Torque limits, N·m: about 3x the largest static gravity torque. -->
    <motor name="shoulder" joint="shoulder" ctrlrange="-20 20"/>
    <motor name="elbow" joint="elbow" ctrlrange="-8 8"/>
  </actuator>
</mujoco>
