"""The Franka Panda on MuJoCo: the model in ``robots/panda/panda.xml`` seen as a
:class:`~swqp.robots.base.RobotModel`.

The collision capsules are the model's collision geoms (geom group 3); they
mirror ``panda_collision.urdf`` of example-robot-data, link for link. The
self-collision pairs follow the rule of :mod:`swqp.robots.collision_pairs` with
``panda.srdf`` of example-robot-data, as for the URDF Panda.
"""

from __future__ import annotations

from pathlib import Path

import mink
import mujoco
import numpy as np

from swqp._validation import as_vector
from swqp.config import PANDA_A_MAX, SELF_CLEARANCE_M
from swqp.errors import InvalidInputError, RobotModelError
from swqp.robots.base import Capsule, grasp_capsules
from swqp.robots.collision_pairs import read_srdf_disabled, self_collision_pairs

#: default model file, relative to the repository root
DEFAULT_XML_PATH = Path(__file__).resolve().parents[2] / "robots" / "panda" / "panda.xml"

#: Franka joint velocity limits, rad/s (panda.urdf ``<limit velocity>``, docs/design.md §7.1)
PANDA_V_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])

#: names of the 7 actuated joints
PANDA_JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))

#: MuJoCo geom group holding the collision capsules
COLLISION_GROUP = 3

#: name of the site at the tool centre point (URDF ``panda_hand_tcp``)
EE_SITE = "tcp"

#: name of the keyframe used as :attr:`Panda.q_nominal`
HOME_KEYFRAME = "home"

#: the fixed base: capsules on this body cannot move
BASE_BODY = "panda_link0"


def default_srdf_path() -> Path:
    """``panda.srdf`` of example-robot-data: the link pairs without self-collision rows."""
    from swqp.robots.urdf import example_robot_data_share  # noqa: PLC0415  (Pinocchio)

    folder = example_robot_data_share() / "example-robot-data/robots/panda_description"
    return folder / "srdf/panda.srdf"


def _frozen(array: np.ndarray) -> np.ndarray:
    """A read-only float copy: capsules are shared values, not scratch space."""
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


class Panda:
    """Kinematics of the Franka Panda from its MuJoCo model.

    The model is owned by a :class:`mink.Configuration` (:attr:`configuration`),
    whose ``MjData`` holds the state of the last :meth:`forward` call. Call
    :meth:`forward` first, then read the quantities of that configuration.

    Args:
        model_path: MJCF file; default ``robots/panda/panda.xml`` of the repository.
            It must contain the joints ``panda_joint1..7`` as its first 7 degrees of
            freedom, a site ``tcp`` and collision geoms (capsules or spheres) in
            geom group 3. Other bodies (e.g. mocap obstacles) are allowed.
        srdf_path: SRDF of the link pairs without self-collision rows; default
            :func:`default_srdf_path`.

    Raises:
        RobotModelError: the file is missing, does not compile, or lacks one of
            the elements above.

    Attributes:
        name: ``"panda"``.
        nv: 7.
        joint_names: ``("panda_joint1", ..., "panda_joint7")``.
        q_min, q_max: (7,) joint position limits read from the model, rad.
        v_max: (7,) joint velocity limits, rad/s.
        a_max: (7,) joint acceleration limits, rad/s^2 (:data:`swqp.config.PANDA_A_MAX`).
        q_nominal: (7,) the ``home`` keyframe, rad.
        capsules: collision capsules, end points in their body frame.
        capsule_radii: (c,) m.
        capsule_movable: (c,) False for capsules on the fixed base ``panda_link0``.
        grasp_capsules: (c,) True for the hand's and the fingers' capsules.
        self_collision_pairs: (p, 2) capsule index pairs kept apart by the controller.
        model: the ``mujoco.MjModel``; xml_path: the file it was loaded from.
    """

    name: str = "panda"

    def __init__(
        self, model_path: str | Path | None = None, srdf_path: str | Path | None = None
    ) -> None:
        path = Path(model_path) if model_path is not None else DEFAULT_XML_PATH
        path = path.resolve()
        if not path.is_file():
            raise RobotModelError(
                f"Panda model file not found: {path}. Pass model_path= to point at an MJCF "
                "file, or restore robots/panda/panda.xml in the repository."
            )
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            raise RobotModelError(f"could not load the Panda model {path}: {exc}") from exc

        self.xml_path: Path = path
        self.model: mujoco.MjModel = model
        self.configuration = mink.Configuration(model)
        self._data = self.configuration.data

        self.nv: int = len(PANDA_JOINT_NAMES)
        self.joint_names: tuple[str, ...] = PANDA_JOINT_NAMES
        self._check_joints()

        jnt_ids = [model.joint(n).id for n in PANDA_JOINT_NAMES]
        self.q_min: np.ndarray = model.jnt_range[jnt_ids, 0].copy()
        self.q_max: np.ndarray = model.jnt_range[jnt_ids, 1].copy()
        self.v_max: np.ndarray = PANDA_V_MAX.copy()
        self.a_max: np.ndarray = np.array(PANDA_A_MAX, dtype=float)
        self.q_nominal: np.ndarray = self._home_keyframe()

        self._site_id = self._lookup(mujoco.mjtObj.mjOBJ_SITE, EE_SITE, "site")
        self._read_capsules()

        # Jacobian buffers are (3, model.nv): MuJoCo writes every dof, and the
        # Panda's 7 dofs are the first 7 columns (checked in _check_joints).
        self._jacp = np.zeros((3, model.nv))
        self._jac_ee = np.zeros((6, model.nv))  # rows 0-2 and 3-5 are C-contiguous views
        self._point = np.zeros(3)
        self.srdf_path: Path = Path(srdf_path) if srdf_path is not None else default_srdf_path()
        self.self_collision_pairs: np.ndarray = self._self_pairs()
        self.forward(self.q_nominal)

    # ------------------------------------------------------------------ set-up

    def _lookup(self, obj: mujoco.mjtObj, name: str, kind: str) -> int:
        idx = mujoco.mj_name2id(self.model, obj, name)
        if idx < 0:
            raise RobotModelError(f"{self.xml_path} has no {kind} named {name!r}")
        return int(idx)

    def _check_joints(self) -> None:
        model = self.model
        for k, jname in enumerate(PANDA_JOINT_NAMES):
            jid = self._lookup(mujoco.mjtObj.mjOBJ_JOINT, jname, "joint")
            if model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
                raise RobotModelError(f"{jname} must be a hinge joint")
            if model.jnt_qposadr[jid] != k or model.jnt_dofadr[jid] != k:
                raise RobotModelError(
                    f"{jname} must be degree of freedom {k} of the model (the Panda's "
                    f"joints come first); it is at qpos {model.jnt_qposadr[jid]}"
                )
            if not model.jnt_limited[jid]:
                raise RobotModelError(f"{jname} has no range; give it the Franka limits")

    def _home_keyframe(self) -> np.ndarray:
        key_id = self._lookup(mujoco.mjtObj.mjOBJ_KEY, HOME_KEYFRAME, "keyframe")
        return self.model.key_qpos[key_id, : self.nv].copy()

    def _read_capsules(self) -> None:
        """Collect the collision geoms as capsules in their body frame.

        A MuJoCo capsule's segment runs along its local z axis, from
        ``-half_length`` to ``+half_length`` about the geom position; a sphere is
        a capsule with ``p0 = p1``.
        """
        model = self.model
        base_id = self._lookup(mujoco.mjtObj.mjOBJ_BODY, BASE_BODY, "body")
        capsules: list[Capsule] = []
        geom_ids: list[int] = []
        for gid in range(model.ngeom):
            if model.geom_group[gid] != COLLISION_GROUP:
                continue
            gtype = model.geom_type[gid]
            if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
                half = float(model.geom_size[gid, 1])
            elif gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
                half = 0.0
            else:
                continue
            name = model.geom(gid).name
            if not name:
                raise RobotModelError(
                    f"collision geom {gid} of {self.xml_path} has no name; name it after its link"
                )
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, model.geom_quat[gid])
            axis = rot.reshape(3, 3)[:, 2]
            pos = model.geom_pos[gid]
            body = int(model.geom_bodyid[gid])
            capsules.append(
                Capsule(
                    name=name,
                    body=model.body(body).name,
                    p0=_frozen(pos - half * axis),
                    p1=_frozen(pos + half * axis),
                    radius=float(model.geom_size[gid, 0]),
                )
            )
            geom_ids.append(gid)
        if not capsules:
            raise RobotModelError(
                f"{self.xml_path} has no capsule or sphere geoms in group {COLLISION_GROUP}"
            )
        self.capsules: tuple[Capsule, ...] = tuple(capsules)
        self.capsule_radii: np.ndarray = np.array([c.radius for c in capsules])
        self._cap_geom = np.array(geom_ids)
        self._cap_body = model.geom_bodyid[self._cap_geom].astype(int)
        self._cap_half = model.geom_size[self._cap_geom, 1].copy()
        self._cap_half[model.geom_type[self._cap_geom] == mujoco.mjtGeom.mjGEOM_SPHERE] = 0.0
        self.capsule_movable: np.ndarray = self._cap_body != base_id
        self.grasp_capsules: np.ndarray = grasp_capsules(self.capsules)
        # one Jacobian buffer pair per capsule body, and the views MuJoCo writes into,
        # made once: capsule_jacobians then costs one mj_jacBody per body asked for
        bodies, self._cap_slot = np.unique(self._cap_body, return_inverse=True)
        self._jac_bodies: list[int] = bodies.tolist()
        self._jac_buffer = np.zeros((len(bodies), 2, 3, model.nv))
        self._jac_views = [(pair[0], pair[1]) for pair in self._jac_buffer]

    def _self_pairs(self) -> np.ndarray:
        """Self-collision pairs at ``q_nominal``: a capsule moves with the root of its
        body's weld group (the body and its jointless children), which moves with its
        parent body's group."""
        model = self.model
        self.forward(self.q_nominal)
        weld = model.body_weldid
        movers = weld[self._cap_body]
        parents = {int(w): int(weld[model.body_parentid[w]]) for w in set(movers.tolist())}
        return self_collision_pairs(
            self.capsules, movers, parents, self.capsule_movable, self.capsule_segments(),
            SELF_CLEARANCE_M, read_srdf_disabled(self.srdf_path),
        )  # fmt: skip

    # ------------------------------------------------------------- kinematics

    def forward(self, q: np.ndarray) -> None:
        """Compute the kinematics of configuration ``q``: (7,) joint angles, rad.

        Runs ``mj_kinematics`` and ``mj_comPos`` only (what frames and Jacobians
        need). Raises :class:`~swqp.errors.InvalidInputError` on a wrong shape or a
        non-finite value.
        """
        self._data.qpos[: self.nv] = as_vector(q, "q", self.nv)
        mujoco.mj_kinematics(self.model, self._data)
        mujoco.mj_comPos(self.model, self._data)

    def ee_position(self) -> np.ndarray:
        """(3,) world position of the tool centre point (site ``tcp``), m. A copy."""
        return self._data.site_xpos[self._site_id].copy()

    def ee_rotation(self) -> np.ndarray:
        """(3, 3) world orientation of the hand frame at the tool centre point. A copy."""
        return self._data.site_xmat[self._site_id].reshape(3, 3).copy()

    def ee_jacobian(self) -> np.ndarray:
        """(6, 7) Jacobian of the tool centre point, world frame: rows 0-2 map
        qdot (rad/s) to its linear velocity (m/s), rows 3-5 to the hand's angular
        velocity (rad/s). A new array."""
        jac = self._jac_ee
        mujoco.mj_jacSite(self.model, self._data, jac[:3], jac[3:], self._site_id)
        return jac[:, : self.nv].copy()

    def capsule_segments(self) -> tuple[np.ndarray, np.ndarray]:
        """World end points ``(p0, p1)``, each (c, 3) in m, of every capsule's
        segment, in the order of :attr:`capsules`. New arrays."""
        center = self._data.geom_xpos[self._cap_geom]
        # column 2 of each row-major geom_xmat: the capsule axis in the world
        offset = self._data.geom_xmat[self._cap_geom, 2::3] * self._cap_half[:, None]
        return center - offset, center + offset

    def capsule_world(
        self, q: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World capsules ``(p0, p1, radii)`` with shapes (c, 3), (c, 3), (c,), in m.

        With ``q`` given, runs :meth:`forward` first (so it changes the state);
        otherwise uses the last configuration.
        """
        if q is not None:
            self.forward(q)
        p0, p1 = self.capsule_segments()
        return p0, p1, self.capsule_radii.copy()

    def point_jacobian(
        self, capsule_index: int, point: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """(3, 7) translational Jacobian of the world ``point`` (3,), m, moving
        rigidly with the body of capsule ``capsule_index``: maps qdot (rad/s) to the
        point's velocity (m/s), world frame.

        Written into ``out`` (a C-contiguous float (3, 7) array) when given, which
        avoids an allocation; otherwise returned as a new array. Zero for a
        capsule on the fixed base.
        """
        if not 0 <= capsule_index < len(self.capsules):
            raise InvalidInputError(
                f"capsule_index must be in [0, {len(self.capsules)}), got {capsule_index}"
            )
        if np.shape(point) != (3,):
            raise InvalidInputError(f"point must have shape (3,), got {np.shape(point)}")
        p = self._point
        p[:] = point  # mj_jac needs a contiguous float64 (3,) array
        body = int(self._cap_body[capsule_index])
        if out is not None and self.model.nv == self.nv:
            mujoco.mj_jac(self.model, self._data, out, None, p, body)
            return out
        mujoco.mj_jac(self.model, self._data, self._jacp, None, p, body)
        if out is None:
            return self._jacp[:, : self.nv].copy()
        out[:] = self._jacp[:, : self.nv]
        return out

    @property
    def workspace_center(self) -> np.ndarray:
        """(3,) the shoulder (joint 2 axis at (0, 0, 0.333) m): centre of the reach ball."""
        return np.array([0.0, 0.0, 0.333])

    def capsule_jacobians(
        self, capsules: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Jacobians of capsule bodies at their origins, for batched point Jacobians.

        Args:
            capsules: (c',) capsule indices to evaluate, in the order wanted,
                repeats allowed (e.g. one per distance row); ``None`` = every capsule
                (c' = c). Each distinct body costs one ``mj_jacBody``, so asking only
                for the capsules of the active rows saves one per other body.

        Returns:
            origins (c', 3), m; jv (c', 3, nv) linear and jw (c', 3, nv) angular
            Jacobians, world frame. The Jacobian of a world point w fixed to the
            body of the i-th requested capsule is ``jv[i] - skew(w - origins[i]) @
            jw[i]``. New arrays.
        """
        caps = slice(None) if capsules is None else capsules
        slots = self._cap_slot[caps]
        for slot in set(slots.tolist()):
            jacp, jacr = self._jac_views[slot]
            mujoco.mj_jacBody(self.model, self._data, jacp, jacr, self._jac_bodies[slot])
        jac = self._jac_buffer[slots, :, :, : self.nv]  # a gather: new arrays
        return self._data.xpos[self._cap_body[caps]], jac[:, 0], jac[:, 1]

    def __repr__(self) -> str:
        return f"Panda(xml_path={str(self.xml_path)!r}, capsules={len(self.capsules)})"
