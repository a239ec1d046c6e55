<!-- The payload: a cube the hand picks up. The task sets its size and mass
     (defaults: 4 cm edge, 0.3 kg); the scene attaches it with a free joint, so
     the geom sits in the worldbody (it becomes the free body's own geom). -->
<mujoco model="box">
  <asset>
    <material name="box" rgba="0.85 0.35 0.1 1"/>
  </asset>
  <worldbody>
    <!-- condim 4: torsional friction, so the fingers can resist twist;
         the contact softness of dm-control's Kinova models (common.xml) -->
    <geom name="box" type="box" size="0.02 0.02 0.02" mass="0.3" material="box" condim="4"
          friction="1 0.005 0.0001" solimp="0.99 0.999 0.001" solref="0.01 1"/>
    <site name="centre" type="sphere" size="0.004" rgba="1 1 1 1" group="4"/>
  </worldbody>
</mujoco>
