<!-- The shapes of moveit_scene.yaml written by hand in MuJoCo's conventions (box half
     sizes, cylinder "radius half-height", quaternions "w x y z", nested body/geom
     frames) as an independent reference: tests compare distances from the loaded
     obstacles with mj_geomDistance to the "probe" sphere. -->
<mujoco model="moveit_scene_reference">
  <asset>
    <mesh name="bracket_wedge" vertex="0 0 0  0.2 0 0  0.2 0.1 0  0 0.1 0  0 0 0.15  0.2 0 0.15"/>
  </asset>
  <worldbody>
    <body name="probe" mocap="true" pos="3 3 3">
      <geom name="probe" type="sphere" size="0.001"/>
    </body>
    <body name="table" pos="0.6 0.1 0" quat="0.9659258262890683 0 0 0.25881904510252074">
      <geom name="table/0" type="box" pos="0 0 0.72" size="0.4 0.3 0.02"/>
      <geom name="table/1" type="cylinder" pos="0.35 0.25 0.35" size="0.03 0.35"/>
    </body>
    <body name="bottle" pos="0.5 -0.4 0.8" quat="0.7071067811865476 0.7071067811865476 0 0">
      <geom name="bottle" type="cylinder" pos="0.02 0 0.01"
            quat="0.984807753012208 0 0.17364817766693033 0" size="0.04 0.125"/>
    </body>
    <body name="ball" pos="0.3 0.5 0.6" quat="0.7071067811865476 0 0 0.7071067811865476">
      <geom name="ball" type="sphere" pos="0.05 0 0" size="0.07"/>
    </body>
    <body name="bracket" pos="-0.3 0.4 0.2" quat="0.5 0.5 0.5 0.5">
      <geom name="bracket/0" type="box" size="0.025 0.025 0.15"/>
      <geom name="bracket/1" type="mesh" mesh="bracket_wedge" pos="0 0.05 0.1"
            quat="0.9238795325112867 0.3826834323650898 0 0"/>
    </body>
    <body name="shelf" pos="-0.5 -0.3 0.9" quat="0.9914448613738104 0 0 -0.13052619222005157">
      <geom name="shelf/0" type="box" size="0.15 0.4 0.01"/>
      <geom name="shelf/1" type="sphere" pos="0.1 0 0.05" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
