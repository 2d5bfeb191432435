<!-- docs/examples/own_scene.py: a workbench 0.9 m ahead of the robot and a pillar beside it. -->
<mujoco model="workbench">
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <geom name="bench_top" type="box" size="0.3 0.6 0.025" pos="1.2 0 0.8" rgba="0.5 0.4 0.3 1"/>
    <geom name="bench_leg_left" type="box" size="0.03 0.03 0.39" pos="0.95 0.55 0.39"/>
    <geom name="bench_leg_right" type="box" size="0.03 0.03 0.39" pos="0.95 -0.55 0.39"/>
    <geom name="pillar" type="cylinder" size="0.1 1.2" pos="0.4 -0.85 1.2" rgba="0.6 0.6 0.6 1"/>
  </worldbody>
</mujoco>
