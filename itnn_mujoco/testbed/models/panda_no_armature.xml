<!-- The Franka Emika Panda of panda.xml with no armature: the same file except the arm
     joints' armature 0 (panda.xml: 0.1 kg·m², mujoco_menagerie's rotor-inertia stand-in),
     i.e. the link inertias of gymnasium-robotics' chain.xml alone, as a model file without
     rotor inertia ships it. Everything else (motors at 87 / 12 N·m, damping 1 N·m·s/rad,
     finger servos, keyframe) is panda.xml's; its notes follow. -->
<!-- The Franka Emika Panda with its parallel-jaw hand, torque-driven.

     The arm, hand and meshes are gymnasium-robotics' (the `gymnasium-robotics`
     package, envs/assets/kitchen_franka/franka_assets: "modified from
     vikashplus/franka", Apache License 2.0), read from the installed package at
     run time: the task sets robot.assets =
     "package:gymnasium_robotics/envs/assets/kitchen_franka/kitchen_assets", the
     folder this file's paths are relative to (as the package's own
     kitchen_env_model.xml is). Nothing of theirs is copied here.

     What this file changes: it includes only the package's chain.xml (bodies,
     joints, geoms, inertias) and declares the meshes and class defaults itself,
     as the package's assets.xml does, except the arm joints' damping and
     armature: the package's 100 / 10 N·m·s/rad damping stands in for its
     position servos; under torque control this file uses mujoco_menagerie's
     Panda values (franka_emika_panda/panda.xml: armature 0.1 kg·m², damping
     1 N·m·s/rad). The package's actuator.xml (position servos) is not
     included either. Instead
     - torque <motor>s on the 7 arm joints at Franka's datasheet torque limits
       (87 N·m joints 1-4, 12 N·m joints 5-7; the package's forcerange too);
     - position servos on the two finger slides, the package's kp = 500 N/m
       and ±70 N (Franka Hand: 70 N continuous grasping force), targets in
       metres (0 closed … 0.04 open per finger), so the fingers hold the box
       by friction (no weld);
     - a keyframe `home`: Franka's "ready" posture, the default IK seed
       (joint 6 shifted by −1.57 rad: this model's link 6 frame is rotated).
     The joints keep the package's limits; the tool site is the package's `end_effector`
     (0.21 m along the flange, 5 cm above the fingertips). -->
<mujoco model="panda">
  <compiler angle="radian" meshdir="../franka_assets/meshes"/>
  <size nuser_actuator="5"/>

  <asset>
    <mesh name="link0_col" file="collision/link0.stl"/>
    <mesh name="link0_viz" file="visual/link0.stl"/>
    <mesh name="link1_col" file="collision/link1.stl"/>
    <mesh name="link1_viz" file="visual/link1.stl"/>
    <mesh name="link2_col" file="collision/link2.stl"/>
    <mesh name="link2_viz" file="visual/link2.stl"/>
    <mesh name="link3_col" file="collision/link3.stl"/>
    <mesh name="link3_viz" file="visual/link3.stl"/>
    <mesh name="link4_col" file="collision/link4.stl"/>
    <mesh name="link4_viz" file="visual/link4.stl"/>
    <mesh name="link5_col" file="collision/link5.stl"/>
    <mesh name="link5_viz" file="visual/link5.stl"/>
    <mesh name="link6_col" file="collision/link6.stl"/>
    <mesh name="link6_viz" file="visual/link6.stl"/>
    <mesh name="link7_col" file="collision/link7.stl"/>
    <mesh name="link7_viz" file="visual/link7.stl"/>
    <mesh name="hand_col" file="collision/hand.stl"/>
    <mesh name="hand_viz" file="visual/hand.stl"/>
    <mesh name="finger_viz" file="collision/finger.stl" scale="1.75 1.0 1.75"/>
  </asset>

  <!-- The classes chain.xml uses, as in the package's assets.xml except the
       joint damping/armature of panda_arm and panda_forearm (see above). -->
  <default>
    <default class="panda">
      <joint pos="0 0 0" axis="0 0 1" limited="true"/>
      <position forcelimited="true" ctrllimited="true"/>
      <default class="panda_viz">
        <geom contype="0" conaffinity="0" group="0" type="mesh" rgba=".95 .99 .92 1" mass="0"/>
      </default>
      <default class="panda_col">
        <geom contype="1" conaffinity="1" group="3" type="mesh" rgba=".5 .6 .7 1"/>
      </default>
      <default class="panda_arm">
        <joint damping="1" armature="0"/>
      </default>
      <default class="panda_forearm">
        <joint damping="1" armature="0"/>
      </default>
      <default class="panda_finger">
        <joint damping="100" armature="5"/>
        <geom friction="1 0.5 0.0001" solref="0.01 1" solimp="0.8 0.9 0.001" margin="0.001"
              user="0" rgba="0.5 0.6 0.7 .4" contype="1" conaffinity="0" condim="6" group="3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <include file="../franka_assets/chain.xml"/>
  </worldbody>

  <actuator>
    <motor name="joint1" joint="robot:panda0_joint1" ctrlrange="-87 87"/>
    <motor name="joint2" joint="robot:panda0_joint2" ctrlrange="-87 87"/>
    <motor name="joint3" joint="robot:panda0_joint3" ctrlrange="-87 87"/>
    <motor name="joint4" joint="robot:panda0_joint4" ctrlrange="-87 87"/>
    <motor name="joint5" joint="robot:panda0_joint5" ctrlrange="-12 12"/>
    <motor name="joint6" joint="robot:panda0_joint6" ctrlrange="-12 12"/>
    <motor name="joint7" joint="robot:panda0_joint7" ctrlrange="-12 12"/>
    <position name="finger1" joint="robot:panda0_finger_joint1" class="panda_finger" kp="500"
              ctrlrange="0 0.04" forcerange="-70 70"/>
    <position name="finger2" joint="robot:panda0_finger_joint2" class="panda_finger" kp="500"
              ctrlrange="0 0.04" forcerange="-70 70"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.785 0 -2.356 0 0 0.785 0.04 0.04"/>
  </keyframe>
</mujoco>
