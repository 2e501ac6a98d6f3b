<!-- A rigid two-legged statue, 1.2 m and 40 kg, for trying `fallsafe evaluate region` on a
     model file: pushes at the torso tip it over its feet. Replace it with your robot. -->
<mujoco model="statue">
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="torso" pos="0 0 0.05">
      <freejoint/>
      <geom name="chest" type="box" pos="0 0 0.95" size="0.12 0.18 0.2" mass="25"/>
      <geom name="left_leg" type="capsule" fromto="0 0.09 0.75 0 0.09 0.05" size="0.05" mass="6"/>
      <geom name="right_leg" type="capsule" fromto="0 -0.09 0.75 0 -0.09 0.05" size="0.05" mass="6"/>
      <geom name="left_foot" type="box" pos="0.04 0.09 0.0" size="0.12 0.05 0.02" mass="1.5"/>
      <geom name="right_foot" type="box" pos="0.04 -0.09 0.0" size="0.12 0.05 0.02" mass="1.5"/>
    </body>
  </worldbody>
</mujoco>
