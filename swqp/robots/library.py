"""Arms of example-robot-data, ready to use: ``example_arm("ur5")``.

Each entry names the URDF and SRDF, the end-effector frame, the controlled joints and
what a URDF does not say: joint acceleration limits (with where they come from), a
rest posture and the tool's length along the end-effector's approach axis.

=========  ==========================================  ==============================
arm        acceleration limits, rad/s^2                source
=========  ==========================================  ==============================
ur5        5 on every joint                            UR's MoveIt configuration
                                                       (Universal_Robots_ROS2_Driver,
                                                       ``ur_moveit_config/config/
                                                       joint_limits.yaml``): "the robot
                                                       does not inherently have any
                                                       limits on joint accelerations
                                                       (only on torques) ... chosen
                                                       conservatively"
kinova     2 on every joint                            none published (kinova-ros's
                                                       MoveIt configuration of the
                                                       j2s6s200 sets no acceleration
                                                       limit); ours: its joints top
                                                       out at 0.63-0.84 rad/s, which
                                                       2 rad/s^2 reaches in 0.4 s
xarm7      5 on every joint                            none published in xarm_ros's
                                                       MoveIt configuration; ours, as
                                                       the UR5's
panda      :data:`swqp.config.PANDA_A_MAX`             as :class:`swqp.Panda`
=========  ==========================================  ==============================
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swqp.config import PANDA_A_MAX
from swqp.errors import RobotModelError
from swqp.robots.urdf import PANDA_HOME, UrdfRobot, example_robot_data_share


@dataclass(frozen=True)
class ArmSpec:
    """An arm of example-robot-data and what swqp adds to its URDF.

    Attributes:
        urdf: the URDF, relative to example-robot-data's ``robots`` folder.
        srdf: its SRDF (self-collision pairs), relative to the same folder, or None.
        ee_frame: the end-effector frame.
        joints: the controlled joints, in tree order.
        a_max: (nv,) joint acceleration limits, rad/s^2 (module docstring).
        q_nominal: (nv,) rest posture, rad: the tool in front of the base, away
            from singularities.
        tool_length_m: how far the tool reaches back from the end effector against
            its approach axis (``ControllerConfig.tool_length_m``), m; 0: not used.
        locked: joint -> position of the joints held fixed (rad or m).
    """

    urdf: str
    srdf: str | None
    ee_frame: str
    joints: tuple[str, ...]
    a_max: tuple[float, ...]
    q_nominal: tuple[float, ...]
    tool_length_m: float = 0.0
    locked: dict[str, float] = field(default_factory=dict)


#: the arms :func:`example_arm` knows
ARMS: dict[str, ArmSpec] = {
    "ur5": ArmSpec(
        urdf="ur_description/urdf/ur5_robot.urdf",
        srdf="ur_description/srdf/ur5.srdf",
        ee_frame="tool0",
        joints=(
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ),  # fmt: skip
        a_max=(5.0,) * 6,
        # UR's "home" with the tool pointing down, 0.49 m in front of the base
        q_nominal=(0.0, -1.57, 1.57, -1.57, -1.57, 0.0),
    ),
    "kinova": ArmSpec(
        urdf="kinova_description/robots/kinova.urdf",
        srdf=None,  # kinova.srdf disables no pair
        ee_frame="j2s6s200_end_effector",
        joints=tuple(f"j2s6s200_joint_{i}" for i in range(1, 7)),
        a_max=(2.0,) * 6,
        # Kinova's home position of the Jaco 2 (275, 167.5, 57.5, 240, 82.5, 75) deg
        q_nominal=tuple(float(v) for v in np.deg2rad([275.0, 167.5, 57.5, 240.0, 82.5, 75.0])),
    ),
    "xarm7": ArmSpec(
        urdf="xarm_description/urdf/xarm7.urdf",
        srdf="xarm_description/srdf/xarm7.srdf",
        ee_frame="link_eef",
        joints=tuple(f"joint{i}" for i in range(1, 8)),
        a_max=(5.0,) * 7,
        # elbow and wrist bent, the flange pointing down 0.52 m in front of the base
        q_nominal=(0.0, 0.2, 0.0, 1.2, 0.0, 1.0, 0.0),
    ),
    "panda": ArmSpec(
        urdf="panda_description/urdf/panda_collision.urdf",
        srdf="panda_description/srdf/panda.srdf",
        ee_frame="panda_hand_tcp",
        joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
        a_max=tuple(float(v) for v in PANDA_A_MAX),
        q_nominal=tuple(float(v) for v in PANDA_HOME),
        tool_length_m=0.2,
        locked={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
    ),
}


def example_arm(name: str) -> UrdfRobot:
    """The arm ``name`` of :data:`ARMS`, loaded from example-robot-data.

    Raises:
        RobotModelError: an unknown name, or example-robot-data is not installed.
    """
    spec = ARMS.get(name)
    if spec is None:
        raise RobotModelError(f"unknown arm {name!r}; known: {sorted(ARMS)}")
    share = example_robot_data_share()
    robots = share / "example-robot-data/robots"
    return UrdfRobot(
        robots / spec.urdf,
        ee_frame=spec.ee_frame,
        actuated_joints=spec.joints,
        a_max=np.array(spec.a_max),
        package_dirs=[share],
        locked_positions=spec.locked,
        q_nominal=np.array(spec.q_nominal),
        name=name,
        srdf_path=None if spec.srdf is None else robots / spec.srdf,
    )
