"""Any serial arm from a URDF, on Pinocchio, seen as a :class:`~swqp.robots.base.RobotModel`.

Collision capsules come from the URDF collision geometry written the way
``panda_collision.urdf`` of example-robot-data writes it: a cylinder plus a sphere
at each end of its axis, which together are exactly a capsule. A lone sphere is
a capsule of zero length.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from swqp._validation import as_vector
from swqp.config import PANDA_A_MAX
from swqp.errors import InvalidInputError, RobotModelError
from swqp.robots.base import Capsule

try:  # Pinocchio >= 3.4 ships coal; older releases call it hppfcl
    import coal as _fcl
except ImportError:  # pragma: no cover - depends on the installed Pinocchio
    import hppfcl as _fcl  # type: ignore[no-redef]

#: two sphere centres closer than this to a cylinder's axis end points, m, make
#: that cylinder a capsule (URDF files round angles, e.g. 1.57 for pi/2)
_END_TOLERANCE_M = 1e-3

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: the Panda's home posture, rad (same as the ``home`` keyframe of panda.xml)
PANDA_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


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


def _frozen(array: np.ndarray) -> np.ndarray:
    """A read-only float copy: capsules are shared values, not scratch space."""
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


class UrdfRobot:
    """Kinematics of a serial arm loaded from a URDF with Pinocchio.

    Joints not listed in ``actuated_joints`` are locked (``pin.buildReducedModel``)
    at the positions in ``locked_positions`` (0 when not given).

    Args:
        urdf_path: the URDF file.
        ee_frame: name of the end-effector frame (a link or a fixed joint's child).
        actuated_joints: names of the controlled joints, in order; every one must
            have one degree of freedom (revolute or prismatic).
        a_max: (nv,) joint acceleration limits, rad/s^2 (a URDF has none).
        package_dirs: folders that resolve ``package://`` URIs.
        locked_positions: joint name -> position (rad or m) of the locked joints.
        q_min, q_max, v_max: (nv,) limits in rad, rad/s; default the URDF's.
        q_nominal: (nv,) rest posture, rad; default the middle of the limits.
        name: robot name; default the URDF's.

    Raises:
        RobotModelError: a file or name is missing, or the collision geometry
            is not made of cylinders and spheres.
        InvalidInputError: a limit has the wrong length or is not finite.

    Attributes:
        model, data: the reduced ``pin.Model`` and its ``pin.Data``.
        capsules: collision capsules, end points in the frame of their link.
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
                q_ref[full.joints[jid].idx_q] = locked[jname]
        model, geom = pin.buildReducedModel(full, full_geom, lock_ids, q_ref)
        if model.nq != len(actuated_joints) or model.nv != len(actuated_joints):
            raise RobotModelError(
                "every actuated joint must have exactly one degree of freedom "
                f"(got nq={model.nq}, nv={model.nv} for {len(actuated_joints)} joints)"
            )

        self.urdf_path: Path = path
        self.model: pin.Model = model
        self.data: pin.Data = model.createData()
        self.name: str = name if name is not None else full.name
        self.nv: int = model.nv
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        if list(self.joint_names) != list(actuated_joints):
            raise RobotModelError(
                f"actuated_joints must be listed in the URDF's tree order {self.joint_names}"
            )

        n = self.nv
        self.q_min: np.ndarray = self._limit(q_min, model.lowerPositionLimit, "q_min")
        self.q_max: np.ndarray = self._limit(q_max, model.upperPositionLimit, "q_max")
        self.v_max: np.ndarray = self._limit(v_max, model.velocityLimit, "v_max")
        self.a_max: np.ndarray = as_vector(a_max, "a_max", n).copy()
        if np.any(self.q_min >= self.q_max):
            raise InvalidInputError(f"q_min must be below q_max, got {self.q_min}, {self.q_max}")
        if np.any(self.v_max <= 0) or np.any(self.a_max <= 0):
            raise InvalidInputError("v_max and a_max must be positive")
        default_nominal = 0.5 * (self.q_min + self.q_max)
        self.q_nominal: np.ndarray = self._limit(q_nominal, default_nominal, "q_nominal")

        if not model.existFrame(ee_frame):
            raise RobotModelError(f"{path.name} has no frame named {ee_frame!r}")
        self._ee_frame = model.getFrameId(ee_frame)
        self._read_capsules(geom)
        self.forward(self.q_nominal)

    @classmethod
    def panda_from_example_robot_data(cls) -> UrdfRobot:
        """The Franka Panda from ``panda_collision.urdf`` of example-robot-data.

        Fingers locked open at 0.04 m each, end effector ``panda_hand_tcp``,
        limits as :class:`swqp.Panda`.
        """
        share = example_robot_data_share()
        urdf = share / "example-robot-data/robots/panda_description/urdf/panda_collision.urdf"
        return cls(
            urdf,
            ee_frame="panda_hand_tcp",
            actuated_joints=[f"panda_joint{i}" for i in range(1, 8)],
            a_max=PANDA_A_MAX,
            package_dirs=[share],
            locked_positions={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
            q_nominal=PANDA_HOME,
            name="panda",
        )

    # ------------------------------------------------------------------ set-up

    def _limit(self, value: object, default: np.ndarray, name: str) -> np.ndarray:
        return as_vector(default if value is None else value, name, self.nv).copy()

    @staticmethod
    def _sphere_at(
        point: np.ndarray, radius: float, spheres: list[tuple[np.ndarray, float]], used: list[bool]
    ) -> int | None:
        """Index of an unused sphere of ``radius`` centred at ``point``, if any."""
        for k, (centre, r) in enumerate(spheres):
            close = np.linalg.norm(centre - point) < _END_TOLERANCE_M
            if not used[k] and abs(r - radius) < 1e-9 and close:
                return k
        return None

    def _read_capsules(self, geom: pin.GeometryModel) -> None:
        """Turn each link's cylinders + end spheres into capsules, lone spheres
        into zero-length capsules; name them ``<link>``, ``<link>_b``, ..."""
        model = self.model
        by_frame: dict[int, list[pin.GeometryObject]] = {}
        for obj in geom.geometryObjects:
            by_frame.setdefault(obj.parentFrame, []).append(obj)

        capsules: list[Capsule] = []
        joints: list[int] = []
        points_joint: list[tuple[np.ndarray, np.ndarray]] = []
        for frame_id, objs in by_frame.items():
            frame = model.frames[frame_id]
            spheres = []
            cylinders = []
            for obj in objs:
                shape = obj.geometry
                if isinstance(shape, _fcl.Sphere):
                    spheres.append((obj.placement.translation.copy(), float(shape.radius)))
                elif isinstance(shape, _fcl.Cylinder):
                    cylinders.append((obj.placement, float(shape.radius), float(shape.halfLength)))
                else:
                    raise RobotModelError(
                        f"collision geometry {obj.name!r} of link {frame.name!r} is a "
                        f"{type(shape).__name__}; UrdfRobot reads cylinders and spheres only "
                        "(see panda_collision.urdf in example-robot-data)"
                    )
            segments: list[tuple[np.ndarray, np.ndarray, float]] = []
            used = [False] * len(spheres)
            for placement, radius, half in cylinders:
                ends = [placement.act(np.array([0.0, 0.0, s * half])) for s in (-1.0, 1.0)]
                caps = [self._sphere_at(end, radius, spheres, used) for end in ends]
                if caps[0] is not None and caps[1] is not None:
                    used[caps[0]] = used[caps[1]] = True
                    segments.append((spheres[caps[0]][0], spheres[caps[1]][0], radius))
                else:
                    # a capsule on the cylinder's axis covers the bare cylinder
                    segments.append((ends[0], ends[1], radius))
            segments.extend((c, c, r) for (c, r), u in zip(spheres, used, strict=True) if not u)

            # geometry placements are relative to the parent joint; Capsule wants the link frame
            joint_to_frame = frame.placement
            for k, (p0, p1, radius) in enumerate(segments):
                suffix = "" if k == 0 else "_" + chr(ord("a") + k)
                capsules.append(
                    Capsule(
                        name=frame.name + suffix,
                        body=frame.name,
                        p0=_frozen(joint_to_frame.actInv(p0)),
                        p1=_frozen(joint_to_frame.actInv(p1)),
                        radius=radius,
                    )
                )
                joints.append(int(frame.parentJoint))
                points_joint.append((np.asarray(p0, float), np.asarray(p1, float)))

        if not capsules:
            raise RobotModelError(f"{self.urdf_path.name} has no collision geometry")
        self.capsules: tuple[Capsule, ...] = tuple(capsules)
        self.capsule_radii: np.ndarray = np.array([c.radius for c in capsules])
        self._cap_joint = np.array(joints, dtype=int)
        self.capsule_movable: np.ndarray = self._cap_joint != 0
        # end points in the parent joint frame, (c, 3) each
        self._p0_joint = np.array([p[0] for p in points_joint])
        self._p1_joint = np.array([p[1] for p in points_joint])
        self._cap_joint_set = [int(j) for j in np.unique(self._cap_joint)]
        # per-joint world poses gathered by capsule_segments
        self._rot_buf = np.zeros((model.njoints, 3, 3))
        self._trans_buf = np.zeros((model.njoints, 3))

    # ------------------------------------------------------------- kinematics

    def forward(self, q: np.ndarray) -> None:
        """Compute the kinematics of configuration ``q`` (nv,), rad.

        ``computeJointJacobians`` also runs the forward kinematics of the joints;
        ``updateFramePlacements`` adds the link and end-effector frames.
        """
        qv = as_vector(q, "q", self.nv)
        pin.computeJointJacobians(self.model, self.data, qv)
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
