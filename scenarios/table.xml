<!-- A table the arm reaches over: a 0.8 m x 1.2 m top at 0.74 m on four legs, 0.85 m ahead. -->
<mujoco model="table">
  <worldbody>
    <geom name="floor" type="plane" size="6 6 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="table" pos="1.25 0 0">
      <geom name="top" type="box" size="0.4 0.6 0.02" pos="0 0 0.74" rgba="0.55 0.38 0.22 1"/>
      <geom name="leg_1" type="cylinder" size="0.03 0.36" pos="0.35 0.55 0.36" rgba="0.3 0.3 0.3 1"/>
      <geom name="leg_2" type="cylinder" size="0.03 0.36" pos="0.35 -0.55 0.36" rgba="0.3 0.3 0.3 1"/>
      <geom name="leg_3" type="cylinder" size="0.03 0.36" pos="-0.35 0.55 0.36" rgba="0.3 0.3 0.3 1"/>
      <geom name="leg_4" type="cylinder" size="0.03 0.36" pos="-0.35 -0.55 0.36" rgba="0.3 0.3 0.3 1"/>
    </body>
  </worldbody>
</mujoco>
