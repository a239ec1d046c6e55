<!-- A 7-DOF arm modelled after the Kinova Gen3 (7 DOF, no gripper), torque-driven,
     no armature.

     Modelled after (not identified): the joint frames, link masses, centres of mass and
     principal moments of inertia of Kinova's published Gen3 description (ros_kortex,
     kortex_description gen3 7-DOF URDF; the masses also in the Gen3 user guide: shoulder
     1.377, half arms 1.164 each, forearm 0.930, spherical wrist links 0.678 each,
     bracelet 0.500 kg), rounded, with the products of inertia dropped (each link's
     inertia is diagonal in its own frame). The base-to-wrist figures (masses, centres of
     mass, principal moments, joint offsets) agree with an independent transcription of
     Kinova's table found in a public MATLAB dynamics script; the bracelet's (0.5006 kg) were
     not cross-checked there. Torque limits: the Gen3 user guide's actuator
     peaks, 39 N·m for the large actuators (joints 1–4) and 9 N·m for the small ones
     (joints 5–7). Joint ranges: joints 2, 4, 6 ±128.9°, ±147.8°, ±120.3°; joints 1, 3,
     5, 7 are continuous (±2π here). No armature and no damping (the models as an MJCF
     file ships them without rotor inertia). The tool site is the bracelet's tool flange
     (0.0615 m past joint 7), its z axis out of the flange. qpos = 0: the arm straight up.
     Angles in radians. -->
<mujoco model="gen3">
  <compiler angle="radian"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0" armature="0" limited="true"
           range="-6.2832 6.2832"/>
    <geom type="cylinder" contype="0" conaffinity="0" mass="0" rgba="0.75 0.75 0.78 1"/>
    <motor ctrllimited="true"/>
  </default>

  <worldbody>
    <body name="base_link" pos="0 0 0">
      <inertial pos="-0.000648 -0.000166 0.084487" mass="1.697" diaginertia="0.004622 0.004495 0.002079"/>
      <geom name="base" size="0.045 0.075" pos="0 0 0.075" rgba="0.3 0.3 0.3 1"/>
      <body name="shoulder_link" pos="0 0 0.15643" quat="0 1 0 0">
        <inertial pos="-0.000023 -0.010364 -0.07336" mass="1.3773" diaginertia="0.00457 0.004831 0.001409"/>
        <joint name="joint_1"/>
        <geom name="shoulder" size="0.045 0.06" pos="0 0 -0.07"/>
        <body name="half_arm_1_link" pos="0 0.005375 -0.12838" quat="0.707107 0.707107 0 0">
          <inertial pos="-0.000044 -0.09958 -0.013278" mass="1.1636" diaginertia="0.011088 0.001072 0.011255"/>
          <joint name="joint_2" range="-2.2497 2.2497"/>
          <geom name="half_arm_1" fromto="0 0 0 0 -0.21 0" size="0.045"/>
          <body name="half_arm_2_link" pos="0 -0.21038 -0.006375" quat="0.707107 -0.707107 0 0">
            <inertial pos="-0.000044 -0.006641 -0.117892" mass="1.1636" diaginertia="0.010932 0.011127 0.001043"/>
            <joint name="joint_3"/>
            <geom name="half_arm_2" fromto="0 0 0 0 0 -0.21" size="0.045"/>
            <body name="forearm_link" pos="0 0.006375 -0.21038" quat="0.707107 0.707107 0 0">
              <inertial pos="-0.000018 -0.075478 -0.015006" mass="0.9302" diaginertia="0.008147 0.000631 0.008316"/>
              <joint name="joint_4" range="-2.5796 2.5796"/>
              <geom name="forearm" fromto="0 0 0 0 -0.208 0" size="0.04"/>
              <body name="spherical_wrist_1_link" pos="0 -0.20843 -0.006375" quat="0.707107 -0.707107 0 0">
                <inertial pos="0.000001 -0.009432 -0.063883" mass="0.6781" diaginertia="0.001596 0.001607 0.000399"/>
                <joint name="joint_5"/>
                <geom name="wrist_1" fromto="0 0 0 0 0 -0.105" size="0.035"/>
                <body name="spherical_wrist_2_link" pos="0 0.00017505 -0.10593" quat="0.707107 0.707107 0 0">
                  <inertial pos="0.000001 -0.045483 -0.00965" mass="0.6781" diaginertia="0.001641 0.00041 0.001641"/>
                  <joint name="joint_6" range="-2.0996 2.0996"/>
                  <geom name="wrist_2" fromto="0 0 0 0 -0.105 0" size="0.035"/>
                  <body name="bracelet_link" pos="0 -0.10593 -0.00017505" quat="0.707107 -0.707107 0 0">
                    <inertial pos="-0.000281 -0.011402 -0.029798" mass="0.5006" diaginertia="0.000587 0.000369 0.000609"/>
                    <joint name="joint_7"/>
                    <geom name="bracelet" fromto="0 0 0 0 0 -0.06" size="0.035" rgba="0.2 0.2 0.2 1"/>
                    <site name="flange" pos="0 0 -0.061525" quat="0 1 0 0" size="0.01" rgba="1 0.5 0 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="joint_1" joint="joint_1" ctrlrange="-39 39"/>
    <motor name="joint_2" joint="joint_2" ctrlrange="-39 39"/>
    <motor name="joint_3" joint="joint_3" ctrlrange="-39 39"/>
    <motor name="joint_4" joint="joint_4" ctrlrange="-39 39"/>
    <motor name="joint_5" joint="joint_5" ctrlrange="-9 9"/>
    <motor name="joint_6" joint="joint_6" ctrlrange="-9 9"/>
    <motor name="joint_7" joint="joint_7" ctrlrange="-9 9"/>
  </actuator>

  <keyframe>
    <!-- Kinova's "home" posture (0, 15, 180, 230, 0, 55, 90 degrees), joint 4 wrapped
         into its range -->
    <key name="home" qpos="0 0.2618 3.1416 -2.2689 0 0.9599 1.5708"/>
  </keyframe>
</mujoco>
