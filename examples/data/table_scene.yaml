# A MoveIt planning scene (moveit_msgs/PlanningScene, as MoveIt saves or
# `ros2 topic echo /monitored_planning_scene` prints it; fields swqp does not read are
# left out). Used by docs/scenes.md. Frame "world"; the robot base stands at its origin.
name: table_scene
world:
  collision_objects:
    - id: table
      header: {frame_id: world}
      pose:
        position: {x: 0.55, y: 0.0, z: 0.0}
        orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      primitives:
        - type: 1                        # BOX: full extents x, y, z
          dimensions: [0.5, 0.8, 0.04]
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: 0.38}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      operation: 0                       # ADD
    - id: bin
      header: {frame_id: world}
      pose:
        position: {x: 0.5, y: 0.25, z: 0.4}
        orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      primitives:
        - type: 3                        # CYLINDER: [height, radius], axis along z
          dimensions: [0.2, 0.08]
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: 0.1}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
    - id: lamp                           # a post with a ball on top: lamp/0, lamp/1
      header: {frame_id: world}
      pose:
        position: {x: 0.3, y: -0.5, z: 0.0}
        orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      primitives:
        - {type: BOX, dimensions: [0.04, 0.04, 1.0]}
        - {type: SPHERE, dimensions: [0.08]}
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: 0.5}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
        - position: {x: 0.0, y: 0.0, z: 1.05}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
