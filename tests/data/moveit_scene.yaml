# A moveit_msgs/PlanningScene as `ros2 topic echo` / MoveIt's scene export writes it
# (only the fields swqp reads). tests/data/moveit_scene_reference.xml holds the same
# shapes written by hand in MuJoCo's conventions, as an independent reference.
name: test_cell
is_diff: false
world:
  collision_objects:
    - id: table
      header: {frame_id: world}
      pose:
        position: {x: 0.6, y: 0.1, z: 0.0}
        orientation: {x: 0.0, y: 0.0, z: 0.25881904510252074, w: 0.9659258262890683}
      primitives:
        - type: 1                     # BOX, full extents
          dimensions: [0.8, 0.6, 0.04]
        - type: 3                     # CYLINDER [height, radius]
          dimensions: [0.7, 0.03]
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: 0.72}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
        - position: {x: 0.35, y: 0.25, z: 0.35}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      operation: 0
    - id: bottle                      # lying on its side, tilted inside its object
      header: {frame_id: world}
      pose:
        position: {x: 0.5, y: -0.4, z: 0.8}
        orientation: {x: 0.7071067811865476, y: 0.0, z: 0.0, w: 0.7071067811865476}
      primitives:
        - type: cylinder
          dimensions: [0.25, 0.04]
      primitive_poses:
        - position: {x: 0.02, y: 0.0, z: 0.01}
          orientation: {x: 0.0, y: 0.17364817766693033, z: 0.0, w: 0.984807753012208}
    - id: ball
      pose:
        position: {x: 0.3, y: 0.5, z: 0.6}
        orientation: {x: 0.0, y: 0.0, z: 0.7071067811865476, w: 0.7071067811865476}
      primitives:
        - type: 2                     # SPHERE [radius]
          dimensions: [0.07]
      primitive_poses:
        - position: {x: 0.05, y: 0.0, z: 0.0}   # no orientation: the identity
    - id: bracket                     # a post and a wedge-shaped mesh
      header: {frame_id: world}
      pose:
        position: {x: -0.3, y: 0.4, z: 0.2}
        orientation: {x: 0.5, y: 0.5, z: 0.5, w: 0.5}
      primitives:
        - type: BOX
          dimensions: [0.05, 0.05, 0.3]
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: 0.0}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      meshes:
        - vertices:
            - {x: 0.0, y: 0.0, z: 0.0}
            - {x: 0.2, y: 0.0, z: 0.0}
            - {x: 0.2, y: 0.1, z: 0.0}
            - {x: 0.0, y: 0.1, z: 0.0}
            - {x: 0.0, y: 0.0, z: 0.15}
            - {x: 0.2, y: 0.0, z: 0.15}
          triangles:
            - {vertex_indices: [0, 2, 1]}
            - {vertex_indices: [0, 3, 2]}
            - {vertex_indices: [0, 1, 5]}
            - {vertex_indices: [0, 5, 4]}
            - {vertex_indices: [3, 5, 2]}
            - {vertex_indices: [3, 4, 5]}
            - {vertex_indices: [0, 4, 3]}
            - {vertex_indices: [1, 2, 5]}
      mesh_poses:
        - position: {x: 0.0, y: 0.05, z: 0.1}
          orientation: {x: 0.3826834323650898, y: 0.0, z: 0.0, w: 0.9238795325112867}
    - id: old_crate                   # added, then removed: not loaded
      primitives:
        - {type: 1, dimensions: [0.5, 0.5, 0.5]}
    - id: shelf
      header: {frame_id: world}
      pose:
        position: {x: -0.5, y: -0.3, z: 0.9}
        orientation: {x: 0.0, y: 0.0, z: -0.13052619222005157, w: 0.9914448613738104}
      primitives:
        - {type: 1, dimensions: [0.3, 0.8, 0.02]}
      operation: 0
    - id: old_crate
      operation: 1                    # REMOVE
    - id: shelf                       # APPEND: a knob joins the shelf
      header: {frame_id: world}
      pose:
        position: {x: -0.5, y: -0.3, z: 0.9}
        orientation: {x: 0.0, y: 0.0, z: -0.13052619222005157, w: 0.9914448613738104}
      primitives:
        - {type: SPHERE, dimensions: [0.05]}
      primitive_poses:
        - position: {x: 0.1, y: 0.0, z: 0.05}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      operation: 2
