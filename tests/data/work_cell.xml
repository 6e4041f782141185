<!-- A small MuJoCo work cell for load_mjcf_scene: static geoms on the world body, on a
     rotated static body and its child, a mesh, a mocap marker, a visual-only skin, a
     loose (free-joint) crate, and a robot-like arm whose base is welded to the world
     and whose links hang below a hinge. "probe" is a mocap sphere the tests move to
     measure distances with mj_geomDistance. -->
<mujoco model="work_cell">
  <asset>
    <mesh name="hopper" vertex="-0.1 -0.1 0  0.1 -0.1 0  0.1 0.1 0  -0.1 0.1 0
                                -0.2 -0.2 0.3  0.2 -0.2 0.3  0.2 0.2 0.3  -0.2 0.2 0.3"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <geom name="table" type="box" pos="0.6 0 0.35" size="0.4 0.3 0.35"/>
    <geom type="cylinder" pos="-0.5 0.5 0.3" size="0.05 0.3"/>
    <geom name="table_skin" type="box" pos="0.6 0 0.35" size="0.41 0.31 0.36"
          contype="0" conaffinity="0" group="2"/>
    <body name="shelf" pos="-0.4 -0.5 0.8" quat="0.9238795325112867 0 0.3826834323650898 0">
      <geom type="box" size="0.3 0.15 0.01"/>
      <geom type="capsule" pos="0 0 0.1" euler="90 0 0" size="0.03 0.12"/>
      <body name="shelf_lamp" pos="0 0.1 0.2" euler="0 0 40">
        <geom name="lamp" type="ellipsoid" size="0.05 0.08 0.03"/>
      </body>
    </body>
    <body name="hopper_mount" pos="0.2 0.6 0.5" euler="10 0 30">
      <geom name="hopper" type="mesh" mesh="hopper" pos="0 0 0.05"/>
    </body>
    <body name="marker" mocap="true" pos="0.3 -0.3 1.0">
      <geom name="marker" type="sphere" size="0.04"/>
    </body>
    <body name="crate" pos="0.6 0 0.8">
      <freejoint/>
      <geom name="crate" type="box" size="0.05 0.05 0.05"/>
    </body>
    <body name="arm_base" pos="0 0 0">
      <geom name="arm_base" type="cylinder" pos="0 0 0.05" size="0.08 0.05"/>
      <body name="arm_link1" pos="0 0 0.1">
        <joint name="arm_joint1" type="hinge" axis="0 0 1"/>
        <geom name="arm_link1" type="capsule" fromto="0 0 0 0 0 0.3" size="0.04"/>
        <body name="arm_link2" pos="0 0 0.3">
          <geom name="arm_tool" type="sphere" size="0.03"/>
        </body>
      </body>
    </body>
    <body name="probe" mocap="true" pos="3 3 3">
      <geom name="probe" type="sphere" size="0.001"/>
    </body>
  </worldbody>
</mujoco>
