"""A MuJoCo model of a :class:`~swqp.robots.urdf.UrdfRobot`, for :func:`swqp.simulate`.

MuJoCo compiles the URDF itself (``mujoco.MjSpec.from_file``); swqp prepares the file
and completes the model:

* every ``package://`` and relative mesh path is resolved (the robot's
  ``package_dirs``), and a mesh MuJoCo cannot read (COLLADA ``.dae``, ...) is replaced
  by an STL copy converted with trimesh (:func:`swqp.robots.mesh_files.mujoco_mesh`);
  ``<visual>`` elements are dropped (MuJoCo only keeps the collision shapes, shown
  as the arm's look, in geom group 2);
* static links stay bodies (``fusestatic="false"``), so that the end-effector frame
  and every capsule's link exist by name;
* joints the robot locks are removed, their child bodies fixed at the locked position
  (with the equality constraints of URDF ``<mimic>`` joints that couple them);
* each actuated joint gets the robot's limits as its range, the damping and armature
  of ``panda.xml`` (1 N m s/rad, 0.1 kg m^2: light wrist links stay well conditioned
  at the 1 ms step; the tracking law cancels the damping) unless the URDF gives
  larger ones, and a torque motor limited to the URDF's effort;
* a site ``tcp`` at the end-effector frame, the robot's collision capsules as
  geoms in group 3 (hidden by default; :class:`swqp.video.VideoOptions` can show
  them) and a keyframe ``home`` at ``q_nominal``.

Nothing collides (``contype = conaffinity = 0``), as in ``panda.xml``. The MJCF is
written to the cache folder, in a folder named after the hash of everything it is
made from.
"""

from __future__ import annotations

import hashlib
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import pinocchio as pin

from swqp.errors import RobotModelError
from swqp.robots.mesh_files import cache_dir, file_digest, mujoco_mesh, write_atomically

if TYPE_CHECKING:
    from swqp.robots.urdf import UrdfRobot

#: version of the conversion, part of the cache key
MJCF_VERSION = 1
#: joint damping, N m s/rad, and rotor inertia, kg m^2, at least (as panda.xml)
JOINT_DAMPING = 1.0
JOINT_ARMATURE = 0.1
#: RGBA of the arm's shapes and of its capsules
ARM_RGBA = (0.82, 0.84, 0.86, 1.0)
CAPSULE_RGBA = (0.9, 0.3, 0.2, 0.35)
#: geom groups: the arm's shapes (shown), its capsules (hidden unless asked for)
VISUAL_GROUP = 2
CAPSULE_GROUP = 3
LIMITED_FALSE = mujoco.mjtLimited.mjLIMITED_FALSE


def resolve_mesh_path(filename: str, urdf_dir: Path, package_dirs: tuple[Path, ...]) -> Path:
    """The file a URDF ``<mesh filename>`` names (``package://``, ``file://`` or a path).

    ``package://pkg/rest`` is ``<dir>/pkg/rest`` for the first package dir that has
    it (Pinocchio's rule), a relative path is relative to the URDF's folder.

    Raises:
        RobotModelError: no such file.
    """
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        for folder in (*package_dirs, urdf_dir):
            candidate = Path(folder) / rest
            if candidate.is_file():
                return candidate.resolve()
        raise RobotModelError(
            f"mesh {filename!r} is in none of the package dirs {[str(d) for d in package_dirs]}"
        )
    path = Path(filename[len("file://") :] if filename.startswith("file://") else filename)
    path = path if path.is_absolute() else urdf_dir / path
    if not path.is_file():
        raise RobotModelError(f"mesh file not found: {path}")
    return path.resolve()


def _prepared_urdf(robot: UrdfRobot) -> str:
    """The URDF text with resolved, MuJoCo-readable meshes and swqp's compiler options."""
    root = ET.parse(robot.urdf_path).getroot()
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
    for mesh in root.iter("mesh"):
        source = resolve_mesh_path(mesh.get("filename", ""), robot.urdf_path.parent,
                                   robot.package_dirs)  # fmt: skip
        mesh.set("filename", str(mujoco_mesh(source)))
    for old in root.findall("mujoco"):
        root.remove(old)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension, "compiler", fusestatic="false", discardvisual="true", strippath="false",
        balanceinertia="true", boundmass="1e-4", boundinertia="1e-6",
    )  # fmt: skip
    return ET.tostring(root, encoding="unicode")


def _quat(rotation: np.ndarray) -> list[float]:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rotation, dtype=float).reshape(9))
    return quat.tolist()


def _lock_joint(spec: mujoco.MjSpec, joint: mujoco.MjsJoint, value: float) -> None:
    """Remove ``joint``, fixing its body where the joint at ``value`` puts it.

    A hinge at ``value`` rotates the body frame about its axis through the joint's
    position (both in the body frame); a slide translates it along the axis.
    """
    body = joint.parent
    axis = np.asarray(joint.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    body_rot = np.empty(9)
    mujoco.mju_quat2Mat(body_rot, np.asarray(body.quat, dtype=float))
    body_rot = body_rot.reshape(3, 3)
    pos = np.asarray(body.pos, dtype=float)
    if joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        turn = np.empty(4)
        mujoco.mju_axisAngle2Quat(turn, axis, value)
        turn_rot = np.empty(9)
        mujoco.mju_quat2Mat(turn_rot, turn)
        turn_rot = turn_rot.reshape(3, 3)
        anchor = np.asarray(joint.pos, dtype=float)
        body.pos = (pos + body_rot @ (anchor - turn_rot @ anchor)).tolist()
        body.quat = _quat(body_rot @ turn_rot)
    elif joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
        body.pos = (pos + body_rot @ (value * axis)).tolist()
    else:
        raise RobotModelError(f"cannot lock joint {joint.name!r} of type {joint.type}")
    spec.delete(joint)


def _tcp_placement(robot: UrdfRobot) -> tuple[str, pin.SE3]:
    """(link body, placement in it) of the end-effector frame: a link moved by the
    same joint (every link is a body of the MJCF)."""
    model = robot.model
    ee = model.frames[model.getFrameId(robot.ee_frame)]
    if ee.type == pin.FrameType.BODY:
        return ee.name, pin.SE3.Identity()
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint == ee.parentJoint:
            return frame.name, frame.placement.inverse() * ee.placement
    raise RobotModelError(f"no link carries the end-effector frame {robot.ee_frame!r}")


def build_spec(robot: UrdfRobot, urdf_file: Path) -> mujoco.MjSpec:
    """The completed MuJoCo spec of ``robot`` from its prepared URDF (module docstring)."""
    try:
        spec = mujoco.MjSpec.from_file(str(urdf_file))
    except ValueError as exc:
        raise RobotModelError(f"MuJoCo could not compile {robot.urdf_path}: {exc}") from exc
    spec.modelname = robot.name
    # MuJoCo drops the geoms that collide with nothing when discardvisual is on:
    # every geom here, once made visual-only below
    spec.compiler.discardvisual = False
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for geom in spec.geoms:
        geom.contype = geom.conaffinity = 0
        geom.group = VISUAL_GROUP
        geom.rgba = list(ARM_RGBA)
    actuated = dict(zip(robot.joint_names, range(robot.nv), strict=True))
    locked = {joint.name for joint in spec.joints if joint.name not in actuated}
    for equality in list(spec.equalities):  # URDF mimic joints couple locked joints
        if {equality.name1, equality.name2} & locked:
            spec.delete(equality)
    for joint in list(spec.joints):
        if joint.name in locked:
            _lock_joint(spec, joint, float(robot.locked_positions.get(joint.name, 0.0)))
    for name, k in actuated.items():
        joint = spec.joint(name)
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.range = [float(robot.q_min[k]), float(robot.q_max[k])]
        joint.damping = [max(float(joint.damping[0]), JOINT_DAMPING)] + list(joint.damping[1:])
        joint.armature = max(float(joint.armature), JOINT_ARMATURE)
        effort = float(robot.effort_limits[k])
        limited = effort > 0.0 and math.isfinite(effort)
        spec.add_actuator(
            name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE if limited else LIMITED_FALSE,
            ctrlrange=[-effort, effort] if limited else [0.0, 0.0],
        )  # fmt: skip
    link, placement = _tcp_placement(robot)
    spec.body(link).add_site(
        name="tcp", pos=placement.translation.tolist(), quat=_quat(placement.rotation)
    )
    for capsule in robot.capsules:
        body = spec.body(capsule.body)
        if body is None:
            raise RobotModelError(f"the MJCF of {robot.name} has no body {capsule.body!r}")
        common = dict(name=f"capsule_{capsule.name}", group=CAPSULE_GROUP, contype=0,
                      conaffinity=0, rgba=list(CAPSULE_RGBA), mass=0.0)  # fmt: skip
        size = [capsule.radius, 0.0, 0.0]
        if np.allclose(capsule.p0, capsule.p1):
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=size, pos=capsule.p0.tolist(),
                          **common)  # fmt: skip
        else:
            ends = [*capsule.p0.tolist(), *capsule.p1.tolist()]
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=size, fromto=ends, **common)
    spec.add_key(name="home", qpos=robot.q_nominal.tolist())
    return spec


def write_mjcf(robot: UrdfRobot) -> Path:
    """Write the MJCF of ``robot`` into the cache folder (once per content) and return it."""
    text = _prepared_urdf(robot)
    capsules = [(c.name, c.body, c.p0.tolist(), c.p1.tolist(), c.radius) for c in robot.capsules]
    key = hashlib.sha256(
        repr((MJCF_VERSION, text, file_digest(robot.urdf_path), robot.name, robot.joint_names,
              sorted(robot.locked_positions.items()), robot.ee_frame, robot.q_min.tolist(),
              robot.q_max.tolist(), robot.q_nominal.tolist(), capsules)).encode()
    ).hexdigest()[:24]  # fmt: skip
    folder = cache_dir() / "mjcf" / key
    target = folder / f"{robot.name}.xml"
    if target.is_file():
        return target
    urdf_file = folder / f"{robot.name}.urdf"
    write_atomically(urdf_file, lambda tmp: tmp.write_text(text))
    if not urdf_file.is_file():
        raise RobotModelError(
            f"could not write into {folder}; set SWQP_CACHE_DIR to a writable folder"
        )
    spec = build_spec(robot, urdf_file)
    try:
        spec.compile()
    except ValueError as exc:
        raise RobotModelError(f"MuJoCo could not compile the model of {robot.name}: {exc}") from exc
    xml = spec.to_xml()
    write_atomically(target, lambda tmp: tmp.write_text(xml))
    return target
