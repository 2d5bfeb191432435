<!-- A door frame in a wall across the robot's way: a 1 m wide, 2 m high opening at x = 2 m. -->
<mujoco model="doorway">
  <worldbody>
    <geom name="floor" type="plane" size="8 8 0.1" rgba="0.8 0.8 0.8 1"/>
    <geom name="wall_left" type="box" size="0.05 1.0 1.1" pos="2.0 1.55 1.1" rgba="0.85 0.82 0.75 1"/>
    <geom name="wall_right" type="box" size="0.05 1.0 1.1" pos="2.0 -1.55 1.1" rgba="0.85 0.82 0.75 1"/>
    <geom name="jamb_left" type="box" size="0.06 0.03 1.0" pos="2.0 0.53 1.0" rgba="0.45 0.3 0.2 1"/>
    <geom name="jamb_right" type="box" size="0.06 0.03 1.0" pos="2.0 -0.53 1.0" rgba="0.45 0.3 0.2 1"/>
    <geom name="lintel" type="box" size="0.06 0.56 0.1" pos="2.0 0 2.1" rgba="0.45 0.3 0.2 1"/>
  </worldbody>
</mujoco>
