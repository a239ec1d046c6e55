<!-- A 6-DOF arm modelled after the Universal Robots UR3e, torque-driven, no armature.

     Modelled after (not identified): link masses from Universal Robots' published
     dynamics figures for the UR3e ("DH parameters for calculations of kinematics and
     dynamics", universal-robots.com: 1.98, 3.4445, 1.437, 0.871, 0.805, 0.261 kg) and its
     kinematics (d1 = 0.15185, a2 = 0.24355, a3 = 0.2132, d4 = 0.13105, d5 = 0.08535,
     d6 = 0.0921 m), laid out in the joint frames of this folder's ur5e.xml (shoulder
     offset 0.120, elbow −0.093, wrist 1 → 2 0.104 m: their sum is d4). Each link is one
     solid cylinder of its published mass (MuJoCo computes the inertia from the geom), so
     centres of mass and inertias are approximations of the real links'. Torque limits:
     the UR3e datasheet's joint sizes, 56 N·m (base, shoulder), 28 N·m (elbow) and
     12 N·m (wrists). No armature and no damping (the flange alone, ≈ 1.3e-4 kg·m² about
     joint 6, is what its motor sees). The tool site is the flange centre, its z axis out
     of the flange. qpos = 0: the arm stretched horizontally. Angles in radians. -->
<mujoco model="ur3e">
  <compiler angle="radian"/>
  <default>
    <joint type="hinge" damping="0" armature="0" limited="true" range="-6.2832 6.2832"/>
    <geom type="cylinder" contype="0" conaffinity="0" rgba="0.6 0.65 0.7 1"/>
    <motor ctrllimited="true"/>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0">
      <geom name="base" size="0.064 0.035" pos="0 0 0.035" mass="2" rgba="0.3 0.3 0.3 1"/>
      <body name="shoulder_link" pos="0 0 0.15185">
        <joint name="shoulder_pan" axis="0 0 1"/>
        <geom name="shoulder" size="0.045 0.05" mass="1.98"/>
        <body name="upper_arm_link" pos="0 0.120 0" quat="1 0 1 0">
          <joint name="shoulder_lift" axis="0 1 0"/>
          <geom name="upper_arm" fromto="0 0 0 0 0 0.24355" size="0.045" mass="3.4445"/>
          <body name="forearm_link" pos="0 -0.093 0.24355">
            <joint name="elbow" axis="0 1 0" range="-3.1416 3.1416"/>
            <geom name="forearm" fromto="0 0 0 0 0 0.2132" size="0.035" mass="1.437"/>
            <body name="wrist_1_link" pos="0 0 0.2132" quat="1 0 1 0">
              <joint name="wrist_1" axis="0 1 0"/>
              <geom name="wrist_1" fromto="0 0 0 0 0.104 0" size="0.032" mass="0.871"/>
              <body name="wrist_2_link" pos="0 0.104 0">
                <joint name="wrist_2" axis="0 0 1"/>
                <geom name="wrist_2" fromto="0 0 0 0 0 0.08535" size="0.032" mass="0.805"/>
                <body name="wrist_3_link" pos="0 0 0.08535">
                  <joint name="wrist_3" axis="0 1 0"/>
                  <geom name="flange" fromto="0 0.0621 0 0 0.0921 0" size="0.032" mass="0.261"
                        rgba="0.2 0.2 0.2 1"/>
                  <site name="flange" pos="0 0.0921 0" quat="-1 1 0 0" size="0.01" rgba="1 0.5 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder_pan" joint="shoulder_pan" ctrlrange="-56 56"/>
    <motor name="shoulder_lift" joint="shoulder_lift" ctrlrange="-56 56"/>
    <motor name="elbow" joint="elbow" ctrlrange="-28 28"/>
    <motor name="wrist_1" joint="wrist_1" ctrlrange="-12 12"/>
    <motor name="wrist_2" joint="wrist_2" ctrlrange="-12 12"/>
    <motor name="wrist_3" joint="wrist_3" ctrlrange="-12 12"/>
  </actuator>

  <keyframe>
    <!-- the UR5e model's home posture: elbow up, flange down -->
    <key name="home" qpos="-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0"/>
  </keyframe>
</mujoco>
