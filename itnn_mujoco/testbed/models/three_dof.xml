<!-- A 3-DOF spatial arm on a pedestal, driven by torque motors.

     Joints: waist (yaw about the vertical z axis), shoulder and elbow (pitch,
     about the link's own y axis). Upper arm 0.35 m (1.6 kg), forearm 0.30 m
     (0.9 kg) with a 0.2 kg tool flange; small armature (0.02 kg·m², a
     gear-driven joint) and viscous damping. qpos = 0: both links horizontal
     along +x. The tool site "tool" is at the forearm's end. Angles in radians. -->
<mujoco model="three_dof">
  <compiler angle="radian"/>
  <default>
    <joint type="hinge" damping="0.1" armature="0.02"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.55 0.35 0.25 1"/>
    <motor ctrllimited="true"/>
  </default>

  <worldbody>
    <body name="pedestal" pos="0 0 0">
      <geom name="pedestal" type="cylinder" size="0.06 0.2" pos="0 0 0.2" rgba="0.3 0.3 0.3 1"
            mass="5"/>
      <body name="turret" pos="0 0 0.42">
        <joint name="waist" axis="0 0 1" range="-3.1 3.1" limited="true"/>
        <geom name="turret" type="cylinder" size="0.05 0.03" mass="0.8" rgba="0.4 0.4 0.4 1"/>
        <body name="upper_arm" pos="0 0 0.05">
          <joint name="shoulder" axis="0 -1 0" range="-1.6 1.6" limited="true"/>
          <geom name="upper_arm" fromto="0 0 0 0.35 0 0" size="0.03" mass="1.6"/>
          <body name="forearm" pos="0.35 0 0">
            <joint name="elbow" axis="0 -1 0" range="-2.6 2.6" limited="true"/>
            <geom name="forearm" fromto="0 0 0 0.3 0 0" size="0.025" mass="0.9"/>
            <geom name="flange" type="sphere" size="0.03" pos="0.3 0 0" mass="0.2"
                  rgba="0.3 0.3 0.3 1"/>
            <site name="tool" pos="0.3 0 0" size="0.01" rgba="1 0.5 0 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Torque limits, N·m: ≈ 2-3× the largest static gravity torque (shoulder ≈ 9.4,
         elbow ≈ 1.9 with both links horizontal). -->
    <motor name="waist" joint="waist" ctrlrange="-15 15"/>
    <motor name="shoulder" joint="shoulder" ctrlrange="-25 25"/>
    <motor name="elbow" joint="elbow" ctrlrange="-8 8"/>
  </actuator>
</mujoco>
