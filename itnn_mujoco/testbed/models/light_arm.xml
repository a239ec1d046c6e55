<!-- A light 4-DOF spatial arm with a light wrist, driven by torque motors, no armature.

     Like a small hobby or research arm with direct-drive servos: waist (yaw
     about z), shoulder and elbow (pitch), wrist (pitch). Links 0.25 m
     (0.35 kg), 0.20 m (0.2 kg), wrist 0.08 m (0.05 kg): the inertia the wrist
     motor sees is ≈ 1e-4 kg·m², so M⁻¹ along a wrist motion is ≈ 1e4 (kg·m²)⁻¹,
     thousands of times the armature-dominated Jaco's. No armature, light
     damping. qpos = 0: the arm horizontal along +x. Angles in radians. -->
<mujoco model="light_arm">
  <compiler angle="radian"/>
  <default>
    <joint type="hinge" damping="0.005" armature="0"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.35 0.55 0.35 1"/>
    <motor ctrllimited="true"/>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.05 0.1" pos="0 0 0.1" rgba="0.3 0.3 0.3 1"
            mass="2"/>
      <body name="turret" pos="0 0 0.22">
        <joint name="waist" axis="0 0 1" range="-3.1 3.1" limited="true"/>
        <geom name="turret" type="cylinder" size="0.03 0.02" mass="0.15" rgba="0.4 0.4 0.4 1"/>
        <body name="upper_arm" pos="0 0 0.03">
          <joint name="shoulder" axis="0 -1 0" range="-1.6 1.6" limited="true"/>
          <geom name="upper_arm" fromto="0 0 0 0.25 0 0" size="0.015" mass="0.35"/>
          <body name="forearm" pos="0.25 0 0">
            <joint name="elbow" axis="0 -1 0" range="-2.6 2.6" limited="true"/>
            <geom name="forearm" fromto="0 0 0 0.2 0 0" size="0.012" mass="0.2"/>
            <body name="wrist" pos="0.2 0 0">
              <joint name="wrist" axis="0 -1 0" range="-2.0 2.0" limited="true"/>
              <geom name="wrist" fromto="0 0 0 0.08 0 0" size="0.01" mass="0.05"/>
              <site name="tool" pos="0.08 0 0" size="0.008" rgba="1 0.5 0 1"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Torque limits, N·m: ≈ 3× the largest static gravity torque of each joint. -->
    <motor name="waist" joint="waist" ctrlrange="-2 2"/>
    <motor name="shoulder" joint="shoulder" ctrlrange="-4 4"/>
    <motor name="elbow" joint="elbow" ctrlrange="-1.2 1.2"/>
    <motor name="wrist" joint="wrist" ctrlrange="-0.15 0.15"/>
  </actuator>
</mujoco>
