"""What the controller needs from a robot: kinematics of an end-effector point and
of link collision capsules, and the limits of the joints.

Two back-ends implement :class:`RobotModel`: :class:`swqp.Panda` (the MuJoCo
model in ``robots/panda``) and robots loaded from a URDF with Pinocchio
(:class:`swqp.UrdfRobot`, whose collision meshes become fitted capsules).

Optional, read with ``getattr`` where used: ``self_collision_pairs`` ((p, 2) capsule
index pairs the controller keeps ``self_clearance_m`` apart,
:mod:`swqp.robots.collision_pairs`), ``workspace_center`` ((3,) centre of the reach
ball), ``capsule_jacobians`` (batched point Jacobians), ``xml_path`` (the MJCF that
:func:`swqp.simulate` compiles) and ``copy()`` (the same robot with its own state).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Capsule:
    """A link collision capsule: the segment [p0, p1] swept by a ball of ``radius``.

    Attributes:
        name: unique name, e.g. ``"panda_link3"`` or ``"panda_link5_b"``.
        body: name of the link body the capsule is fixed to.
        p0, p1: (3,) segment end points in the body frame, m (equal for a sphere).
        radius: m.
    """

    name: str
    body: str
    p0: np.ndarray
    p1: np.ndarray
    radius: float


@runtime_checkable
class RobotModel(Protocol):
    """Kinematic model of a serial arm as the controller sees it.

    Call :meth:`forward` with a configuration, then read the quantities of that
    configuration. All arrays are in the world frame, SI units.
    """

    name: str
    #: number of actuated joints (7 for the Panda)
    nv: int
    joint_names: tuple[str, ...]
    #: (nv,) joint position limits, rad
    q_min: np.ndarray
    q_max: np.ndarray
    #: (nv,) joint velocity limits, rad/s (symmetric)
    v_max: np.ndarray
    #: (nv,) joint acceleration limits, rad/s^2 (symmetric)
    a_max: np.ndarray
    #: (nv,) a comfortable elbow-up posture inside the limits, rad
    q_nominal: np.ndarray
    #: collision capsules of every link
    capsules: tuple[Capsule, ...]
    #: (c,) capsule radii, m, in the order of :attr:`capsules`
    capsule_radii: np.ndarray
    #: (c,) True for capsules that can move (a base capsule cannot)
    capsule_movable: np.ndarray
    #: (c,) True for the capsules of the hand and gripper (:func:`grasp_capsules`): with
    #: a grasp target they may touch it
    grasp_capsules: np.ndarray

    def forward(self, q: np.ndarray) -> None:
        """Compute the kinematics of configuration ``q`` (nv,)."""
        ...

    def ee_position(self) -> np.ndarray:
        """(3,) position of the end-effector point (tool centre point), m."""
        ...

    def ee_rotation(self) -> np.ndarray:
        """(3, 3) orientation of the end-effector frame."""
        ...

    def ee_jacobian(self) -> np.ndarray:
        """(6, nv) Jacobian of the end-effector: rows 0-2 linear velocity of the
        point, rows 3-5 angular velocity, world frame."""
        ...

    def capsule_segments(self) -> tuple[np.ndarray, np.ndarray]:
        """World end points (c, 3), (c, 3) of every capsule's segment."""
        ...

    def point_jacobian(self, capsule_index: int, point: np.ndarray) -> np.ndarray:
        """(3, nv) translational Jacobian of the world ``point`` (3,) moving rigidly
        with the body of capsule ``capsule_index``."""
        ...


def reach_radius(robot: RobotModel, center: np.ndarray, samples: int = 256, seed: int = 0) -> float:
    """The largest distance from ``center`` (3,) at which the tool point can be, m.

    The maximum of ``|ee(q) - center|`` over the joint ranges, found by sampling
    configurations and climbing the distance's gradient (``J^T u``) from the best
    ones inside the limits. A local search: it may miss the maximum by a little,
    which callers allow for with a margin. Leaves the robot's state at ``q_nominal``.
    """
    rng = np.random.default_rng(seed)
    c = np.asarray(center, dtype=float)
    low, high = robot.q_min, robot.q_max

    def reach(q: np.ndarray) -> float:
        robot.forward(q)
        return float(np.linalg.norm(robot.ee_position() - c))

    starts = low + rng.random((samples, robot.nv)) * (high - low)
    values = np.array([reach(q) for q in starts])
    best = 0.0
    for q in starts[np.argsort(values)[-4:]]:
        step = 0.2
        value = reach(q)
        while step > 1e-3:
            robot.forward(q)
            u = robot.ee_position() - c
            grad = robot.ee_jacobian()[:3].T @ (u / max(np.linalg.norm(u), 1e-12))
            trial = np.clip(q + step * grad / max(np.linalg.norm(grad), 1e-12), low, high)
            trial_value = reach(trial)
            if trial_value > value:
                q, value = trial, trial_value
            else:
                step *= 0.5
        best = max(best, value)
    robot.forward(robot.q_nominal)
    return best


#: a goal farther than the arm's reach by more than this is unreachable, m (the reach is
#: found by a local search, :func:`reach_radius`)
REACH_ALLOWANCE_M = 0.02


def reach_ball(robot: RobotModel) -> tuple[np.ndarray, float]:
    """(centre (3,), radius, m) of the ball the tool point stays in: about
    ``robot.workspace_center`` (the shoulder; the first capsule's end for a robot
    without one), :func:`reach_radius` plus :data:`REACH_ALLOWANCE_M`."""
    center = getattr(robot, "workspace_center", None)
    c = (
        np.asarray(center, dtype=float)
        if center is not None
        else np.asarray(robot.capsule_segments()[0][0], dtype=float)
    )
    return c, reach_radius(robot, c) + REACH_ALLOWANCE_M


#: words in a link name that mark the hand or gripper (:func:`grasp_capsules`)
GRASP_LINK_WORDS = ("hand", "finger", "gripper", "ee_link", "tool")


def grasp_capsules(capsules: tuple) -> np.ndarray:
    """(c,) True for the capsules whose body (link) name names a hand or gripper part
    (:data:`GRASP_LINK_WORDS`): the Panda's ``panda_hand`` and fingers, a UR5's
    ``ee_link``, a Kinova's fingers."""
    return np.array(
        [any(w in str(c.body).lower() for w in GRASP_LINK_WORDS) for c in capsules], dtype=bool
    )
