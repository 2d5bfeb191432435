<!-- A shelf 1.1 m ahead: two boards 0.5 m apart (0.75 m and 1.25 m up) between side panels. -->
<mujoco model="shelf">
  <worldbody>
    <geom name="floor" type="plane" size="6 6 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="shelf" pos="1.3 0 0">
      <geom name="board_low" type="box" size="0.2 0.5 0.015" pos="0 0 0.75" rgba="0.6 0.45 0.3 1"/>
      <geom name="board_high" type="box" size="0.2 0.5 0.015" pos="0 0 1.25" rgba="0.6 0.45 0.3 1"/>
      <geom name="board_top" type="box" size="0.2 0.5 0.015" pos="0 0 1.65" rgba="0.6 0.45 0.3 1"/>
      <geom name="side_left" type="box" size="0.2 0.015 0.825" pos="0 0.515 0.825" rgba="0.5 0.38 0.25 1"/>
      <geom name="side_right" type="box" size="0.2 0.015 0.825" pos="0 -0.515 0.825" rgba="0.5 0.38 0.25 1"/>
      <geom name="back" type="box" size="0.01 0.5 0.825" pos="0.2 0 0.825" rgba="0.5 0.38 0.25 1"/>
    </body>
  </worldbody>
</mujoco>
