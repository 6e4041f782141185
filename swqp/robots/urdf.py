"""Any serial arm from a URDF, on Pinocchio, seen as a :class:`~swqp.robots.base.RobotModel`.

Every collision element of the URDF becomes one or more capsules fixed to its link
(:mod:`swqp.robots.urdf_collision`):

* a cylinder with a sphere of its radius at each end of its axis (the way
  ``panda_collision.urdf`` of example-robot-data writes a capsule) is that capsule,
  exactly; a lone sphere is a capsule of zero length, a capsule itself;
* any other cylinder, a box, or a mesh (STL, OBJ, DAE, ... read with trimesh) gets
  the smallest capsules that contain it (:mod:`swqp.robots.capsule_fit`): one, or
  several along its axis when one would add more than
  :attr:`~swqp.robots.capsule_fit.FitParams.max_added_fraction` of its volume.
  A mesh's fit is cached on disk, keyed by the file's hash
  (:mod:`swqp.robots.mesh_files`).

Continuous (unbounded revolute) joints are read as revolute joints whose angle is
the configuration; Pinocchio stores them as (cos, sin), which :meth:`UrdfRobot.forward`
writes. Self-collision pairs are chosen by :mod:`swqp.robots.collision_pairs`, from
an SRDF when given.
"""

from __future__ import annotations

import copy
import importlib.metadata
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from swqp._validation import as_vector
from swqp.config import SELF_CLEARANCE_M
from swqp.errors import InvalidInputError, RobotModelError
from swqp.robots.base import Capsule, grasp_capsules
from swqp.robots.capsule_fit import FitParams
from swqp.robots.collision_pairs import read_srdf_disabled, self_collision_pairs
from swqp.robots.urdf_collision import GeometryFit, read_capsules

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: the Panda's home posture, rad (same as the ``home`` keyframe of panda.xml)
PANDA_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
#: limits of a continuous joint whose URDF gives none, rad (a full turn either way)
CONTINUOUS_LIMIT_RAD = 2.0 * math.pi


def example_robot_data_share() -> Path:
    """The ``cmeel.prefix/share`` folder of the installed example-robot-data wheel.

    It is the ``package_dirs`` entry that resolves ``package://example-robot-data/...``.

    Raises:
        RobotModelError: example-robot-data is not installed.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise RobotModelError(
            "example-robot-data is not installed; `pip install example-robot-data`"
        ) from exc
    share = Path(str(dist.locate_file("cmeel.prefix/share")))
    if not (share / "example-robot-data").is_dir():
        raise RobotModelError(f"example-robot-data has no robot folder under {share}")
    return share


class UrdfRobot:
    """Kinematics of a serial arm loaded from a URDF with Pinocchio.

    Joints not listed in ``actuated_joints`` are locked (``pin.buildReducedModel``)
    at the positions in ``locked_positions`` (0 when not given).

    Args:
        urdf_path: the URDF file.
        ee_frame: name of the end-effector frame (a link or a fixed joint's child).
        actuated_joints: names of the controlled joints, in the URDF's tree order;
            each must have one degree of freedom (revolute, continuous or prismatic).
        a_max: (nv,) joint acceleration limits, rad/s^2 (a URDF has none).
        package_dirs: folders that resolve ``package://`` URIs.
        locked_positions: joint name -> position (rad or m) of the locked joints.
        q_min, q_max, v_max: (nv,) limits in rad, rad/s; default the URDF's (a
            continuous joint without limits: ``±CONTINUOUS_LIMIT_RAD``).
        q_nominal: (nv,) rest posture, rad; default the middle of the limits.
        name: robot name; default the URDF's.
        srdf_path: an SRDF whose ``disable_collisions`` pairs get no self-collision
            rows (:mod:`swqp.robots.collision_pairs`); None: only the adjacency and
            nominal-posture rules choose.
        self_collision: False: no self-collision pairs at all.
        fit_params: how non-capsule geometry is turned into capsules.
        workspace_center: (3,) centre of the reach ball, m; default the point of the
            first joint's axis nearest the second joint (the shoulder).

    Raises:
        RobotModelError: a file or name is missing, a collision element has a shape
            that cannot be read, or a joint has more than one degree of freedom.
        InvalidInputError: a limit has the wrong length or is not finite.

    Attributes:
        model, data: the reduced ``pin.Model`` and its ``pin.Data``.
        geometry_model: the reduced collision ``pin.GeometryModel`` (the URDF's
            shapes, meshes included, as coal objects).
        capsules: collision capsules, end points in the frame of their link.
        geometry_fits: one :class:`GeometryFit` per URDF collision element.
        collision_points: link name -> (n, 3) points of its collision shapes in the
            link frame, m: mesh vertices, box corners, samples of round surfaces.
        self_collision_pairs: (p, 2) capsule index pairs kept apart by the controller.
        effort_limits: (nv,) the URDF's joint effort limits, N m or N.
    """

    def __init__(
        self,
        urdf_path: str | Path,
        *,
        ee_frame: str,
        actuated_joints: Sequence[str],
        a_max: np.ndarray,
        package_dirs: Sequence[str | Path] = (),
        locked_positions: Mapping[str, float] | None = None,
        q_min: np.ndarray | None = None,
        q_max: np.ndarray | None = None,
        v_max: np.ndarray | None = None,
        q_nominal: np.ndarray | None = None,
        name: str | None = None,
        srdf_path: str | Path | None = None,
        self_collision: bool = True,
        fit_params: FitParams | None = None,
        workspace_center: np.ndarray | None = None,
    ) -> None:
        path = Path(urdf_path).resolve()
        if not path.is_file():
            raise RobotModelError(f"URDF file not found: {path}")
        dirs = [str(d) for d in package_dirs]
        try:
            full = pin.buildModelFromUrdf(str(path))
            full_geom = pin.buildGeomFromUrdf(
                full, str(path), pin.GeometryType.COLLISION, package_dirs=dirs
            )
        except (RuntimeError, ValueError) as exc:
            raise RobotModelError(f"Pinocchio could not load {path}: {exc}") from exc

        locked = dict(locked_positions or {})
        for jname in [*actuated_joints, *locked]:
            if not full.existJointName(jname):
                raise RobotModelError(f"{path.name} has no joint named {jname!r}")
        q_ref = pin.neutral(full)
        lock_ids = []
        for jid in range(1, full.njoints):
            jname = full.names[jid]
            if jname in actuated_joints:
                continue
            lock_ids.append(jid)
            if jname in locked:
                _set_joint(full, q_ref, jid, locked[jname])
        model, geom = pin.buildReducedModel(full, full_geom, lock_ids, q_ref)
        if model.nv != len(actuated_joints) or model.njoints - 1 != len(actuated_joints):
            raise RobotModelError(
                "every actuated joint must have exactly one degree of freedom "
                f"(got nq={model.nq}, nv={model.nv} for {len(actuated_joints)} joints)"
            )

        self.urdf_path: Path = path
        self.package_dirs: tuple[Path, ...] = tuple(Path(d) for d in package_dirs)
        self.locked_positions: dict[str, float] = locked
        self.model: pin.Model = model
        self.data: pin.Data = model.createData()
        self.geometry_model: pin.GeometryModel = geom
        self.name: str = name if name is not None else full.name
        self.nv: int = model.nv
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        if list(self.joint_names) != list(actuated_joints):
            raise RobotModelError(
                f"actuated_joints must be listed in the URDF's tree order {self.joint_names}"
            )
        # continuous joints: (their q slot, rad -> (cos, sin) slots of Pinocchio's q)
        self._continuous = [
            (k, model.joints[k + 1].idx_q) for k in range(self.nv) if model.joints[k + 1].nq == 2
        ]
        self._q_pin = pin.neutral(model)

        n = self.nv
        low, high = self._urdf_limits(path)
        self.q_min: np.ndarray = self._limit(q_min, low, "q_min")
        self.q_max: np.ndarray = self._limit(q_max, high, "q_max")
        self.v_max: np.ndarray = self._limit(v_max, model.velocityLimit, "v_max")
        self.a_max: np.ndarray = as_vector(a_max, "a_max", n).copy()
        self.effort_limits: np.ndarray = np.array(model.effortLimit, dtype=float)
        if np.any(self.q_min >= self.q_max):
            raise InvalidInputError(f"q_min must be below q_max, got {self.q_min}, {self.q_max}")
        if np.any(self.v_max <= 0) or np.any(self.a_max <= 0):
            raise InvalidInputError("v_max and a_max must be positive")
        default_nominal = 0.5 * (self.q_min + self.q_max)
        self.q_nominal: np.ndarray = self._limit(q_nominal, default_nominal, "q_nominal")

        if not model.existFrame(ee_frame):
            raise RobotModelError(f"{path.name} has no frame named {ee_frame!r}")
        self.ee_frame: str = ee_frame
        self._ee_frame = model.getFrameId(ee_frame)
        self.fit_params: FitParams = fit_params or FitParams()
        self._read_capsules(geom)
        self.forward(self.q_nominal)
        self.workspace_center: np.ndarray = (
            self._shoulder() if workspace_center is None
            else as_vector(workspace_center, "workspace_center", 3).copy()
        )  # fmt: skip
        self.srdf_path: Path | None = None if srdf_path is None else Path(srdf_path)
        disabled = frozenset() if srdf_path is None else read_srdf_disabled(srdf_path)
        self.self_collision_pairs: np.ndarray = (
            self._self_pairs(disabled) if self_collision else np.zeros((0, 2), dtype=int)
        )
        self._xml_path: Path | None = None

    @classmethod
    def panda_from_example_robot_data(cls) -> UrdfRobot:
        """The Franka Panda from ``panda_collision.urdf`` of example-robot-data.

        Fingers locked open at 0.04 m each, end effector ``panda_hand_tcp``,
        limits as :class:`swqp.Panda`, self-collision pairs from ``panda.srdf``
        (``swqp.robots.library.example_arm("panda")``).
        """
        from swqp.robots.library import example_arm  # noqa: PLC0415  (it imports this module)

        return example_arm("panda")

    def copy(self) -> UrdfRobot:
        """The same robot with its own kinematic state (a new ``pin.Data``), at ``q_nominal``.

        Model, capsules and pairs are shared (they are not changed after loading).
        """
        other = copy.copy(self)
        other.data = self.model.createData()
        other._q_pin = self._q_pin.copy()
        other._rot_buf = np.zeros_like(self._rot_buf)
        other._trans_buf = np.zeros_like(self._trans_buf)
        other.forward(self.q_nominal)
        return other

    @property
    def xml_path(self) -> Path:
        """An MJCF file of this arm for :func:`swqp.simulate`, written on first use
        (:func:`swqp.robots.mjcf.write_mjcf`: MuJoCo's compile of the URDF, with
        motors, a ``tcp`` site and the capsules in geom group 3)."""
        if self._xml_path is None or not self._xml_path.is_file():
            from swqp.robots.mjcf import write_mjcf  # noqa: PLC0415  (MuJoCo, on demand)

            self._xml_path = write_mjcf(self)
        return self._xml_path

    # ------------------------------------------------------------------ set-up

    def _limit(self, value: object, default: np.ndarray, name: str) -> np.ndarray:
        return as_vector(default if value is None else value, name, self.nv).copy()

    def _urdf_limits(self, path: Path) -> tuple[np.ndarray, np.ndarray]:
        """(nv,) position limits: Pinocchio's, and for a continuous joint the URDF's
        ``<limit lower upper>`` if any (Pinocchio keeps its cos/sin box)."""
        model = self.model
        low = np.empty(self.nv)
        high = np.empty(self.nv)
        for k in range(self.nv):
            idx = model.joints[k + 1].idx_q
            low[k], high[k] = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
        if not self._continuous:
            return low, high
        limits = {}
        for joint in ET.parse(path).getroot().iter("joint"):
            limit = joint.find("limit")
            if limit is not None and "lower" in limit.attrib and "upper" in limit.attrib:
                limits[joint.get("name")] = (float(limit.get("lower")), float(limit.get("upper")))
        for k, _ in self._continuous:
            lo, hi = limits.get(self.joint_names[k], (0.0, 0.0))
            if hi <= lo:
                lo, hi = -CONTINUOUS_LIMIT_RAD, CONTINUOUS_LIMIT_RAD
            low[k], high[k] = lo, hi
        return low, high

    def _read_capsules(self, geom: pin.GeometryModel) -> None:
        """The capsules of the URDF's collision elements (:mod:`swqp.robots.urdf_collision`)."""
        model = self.model
        read = read_capsules(model, geom, self.fit_params, self.urdf_path.name)
        capsules = read.capsules
        self.capsules: tuple[Capsule, ...] = capsules
        self.geometry_fits: tuple[GeometryFit, ...] = read.fits
        self.collision_points: dict[str, np.ndarray] = read.collision_points
        self.capsule_radii: np.ndarray = np.array([c.radius for c in capsules])
        self._cap_joint = read.joints
        self.capsule_movable: np.ndarray = self._cap_joint != 0
        self.grasp_capsules: np.ndarray = grasp_capsules(capsules) & self.capsule_movable
        # end points in the parent joint frame, (c, 3) each
        self._p0_joint = read.p0_joint
        self._p1_joint = read.p1_joint
        self._cap_joint_set = [int(j) for j in np.unique(self._cap_joint)]
        # per-joint world poses gathered by capsule_segments
        self._rot_buf = np.zeros((model.njoints, 3, 3))
        self._trans_buf = np.zeros((model.njoints, 3))

    def _shoulder(self) -> np.ndarray:
        """The point of the first joint's axis nearest the second joint's origin, at
        the current posture (:attr:`workspace_center`'s default)."""
        if self.nv < 2:
            return self.data.oMi[1].translation.copy()
        jac = pin.getJointJacobian(self.model, self.data, 1, _LWA)
        origin = self.data.oMi[1].translation
        axis = jac[3:, 0]
        if np.linalg.norm(axis) < 1e-12:  # a prismatic first joint: its origin
            return origin.copy()
        axis = axis / np.linalg.norm(axis)
        offset = self.data.oMi[2].translation - origin
        return origin + (offset @ axis) * axis

    def _self_pairs(self, disabled: frozenset[frozenset[str]]) -> np.ndarray:
        """Self-collision pairs at ``q_nominal`` (:func:`self_collision_pairs`)."""
        self.forward(self.q_nominal)
        parents = {j: int(self.model.parents[j]) for j in range(1, self.model.njoints)}
        return self_collision_pairs(
            self.capsules, self._cap_joint, parents, self.capsule_movable,
            self.capsule_segments(), SELF_CLEARANCE_M, disabled,
        )  # fmt: skip

    # ------------------------------------------------------------- kinematics

    def pinocchio_configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration (``model.nq``,) of the joint positions ``q`` (nv,):
        ``q`` itself, but (cos, sin) for each continuous joint. A new array."""
        return self._configuration(as_vector(q, "q", self.nv)).copy()

    def _configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration of ``q`` (nv,): ``q`` or an internal buffer."""
        if not self._continuous:
            return q
        out = self._q_pin
        for k in range(self.nv):
            joint = self.model.joints[k + 1]
            if joint.nq == 1:
                out[joint.idx_q] = q[k]
        for k, idx in self._continuous:
            out[idx] = math.cos(q[k])
            out[idx + 1] = math.sin(q[k])
        return out

    def forward(self, q: np.ndarray) -> None:
        """Compute the kinematics of configuration ``q`` (nv,), rad.

        ``computeJointJacobians`` also runs the forward kinematics of the joints;
        ``updateFramePlacements`` adds the link and end-effector frames.
        """
        qv = as_vector(q, "q", self.nv)
        pin.computeJointJacobians(self.model, self.data, self._configuration(qv))
        pin.updateFramePlacements(self.model, self.data)

    def ee_position(self) -> np.ndarray:
        """(3,) world position of the end-effector frame, m. A copy."""
        return self.data.oMf[self._ee_frame].translation.copy()

    def ee_rotation(self) -> np.ndarray:
        """(3, 3) world orientation of the end-effector frame. A copy."""
        return self.data.oMf[self._ee_frame].rotation.copy()

    def ee_jacobian(self) -> np.ndarray:
        """(6, nv) Jacobian of the end-effector frame in ``LOCAL_WORLD_ALIGNED``:
        rows 0-2 linear velocity of its origin (m/s), rows 3-5 angular velocity
        (rad/s), per rad/s of qdot. A new array."""
        return pin.getFrameJacobian(self.model, self.data, self._ee_frame, _LWA)

    def capsule_segments(self) -> tuple[np.ndarray, np.ndarray]:
        """World end points ``(p0, p1)``, each (c, 3) in m. New arrays."""
        rot = self._rot_buf
        trans = self._trans_buf
        for jid in self._cap_joint_set:
            placement = self.data.oMi[jid]
            rot[jid] = placement.rotation
            trans[jid] = placement.translation
        rot = rot[self._cap_joint]
        trans = trans[self._cap_joint]
        p0 = np.einsum("cij,cj->ci", rot, self._p0_joint) + trans
        p1 = np.einsum("cij,cj->ci", rot, self._p1_joint) + trans
        return p0, p1

    def point_jacobian(self, capsule_index: int, point: np.ndarray) -> np.ndarray:
        """(3, nv) translational Jacobian of the world ``point`` (3,), m, moving
        rigidly with the link of capsule ``capsule_index``, world frame.

        From the parent joint's ``LOCAL_WORLD_ALIGNED`` Jacobian at its origin o:
        :math:`J_p = J_v + J_\\omega \\times (p - o)` column by column.
        """
        if not 0 <= capsule_index < len(self.capsules):
            raise InvalidInputError(
                f"capsule_index must be in [0, {len(self.capsules)}), got {capsule_index}"
            )
        p = np.asarray(point, dtype=float)
        if p.shape != (3,):
            raise InvalidInputError(f"point must have shape (3,), got {p.shape}")
        jid = int(self._cap_joint[capsule_index])
        if jid == 0:
            return np.zeros((3, self.nv))
        jac = pin.getJointJacobian(self.model, self.data, jid, _LWA)
        r = p - self.data.oMi[jid].translation
        # w x r = -[r]x w
        skew_r = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        return jac[:3] - skew_r @ jac[3:]

    def __repr__(self) -> str:
        return f"UrdfRobot(name={self.name!r}, nv={self.nv}, capsules={len(self.capsules)})"


def _set_joint(model: pin.Model, q: np.ndarray, jid: int, value: float) -> None:
    """Write a locked joint's position into Pinocchio's configuration ``q``."""
    joint = model.joints[jid]
    if joint.nq == 2 and joint.nv == 1:  # continuous: (cos, sin)
        q[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
    else:
        q[joint.idx_q] = value
