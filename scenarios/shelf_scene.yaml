# A bookshelf in front of a Panda as a MoveIt planning scene (moveit_msgs/PlanningScene;
# frame "world" = the robot base): the furniture of swqp's shelf family, seed 0.
# Used by examples/shelf.py.
name: shelf_scene
world:
  collision_objects:
  - id: wall_left
    header: {frame_id: world}
    pose:
      position: {x: 0.8103, y: 0.046, z: 0.6513}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: BOX
      dimensions: [0.2988, 0.02, 1.3026]
    primitive_poses:
    - &id001
      position: {x: 0.0, y: 0.0, z: 0.0}
      orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
  - id: wall_right
    header: {frame_id: world}
    pose:
      position: {x: 0.4861, y: 0.6499, z: 0.6513}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: BOX
      dimensions: [0.2988, 0.02, 1.3026]
    primitive_poses:
    - *id001
  - id: back
    header: {frame_id: world}
    pose:
      position: {x: 0.7887, y: 0.4234, z: 0.6513}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: BOX
      dimensions: [0.02, 0.7054, 1.3026]
    primitive_poses:
    - *id001
  - id: top
    header: {frame_id: world}
    pose:
      position: {x: 0.6482, y: 0.348, z: 1.2926}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: BOX
      dimensions: [0.2988, 0.6654, 0.02]
    primitive_poses:
    - *id001
  - id: board_0
    header: {frame_id: world}
    pose:
      position: {x: 0.6482, y: 0.348, z: 0.2276}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: BOX
      dimensions: [0.2988, 0.6654, 0.02]
    primitive_poses:
    - *id001
  - id: board_1
    header: {frame_id: world}
    pose:
      position: {x: 0.6482, y: 0.348, z: 0.4938}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: BOX
      dimensions: [0.2988, 0.6654, 0.02]
    primitive_poses:
    - *id001
  - id: board_2
    header: {frame_id: world}
    pose:
      position: {x: 0.6482, y: 0.348, z: 0.7601}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: BOX
      dimensions: [0.2988, 0.6654, 0.02]
    primitive_poses:
    - *id001
  - id: board_3
    header: {frame_id: world}
    pose:
      position: {x: 0.6482, y: 0.348, z: 1.0263}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: BOX
      dimensions: [0.2988, 0.6654, 0.02]
    primitive_poses:
    - *id001
  - id: object_0
    header: {frame_id: world}
    pose:
      position: {x: 0.5331, y: 0.4467, z: 0.3156}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: CYLINDER
      dimensions: [0.1562, 0.0342]
    primitive_poses:
    - *id001
  - id: object_1
    header: {frame_id: world}
    pose:
      position: {x: 0.666, y: 0.3549, z: 0.3157}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: CYLINDER
      dimensions: [0.1563, 0.0393]
    primitive_poses:
    - *id001
  - id: object_2
    header: {frame_id: world}
    pose:
      position: {x: 0.4614, y: 0.5767, z: 0.2915}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: CYLINDER
      dimensions: [0.1079, 0.0367]
    primitive_poses:
    - *id001
  - id: object_3
    header: {frame_id: world}
    pose:
      position: {x: 0.7041, y: 0.0454, z: 0.5643}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: CYLINDER
      dimensions: [0.1209, 0.0333]
    primitive_poses:
    - *id001
  - id: object_4
    header: {frame_id: world}
    pose:
      position: {x: 0.6978, y: 0.3087, z: 0.5429}
      orientation: {x: 0.0, y: 0.0, z: 0.359722, w: 0.93306}
    primitives:
    - type: BOX
      dimensions: [0.0929, 0.0917, 0.0782]
    primitive_poses:
    - *id001
  - id: object_5
    header: {frame_id: world}
    pose:
      position: {x: 0.7858, y: 0.1657, z: 0.5365}
      orientation: {x: 0.0, y: 0.0, z: 0.169682, w: 0.985499}
    primitives:
    - type: BOX
      dimensions: [0.062, 0.0809, 0.0655]
    primitive_poses:
    - *id001
  - id: object_6
    header: {frame_id: world}
    pose:
      position: {x: 0.6336, y: 0.3523, z: 0.8082}
      orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
    primitives:
    - type: SPHERE
      dimensions: [0.0381]
    primitive_poses:
    - *id001
  - id: object_7
    header: {frame_id: world}
    pose:
      position: {x: 0.7746, y: 0.1608, z: 0.8261}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: CYLINDER
      dimensions: [0.112, 0.0337]
    primitive_poses:
    - *id001
  - id: object_8
    header: {frame_id: world}
    pose:
      position: {x: 0.624, y: 0.574, z: 0.8386}
      orientation: {x: 0.0, y: 0.0, z: 0.242743, w: 0.970091}
    primitives:
    - type: BOX
      dimensions: [0.0622, 0.0623, 0.137]
    primitive_poses:
    - *id001
  - id: object_9
    header: {frame_id: world}
    pose:
      position: {x: 0.7133, y: 0.1708, z: 1.1144}
      orientation: {x: 0.0, y: 0.0, z: 0.24384, w: 0.969816}
    primitives:
    - type: CYLINDER
      dimensions: [0.1563, 0.0341]
    primitive_poses:
    - *id001
  - id: object_10
    header: {frame_id: world}
    pose:
      position: {x: 0.5507, y: 0.3949, z: 1.0857}
      orientation: {x: 0.0, y: 0.0, z: 0.082935, w: 0.996555}
    primitives:
    - type: BOX
      dimensions: [0.0599, 0.0952, 0.0987]
    primitive_poses:
    - *id001
