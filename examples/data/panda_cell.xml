<!-- The Panda of robots/panda at the origin of a small work cell: a table, a shelf
     board on a rotated bracket, and a bin. Used by docs/scenes.md. -->
<mujoco model="panda_cell">
  <include file="../../robots/panda/panda.xml"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <geom name="table" type="box" pos="0.55 0 0.2" size="0.25 0.4 0.2"/>
    <body name="shelf" pos="0 0.55 0.7" euler="0 0 0.3">
      <geom name="shelf_board" type="box" size="0.3 0.12 0.01"/>
      <geom name="shelf_post" type="cylinder" pos="0 0 -0.35" size="0.02 0.35"/>
    </body>
    <geom name="bin" type="cylinder" pos="-0.4 -0.4 0.15" size="0.15 0.15"/>
  </worldbody>
</mujoco>
