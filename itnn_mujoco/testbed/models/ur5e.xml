<!-- A 6-DOF arm modelled after the Universal Robots UR5e, torque-driven, no armature.

     Modelled after (not identified): link masses from Universal Robots' published
     dynamics figures for the UR5e ("DH parameters for calculations of kinematics and
     dynamics", universal-robots.com: 3.761, 8.058, 2.846, 1.37, 1.3, 0.365 kg) and its
     kinematics (d1 = 0.1625, a2 = 0.425, a3 = 0.3922, d4 = 0.1333, d5 = 0.0997,
     d6 = 0.0996 m), laid out in the joint frames mujoco_menagerie's ur5e.xml uses
     (shoulder offset 0.138, elbow −0.131, wrist 1 → 2 0.127 m). Each link is one solid
     cylinder of its published mass (MuJoCo computes the inertia from the geom), so
     centres of mass and inertias are approximations of the real links'. Torque limits:
     the UR5e datasheet's joint sizes, 150 N·m (base, shoulder, elbow) and 28 N·m (wrists).
     No armature and no damping: the models as an MJCF file ships them without rotor
     inertia (the flange alone, ≈ 2.6e-4 kg·m² about joint 6, is what its motor sees).
     The tool site is the flange centre, its z axis out of the flange. qpos = 0: the arm
     stretched horizontally. Angles in radians. -->
<mujoco model="ur5e">
  <compiler angle="radian"/>
  <default>
    <joint type="hinge" damping="0" armature="0" limited="true" range="-6.2832 6.2832"/>
    <geom type="cylinder" contype="0" conaffinity="0" rgba="0.6 0.65 0.7 1"/>
    <motor ctrllimited="true"/>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0">
      <geom name="base" size="0.075 0.04" pos="0 0 0.04" mass="4" rgba="0.3 0.3 0.3 1"/>
      <body name="shoulder_link" pos="0 0 0.1625">
        <joint name="shoulder_pan" axis="0 0 1"/>
        <geom name="shoulder" size="0.06 0.06" mass="3.761"/>
        <body name="upper_arm_link" pos="0 0.138 0" quat="1 0 1 0">
          <joint name="shoulder_lift" axis="0 1 0"/>
          <geom name="upper_arm" fromto="0 0 0 0 0 0.425" size="0.06" mass="8.058"/>
          <body name="forearm_link" pos="0 -0.131 0.425">
            <joint name="elbow" axis="0 1 0" range="-3.1416 3.1416"/>
            <geom name="forearm" fromto="0 0 0 0 0 0.3922" size="0.04" mass="2.846"/>
            <body name="wrist_1_link" pos="0 0 0.3922" quat="1 0 1 0">
              <joint name="wrist_1" axis="0 1 0"/>
              <geom name="wrist_1" fromto="0 0 0 0 0.127 0" size="0.04" mass="1.37"/>
              <body name="wrist_2_link" pos="0 0.127 0">
                <joint name="wrist_2" axis="0 0 1"/>
                <geom name="wrist_2" fromto="0 0 0 0 0 0.0997" size="0.04" mass="1.3"/>
                <body name="wrist_3_link" pos="0 0 0.0997">
                  <joint name="wrist_3" axis="0 1 0"/>
                  <geom name="flange" fromto="0 0.0596 0 0 0.0996 0" size="0.0375" mass="0.365"
                        rgba="0.2 0.2 0.2 1"/>
                  <site name="flange" pos="0 0.0996 0" quat="-1 1 0 0" size="0.01" rgba="1 0.5 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder_pan" joint="shoulder_pan" ctrlrange="-150 150"/>
    <motor name="shoulder_lift" joint="shoulder_lift" ctrlrange="-150 150"/>
    <motor name="elbow" joint="elbow" ctrlrange="-150 150"/>
    <motor name="wrist_1" joint="wrist_1" ctrlrange="-28 28"/>
    <motor name="wrist_2" joint="wrist_2" ctrlrange="-28 28"/>
    <motor name="wrist_3" joint="wrist_3" ctrlrange="-28 28"/>
  </actuator>

  <keyframe>
    <!-- mujoco_menagerie's UR5e home posture: elbow up, flange down -->
    <key name="home" qpos="-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0"/>
  </keyframe>
</mujoco>
