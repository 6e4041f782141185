"""Work-cell scenes from MoveIt and MuJoCo, read as named swqp obstacles.

Two readers, one result: a list of :class:`~swqp.geometry.base.Obstacle` values in
the robot base frame, each named after the object it came from.

* :func:`load_moveit_scene` reads a ``moveit_msgs/PlanningScene`` (or its
  ``PlanningSceneWorld``) saved as YAML or JSON, or already parsed into a dict;
* :func:`load_mjcf_scene` compiles an MJCF world with MuJoCo and reads the geoms
  that do not belong to the robot.

Frames. A scene's poses are in its own frame S. ``base_pose`` is the pose
:math:`T_{SB}` of the robot base B in S, and every obstacle is returned in B:
:math:`T_{BO} = T_{SB}^{-1}\\, T_{SO}`. A MoveIt shape's pose composes as
:math:`T_{SO} = T_{S,\\text{object}}\\, T_{\\text{object},\\text{shape}}`.

Bad input (a missing or malformed field, an unreadable file) raises
:class:`~swqp.errors.SceneError` naming the file, the object and the field; a bad
``base_pose`` argument raises :class:`~swqp.errors.InvalidInputError`. See
docs/scenes.md for the conventions of every field.
"""

from __future__ import annotations

import json
import math
import numbers
import re
import stat
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import yaml

from swqp._validation import as_rotation, as_vector
from swqp.errors import InvalidInputError, InvalidObstacleError, SceneError
from swqp.geometry import Box, Capsule, Cylinder, Ellipsoid, Obstacle, Polytope, Sphere

__all__ = ["load_mjcf_scene", "load_moveit_scene"]

#: shape_msgs/SolidPrimitive type constants
_PRIMITIVE_TYPES = {1: "BOX", 2: "SPHERE", 3: "CYLINDER", 4: "CONE"}
#: moveit_msgs/CollisionObject operation constants
_OPERATIONS = {0: "ADD", 1: "REMOVE", 2: "APPEND", 3: "MOVE"}
#: one shape of a collision object: (swqp kind, 4x4 pose in the scene frame, swqp
#: size as :func:`_obstacle` takes it, the field it came from for messages)
_Shape = tuple[str, np.ndarray, np.ndarray, str]


# ====================================================================== frames
def _homogeneous(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """The 4x4 rigid transform with ``rotation`` (3x3) and ``position`` (3,)."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = position
    return out


def _quaternion_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix of the unit quaternion w + x i + y j + z k (Hamilton)."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _base_transform(base_pose: object) -> np.ndarray:
    """``base_pose`` (4x4, or (position, quaternion w,x,y,z / 3x3 rotation)) as 4x4."""
    if base_pose is None:
        return np.eye(4)
    name = "base_pose"
    if isinstance(base_pose, (tuple, list)) and len(base_pose) == 2:
        position = as_vector(base_pose[0], f"{name} position", 3)
        if _shape(base_pose[1]) == (3, 3):
            return _homogeneous(position, as_rotation(base_pose[1], 3, f"{name} rotation"))
        q = as_vector(base_pose[1], f"{name} quaternion (w, x, y, z)", 4)
        norm = float(np.linalg.norm(q))
        if norm < 1e-9:
            raise InvalidInputError(f"{name} quaternion (w, x, y, z) must not be zero")
        return _homogeneous(position, _quaternion_matrix(*(q / norm)))
    if _shape(base_pose) != (4, 4):
        raise InvalidInputError(
            f"{name} must be a 4x4 matrix or a pair (position (3,), quaternion w,x,y,z (4,) "
            f"or rotation (3, 3)), got {base_pose!r:.80}"
        )
    rows = [as_vector(row, f"{name} row {i}", 4) for i, row in enumerate(base_pose)]  # type: ignore[arg-type]
    out = np.array(rows)
    if not np.allclose(out[3], (0.0, 0.0, 0.0, 1.0)):
        raise InvalidInputError(f"{name}'s last row must be [0, 0, 0, 1], got {out[3].tolist()}")
    as_rotation(out[:3, :3], 3, f"{name} rotation block")
    return out


def _shape(value: object) -> tuple[int, ...] | None:
    """``np.shape(value)``, or ``None`` for a ragged nest of lists."""
    try:
        return np.shape(value)
    except ValueError:
        return None


def _relative(base: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``pose`` (scene frame) expressed in the base frame: T_SB^-1 T_SO."""
    r, p = base[:3, :3], base[:3, 3]
    inverse = _homogeneous(-r.T @ p, r.T)
    return inverse @ pose


# =============================================================== obstacles
def _obstacle(kind: str, pose: np.ndarray, size: np.ndarray, name: str, where: str) -> Obstacle:
    """The swqp shape of ``kind`` at ``pose`` (4x4, base frame); ``size`` in swqp's terms.

    ``size``: box half extents (3,); sphere radius (1,); cylinder (radius,
    half_height); capsule (radius, half_length); ellipsoid semi-axes (3,); polytope
    (m, 3) vertices in the shape's frame.
    """
    c, r = pose[:3, 3], pose[:3, :3]
    makers: dict[str, Callable[[], Obstacle]] = {
        "box": lambda: Box(c, size, r, name=name),
        "sphere": lambda: Sphere(c, size[0], name=name),
        "cylinder": lambda: Cylinder(c, size[0], size[1], r, name=name),
        "capsule": lambda: Capsule(c, size[0], size[1], r, name=name),
        "ellipsoid": lambda: Ellipsoid(c, size, r, name=name),
        "polytope": lambda: Polytope(size @ r.T + c, name=name),
    }
    try:
        return makers[kind]()
    except InvalidObstacleError as exc:
        raise SceneError(f"{where}: cannot make a {kind} obstacle: {exc}") from exc


# ============================================================= file reading
def _regular_file(path: Path, what: str) -> Path:
    """``path`` if it is an existing regular file, else :class:`SceneError`."""
    try:
        mode = path.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):
        raise SceneError(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise SceneError(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from exc
    if stat.S_ISDIR(mode):
        raise SceneError(f"{what} {str(path)!r} is a directory; give a file")
    if not stat.S_ISREG(mode):  # a pipe or a device could block
        raise SceneError(f"{what} {str(path)!r} is not a regular file")
    return path


def _read_document(path: Path) -> object:
    """The parsed YAML or JSON document in ``path`` (JSON for ``.json``, else YAML)."""
    where = repr(str(_regular_file(path, "scene file")))
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneError(f"cannot read scene file {where}: {exc.strerror or exc}") from exc
    if b"\0" in raw:
        raise SceneError(f"scene file {where} is a binary file, not YAML or JSON text")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"scene file {where} is not UTF-8 text (offset {exc.start})") from exc
    try:
        if path.suffix.lower() == ".json":
            return json.loads(text)
        return yaml.safe_load(text)
    except json.JSONDecodeError as exc:
        raise SceneError(f"scene file {where} is not valid JSON: {exc}") from exc
    except yaml.YAMLError as exc:
        raise SceneError(f"scene file {where} is not valid YAML: {exc}") from exc
    except RecursionError as exc:
        raise SceneError(f"scene file {where} is nested too deeply") from exc


# ========================================================== field checking
def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _number(value: object, where: str) -> float:
    """``value`` as a finite float; anything else is a :class:`SceneError`."""
    if not _is_number(value):
        hint = ""
        if isinstance(value, str):
            try:
                float(value)
                # PyYAML reads YAML 1.1, where 1e-3 (no dot) is a string
                hint = " (a string; write it as a plain number, e.g. 1.0e-3 rather than 1e-3)"
            except ValueError:
                pass
        raise SceneError(f"{where} must be a number, got {value!r}{hint}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except OverflowError:  # an integer of hundreds of digits
        x = math.inf
    if not math.isfinite(x):
        raise SceneError(f"{where} must be finite, got {value!r:.40}")
    return x


def _mapping(value: object, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise SceneError(f"{where} must be a mapping, got {type(value).__name__} {value!r:.60}")
    return value


def _sequence(value: object, where: str) -> Sequence[Any]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise SceneError(f"{where} must be a list, got {type(value).__name__} {value!r:.60}")
    return value  # type: ignore[return-value]


def _field(mapping: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in mapping:
        raise SceneError(f"{where} is missing the field {key!r}")
    return mapping[key]


def _xyz(value: object, where: str, keys: str = "xyz") -> np.ndarray:
    """A ROS vector / point / quaternion mapping (fields ``keys``) as an array."""
    m = _mapping(value, where)
    return np.array([_number(_field(m, k, where), f"{where}.{k}") for k in keys])


def _ros_pose(value: object, where: str) -> np.ndarray:
    """A geometry_msgs/Pose mapping as 4x4. A missing position is 0; a missing or
    all-zero orientation is the identity (as MoveIt reads a default-built message)."""
    m = _mapping(value, where)
    position = _xyz(m["position"], f"{where}.position") if "position" in m else np.zeros(3)
    if "orientation" not in m:
        return _homogeneous(position, np.eye(3))
    x, y, z, w = _xyz(m["orientation"], f"{where}.orientation", "xyzw")
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm == 0.0:
        return _homogeneous(position, np.eye(3))
    return _homogeneous(position, _quaternion_matrix(w / norm, x / norm, y / norm, z / norm))


# ================================================================== MoveIt
def load_moveit_scene(
    path_or_dict: str | Path | Mapping[str, Any], base_pose: object = None
) -> list[Obstacle]:
    """Read the collision objects of a MoveIt planning scene as obstacles.

    Args:
        path_or_dict: a ``.yaml`` / ``.yml`` / ``.json`` file holding a
            ``moveit_msgs/PlanningScene`` (objects under ``world.collision_objects``)
            or a ``PlanningSceneWorld`` (objects under ``collision_objects``), or the
            parsed document itself.
        base_pose: pose of the robot base in the scene frame: a 4x4 matrix, or a pair
            (position (3,) m, quaternion (w, x, y, z) or 3x3 rotation); ``None`` for
            the identity.

    Returns:
        The obstacles, in the robot base frame, in file order. Each is named after its
        object's ``id``; an object of several shapes gives ``id/0``, ``id/1``, ...
        (primitives first, then meshes). BOX -> :class:`Box` (half extents = dims/2),
        SPHERE -> :class:`Sphere`, CYLINDER [height, radius] -> :class:`Cylinder`
        along the shape's z axis, mesh -> :class:`Polytope` (its convex hull).
        REMOVE objects (and the earlier objects of the same id) and planes are skipped.

    Raises:
        SceneError: an unreadable or malformed file, a missing or malformed field,
            a CONE or unknown primitive type, an unsupported operation, or objects in
            several frames; the message names the object and the field.
        InvalidInputError: a malformed ``base_pose``.
    """
    base = _base_transform(base_pose)
    if isinstance(path_or_dict, Mapping):
        document: object = path_or_dict
        source = "<dict>"
    elif isinstance(path_or_dict, (str, Path)):
        path = Path(path_or_dict).expanduser()
        source = str(path)
        document = _read_document(path)
    else:
        raise SceneError(
            f"load_moveit_scene takes a file path or a dict, got {type(path_or_dict).__name__}"
        )
    scene = _mapping(document, f"{source}: the document")
    if "world" in scene:
        world = _mapping(scene["world"], f"{source}: world")
        objects = _field(world, "collision_objects", f"{source}: world")
        objects = _sequence(objects, f"{source}: world.collision_objects")
    elif "collision_objects" in scene:
        objects = _sequence(scene["collision_objects"], f"{source}: collision_objects")
    else:
        raise SceneError(
            f"{source}: no collision objects found; expected a PlanningScene with "
            "'world.collision_objects' or a PlanningSceneWorld with 'collision_objects'"
        )

    shapes: dict[str, list[_Shape]] = {}
    frames: dict[str, str] = {}
    for i, item in enumerate(objects):
        where = f"{source}: collision_objects[{i}]"
        obj = _mapping(item, where)
        object_id = _field(obj, "id", where)
        if not isinstance(object_id, str) or not object_id:
            raise SceneError(f"{where}.id must be a non-empty string, got {object_id!r}")
        where = f"{source}: collision object {object_id!r}"
        operation = _operation(obj.get("operation", 0), f"{where}.operation")
        if operation == "REMOVE":
            shapes.pop(object_id, None)
            continue
        if operation == "MOVE":
            raise SceneError(
                f"{where}.operation is MOVE, which a scene file cannot apply; give the "
                "object with operation ADD at its new pose"
            )
        frame = _frame_id(obj, where)
        if frame:
            frames.setdefault(frame, object_id)
        found = _object_shapes(obj, where)
        if operation == "APPEND":
            shapes.setdefault(object_id, []).extend(found)
        else:
            shapes[object_id] = found
    if len(frames) > 1:
        listed = ", ".join(f"{f!r} (object {o!r})" for f, o in frames.items())
        raise SceneError(
            f"{source}: objects are given in several frames: {listed}; swqp reads one "
            "scene frame, so transform them into one first"
        )

    obstacles: list[Obstacle] = []
    for object_id, parts in shapes.items():
        for k, (kind, pose, size, where) in enumerate(parts):
            name = object_id if len(parts) == 1 else f"{object_id}/{k}"
            obstacles.append(_obstacle(kind, _relative(base, pose), size, name, where))
    return obstacles


def _operation(value: object, where: str) -> str:
    """ADD, REMOVE, APPEND or MOVE from an int code, a name, or a one-byte string."""
    if isinstance(value, bytes) and len(value) == 1:
        value = value[0]
    if isinstance(value, str) and re.fullmatch(r"b'\\x0[0-3]'", value):
        value = int(value[-2])  # ``ros2 topic echo`` prints a byte as b'\x00'
    if isinstance(value, str) and value.upper() in _OPERATIONS.values():
        return value.upper()
    if isinstance(value, numbers.Integral) and not isinstance(value, bool) and value in _OPERATIONS:
        return _OPERATIONS[int(value)]
    raise SceneError(f"{where} must be ADD (0), REMOVE (1), APPEND (2) or MOVE (3), got {value!r}")


def _frame_id(obj: Mapping[str, Any], where: str) -> str:
    if "header" not in obj:
        return ""
    header = _mapping(obj["header"], f"{where}.header")
    frame = header.get("frame_id", "")
    if not isinstance(frame, str):
        raise SceneError(f"{where}.header.frame_id must be a string, got {frame!r}")
    return frame.lstrip("/")


def _object_shapes(obj: Mapping[str, Any], where: str) -> list[_Shape]:
    """(swqp kind, pose in the scene frame, swqp size) for each shape of one object."""
    pose = _ros_pose(obj["pose"], f"{where}.pose") if "pose" in obj else np.eye(4)
    out = []
    for field, poses_field, reader in (
        ("primitives", "primitive_poses", _primitive),
        ("meshes", "mesh_poses", _mesh),
    ):
        items = _sequence(obj.get(field, []), f"{where}.{field}")
        poses = _sequence(obj.get(poses_field, [{}] * len(items)), f"{where}.{poses_field}")
        if len(poses) != len(items):
            raise SceneError(
                f"{where}: {poses_field} has {len(poses)} entries for {len(items)} {field}; "
                "give one pose per shape"
            )
        for j, (item, shape_pose) in enumerate(zip(items, poses, strict=True)):
            relative = _ros_pose(shape_pose, f"{where}.{poses_field}[{j}]")
            kind, size = reader(item, f"{where}.{field}[{j}]")
            out.append((kind, pose @ relative, size, f"{where}.{field}[{j}]"))
    return out


def _primitive(value: object, where: str) -> tuple[str, np.ndarray]:
    """A shape_msgs/SolidPrimitive as (swqp kind, swqp size)."""
    prim = _mapping(value, where)
    raw_type = _field(prim, "type", where)
    if isinstance(raw_type, str) and raw_type.upper() in _PRIMITIVE_TYPES.values():
        kind = raw_type.upper()
    elif isinstance(raw_type, numbers.Integral) and not isinstance(raw_type, bool):
        kind = _PRIMITIVE_TYPES.get(int(raw_type), "")
    else:
        kind = ""
    if not kind:
        raise SceneError(
            f"{where}.type: unknown primitive type {raw_type!r}; expected BOX (1), "
            "SPHERE (2), CYLINDER (3) or CONE (4)"
        )
    if kind == "CONE":
        raise SceneError(
            f"{where}: cones are not supported; replace the CONE by a CYLINDER or a mesh "
            "that contains it"
        )
    layout = {"BOX": "[x, y, z]", "SPHERE": "[radius]", "CYLINDER": "[height, radius]"}[kind]
    dims = _sequence(_field(prim, "dimensions", where), f"{where}.dimensions")
    if len(dims) != len(layout.split(",")):
        raise SceneError(
            f"{where}.dimensions of a {kind} must be {layout} "
            f"({len(layout.split(','))} numbers), got {len(dims)}: {list(dims)!r}"
        )
    size = np.array([_number(d, f"{where}.dimensions[{k}]") for k, d in enumerate(dims)])
    if np.any(size <= 0.0):
        raise SceneError(
            f"{where}.dimensions of a {kind} {layout} must be > 0, got {size.tolist()}"
        )
    if kind == "BOX":
        return "box", size / 2.0  # full edge lengths -> half extents
    if kind == "SPHERE":
        return "sphere", size
    return "cylinder", np.array([size[1], size[0] / 2.0])  # -> (radius, half height)


def _mesh(value: object, where: str) -> tuple[str, np.ndarray]:
    """A shape_msgs/Mesh as ("polytope", vertices (m, 3) the triangles use)."""
    mesh = _mapping(value, where)
    raw = _sequence(_field(mesh, "vertices", where), f"{where}.vertices")
    vertices = np.array([_point(v, f"{where}.vertices[{k}]") for k, v in enumerate(raw)])
    if "triangles" in mesh:
        triangles = _sequence(mesh["triangles"], f"{where}.triangles")
        used = set()
        for k, tri in enumerate(triangles):
            used.update(_triangle(tri, len(vertices), f"{where}.triangles[{k}]"))
        if triangles:
            vertices = vertices[sorted(used)]
    if len(vertices) < 4:
        raise SceneError(f"{where}: a mesh needs at least 4 vertices, got {len(vertices)}")
    return "polytope", vertices


def _point(value: object, where: str) -> np.ndarray:
    """A geometry_msgs/Point mapping {x, y, z} (or a list [x, y, z])."""
    if isinstance(value, Mapping):
        return _xyz(value, where)
    items = _sequence(value, where)
    if len(items) != 3:
        raise SceneError(f"{where} must be {{x, y, z}} or 3 numbers, got {len(items)}")
    return np.array([_number(v, f"{where}[{k}]") for k, v in enumerate(items)])


def _triangle(value: object, count: int, where: str) -> list[int]:
    """A shape_msgs/MeshTriangle {vertex_indices: [a, b, c]} (or [a, b, c])."""
    if isinstance(value, Mapping):
        value = _field(value, "vertex_indices", where)
        where = f"{where}.vertex_indices"
    items = _sequence(value, where)
    if len(items) != 3:
        raise SceneError(f"{where} must hold 3 vertex indices, got {len(items)}")
    for k, index in enumerate(items):
        if not isinstance(index, numbers.Integral) or isinstance(index, bool):
            raise SceneError(f"{where}[{k}] must be an integer vertex index, got {index!r}")
        if not 0 <= index < count:
            raise SceneError(f"{where}[{k}] = {index} is not a vertex index (0..{count - 1})")
    return [int(i) for i in items]


# ==================================================================== MJCF
def load_mjcf_scene(
    path: str | Path,
    base_pose: object = None,
    exclude_bodies: str | Sequence[str] = (),
    collision_only: bool = False,
) -> list[Obstacle]:
    """Read the static geoms of an MJCF world as obstacles.

    The file is compiled by MuJoCo (``mujoco.MjModel.from_xml_path``) and posed by
    ``mj_forward`` at ``qpos0``; geom poses are read in the world frame.

    A geom is loaded when its body is static: neither the body nor any ancestor has a
    joint (the world body, bodies welded to it, and mocap bodies, at their current
    pose). The robot, and any body with a free joint, is thereby left out.

    Args:
        path: the MJCF file.
        base_pose: pose of the robot base in the MJCF world frame: a 4x4 matrix, or a
            pair (position (3,) m, quaternion (w, x, y, z) or 3x3 rotation); ``None``
            for the identity.
        exclude_bodies: body-name prefixes; the geoms of a body whose name, or the
            name of an ancestor other than the world body, starts with one are skipped.
        collision_only: skip the geoms that collide with nothing (``contype`` and
            ``conaffinity`` both 0: MuJoCo's visual-only geoms). Off by default, as
            swqp's own scenes make their obstacles visual-only.

    Returns:
        The obstacles in the robot base frame, in geom order, named after the geom, or
        ``body/k`` (the body's k-th geom) for an unnamed geom. box, sphere, cylinder,
        capsule, ellipsoid -> the swqp shape of the same size; mesh -> the
        :class:`Polytope` of its vertices' convex hull. Planes are skipped.

    Raises:
        SceneError: a missing or unreadable file, one MuJoCo cannot compile, or a
            static height field or SDF geom (not convex primitives).
        InvalidInputError: a malformed ``base_pose`` or ``exclude_bodies``.
    """
    base = _base_transform(base_pose)
    prefixes = (exclude_bodies,) if isinstance(exclude_bodies, str) else tuple(exclude_bodies)
    if not all(isinstance(p, str) for p in prefixes):
        raise InvalidInputError(f"exclude_bodies must be strings, got {exclude_bodies!r}")
    file = _regular_file(Path(path).expanduser(), "MJCF file")
    try:
        model = mujoco.MjModel.from_xml_path(str(file))
    except (ValueError, mujoco.FatalError) as exc:
        raise SceneError(f"MuJoCo cannot load the MJCF file {str(file)!r}: {exc}") from exc
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    skipped = _skipped_bodies(model, prefixes)
    geom = mujoco.mjtGeom
    kinds = {
        int(geom.mjGEOM_BOX): "box",
        int(geom.mjGEOM_SPHERE): "sphere",
        int(geom.mjGEOM_CYLINDER): "cylinder",
        int(geom.mjGEOM_CAPSULE): "capsule",
        int(geom.mjGEOM_ELLIPSOID): "ellipsoid",
        int(geom.mjGEOM_MESH): "polytope",
    }
    obstacles: list[Obstacle] = []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if skipped[body]:
            continue
        if collision_only and model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue
        body_name = model.body(body).name or f"body{body}"
        name = model.geom(g).name or f"{body_name}/{g - int(model.body_geomadr[body])}"
        where = f"{file}: geom {name!r} (body {body_name!r})"
        gtype = int(model.geom_type[g])
        if gtype == geom.mjGEOM_PLANE:
            continue  # an unbounded floor or wall, not a convex obstacle
        if gtype not in kinds:
            raise SceneError(
                f"{where}: {mujoco.mjtGeom(gtype).name[7:].lower()} geoms are not supported; "
                "remove it or put it in a body listed in exclude_bodies"
            )
        kind = kinds[gtype]
        size = np.array(model.geom_size[g], dtype=float)
        if kind == "polytope":
            mesh = int(model.geom_dataid[g])
            start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
            size = np.array(model.mesh_vert[start : start + count], dtype=float)
        pose = _homogeneous(data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3))
        obstacles.append(_obstacle(kind, _relative(base, pose), size, name, where))
    return obstacles


def _skipped_bodies(model: mujoco.MjModel, prefixes: tuple[str, ...]) -> list[bool]:
    """Per body: True when it moves (it or an ancestor has a joint) or is excluded.

    Bodies are numbered parents first, so one pass sees a parent before its children.
    """
    skipped = [False] * model.nbody
    for b in range(1, model.nbody):
        parent = int(model.body_parentid[b])
        excluded = any(model.body(b).name.startswith(p) for p in prefixes)
        skipped[b] = skipped[parent] or model.body_jntnum[b] > 0 or excluded
    skipped[0] = any("world".startswith(p) for p in prefixes) if prefixes else False
    return skipped
