"""Scene import: MoveIt planning scenes and MJCF worlds read as named obstacles.

The loaded obstacles are checked against independent references: MuJoCo's own
distance (``mj_geomDistance`` to a tiny probe sphere) for an MJCF holding the same
shapes written by hand in MuJoCo's conventions, and poses worked out by hand.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

import swqp
from swqp import Box, Capsule, Cylinder, Ellipsoid, Polytope, SceneError, Sphere
from swqp.errors import InvalidInputError

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
MOVEIT_YAML = DATA / "moveit_scene.yaml"
MOVEIT_JSON = DATA / "moveit_scene.json"
MOVEIT_REFERENCE = DATA / "moveit_scene_reference.xml"
WORK_CELL = DATA / "work_cell.xml"
PROBE_RADIUS_M = 0.001

MOVEIT_NAMES = [
    "table/0", "table/1", "bottle", "ball", "bracket/0", "bracket/1", "shelf/0", "shelf/1",
]  # fmt: skip
MOVEIT_KINDS = [Box, Cylinder, Cylinder, Sphere, Box, Polytope, Box, Sphere]
CELL_NAMES = ["table", "world/2", "table_skin", "shelf/0", "shelf/1", "lamp", "hopper", "marker"]
CELL_KINDS = [Box, Cylinder, Box, Box, Capsule, Ellipsoid, Polytope, Sphere]


# ------------------------------------------------------------------ helpers
def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _transform(position: object, rotation: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, position
    return out


def _apply(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ transform[:3, :3].T + transform[:3, 3]


def _probes(obstacle: swqp.Obstacle, rng: np.random.Generator, count: int = 150) -> np.ndarray:
    """Points along random rays from the centre, from 0.3 to 2 times as far as the
    boundary: a third inside, the rest outside."""
    u = rng.normal(size=(count, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    reach = obstacle.radial(u) * rng.uniform(0.3, 2.0, count)
    return obstacle.center + u * reach[:, None]


def _mujoco_distances(xml: Path, geom: str, points: np.ndarray) -> np.ndarray:
    """MuJoCo's signed distance from each point to ``geom`` (via the probe sphere)."""
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    probe = model.geom("probe").id
    target = model.geom(geom).id
    mocap = model.body_mocapid[model.body("probe").id]
    out = np.empty(len(points))
    for i, p in enumerate(points):
        data.mocap_pos[mocap] = p
        mujoco.mj_kinematics(model, data)
        out[i] = mujoco.mj_geomDistance(model, data, probe, target, 10.0, None) + PROBE_RADIUS_M
    return out


def _assert_matches_mujoco(obstacles: list, xml: Path, scene_from_base: np.ndarray) -> None:
    """Each obstacle's signed distance equals MuJoCo's for its geom (named alike) at
    probe points outside, and both agree on which points are inside."""
    rng = np.random.default_rng(7)
    for obstacle in obstacles:
        local = _probes(obstacle, rng)
        reference = _mujoco_distances(xml, obstacle.name, _apply(scene_from_base, local))
        ours = obstacle.signed_distance(local)
        outside = reference > 1e-3
        inside = reference < -1e-3
        assert outside.sum() > 20 and inside.sum() > 5, obstacle.name
        np.testing.assert_allclose(ours[outside], reference[outside], atol=1e-6)
        assert np.all(ours[inside] < 0.0), obstacle.name


def _minimal_scene() -> dict:
    """One valid collision object of every shape kind, for the bad-field tests."""
    pose = {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}  # fmt: skip
    cube = [{"x": x, "y": y, "z": z} for x in (0.0, 0.1) for y in (0.0, 0.1) for z in (0.0, 0.1)]
    return {
        "world": {
            "collision_objects": [
                {
                    "id": "crate",
                    "header": {"frame_id": "world"},
                    "pose": copy.deepcopy(pose),
                    "primitives": [
                        {"type": 1, "dimensions": [0.2, 0.3, 0.4]},
                        {"type": 3, "dimensions": [0.5, 0.1]},
                    ],
                    "primitive_poses": [copy.deepcopy(pose), copy.deepcopy(pose)],
                    "meshes": [{"vertices": cube, "triangles": [[0, 1, 2], [4, 5, 7]]}],
                    "mesh_poses": [copy.deepcopy(pose)],
                }
            ]
        }
    }


def _crate(scene: dict) -> dict:
    return scene["world"]["collision_objects"][0]


# ------------------------------------------------------------------- MoveIt
def test_moveit_yaml_matches_an_mjcf_of_the_same_shapes():
    obstacles = swqp.load_moveit_scene(MOVEIT_YAML)
    assert [o.name for o in obstacles] == MOVEIT_NAMES
    assert [type(o) for o in obstacles] == MOVEIT_KINDS
    _assert_matches_mujoco(obstacles, MOVEIT_REFERENCE, np.eye(4))


def test_moveit_conventions_worked_out_by_hand():
    shapes = {o.name: o for o in swqp.load_moveit_scene(MOVEIT_YAML)}
    # BOX dimensions are full extents
    np.testing.assert_allclose(shapes["table/0"].half_extents, [0.4, 0.3, 0.02])
    # CYLINDER [height, radius]
    assert shapes["table/1"].radius == pytest.approx(0.03)
    assert shapes["table/1"].half_height == pytest.approx(0.35)
    # nested poses: object 90 deg about x, shape 20 deg about y offset by (0.02, 0, 0.01)
    bottle = shapes["bottle"]
    np.testing.assert_allclose(bottle.center, [0.52, -0.41, 0.8], atol=1e-12)
    a = np.radians(20.0)
    assert abs(bottle.axis @ [np.sin(a), -np.cos(a), 0.0]) == pytest.approx(1.0)
    # a shape pose without orientation, inside an object turned 90 deg about z
    np.testing.assert_allclose(shapes["ball"].center, [0.3, 0.55, 0.6], atol=1e-12)
    assert shapes["ball"].radius == pytest.approx(0.07)


def test_moveit_operations_remove_and_append():
    names = [o.name for o in swqp.load_moveit_scene(MOVEIT_YAML)]
    assert not any(n.startswith("old_crate") for n in names)  # ADD then REMOVE
    assert names[-2:] == ["shelf/0", "shelf/1"]  # ADD then APPEND: one object


def test_moveit_json_and_dict_load_as_the_yaml():
    expected = swqp.load_moveit_scene(MOVEIT_YAML)
    document = yaml.safe_load(MOVEIT_YAML.read_text())
    points = np.random.default_rng(1).uniform(-1.0, 1.0, (50, 3))
    for source in (MOVEIT_JSON, str(MOVEIT_JSON), document):
        loaded = swqp.load_moveit_scene(source)
        assert [o.name for o in loaded] == [o.name for o in expected]
        for a, b in zip(loaded, expected, strict=True):
            assert type(a) is type(b)
            np.testing.assert_allclose(a.signed_distance(points), b.signed_distance(points))


@pytest.mark.parametrize("operation", [1, "REMOVE", "remove", b"\x01", "b'\\x01'"])
def test_operation_forms(operation):
    scene = _minimal_scene()
    removal = {"id": "crate", "operation": operation}
    scene["world"]["collision_objects"].append(removal)
    assert swqp.load_moveit_scene(scene) == []


def test_a_planning_scene_world_and_lenient_forms():
    """A bare PlanningSceneWorld; a zero quaternion is the identity (as in MoveIt);
    vertices and triangles as plain lists; a vertex no triangle uses is ignored."""
    scene = _minimal_scene()
    _crate(scene)["pose"]["orientation"] = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}
    mesh = _crate(scene)["meshes"][0]
    mesh["vertices"] = [[v["x"], v["y"], v["z"]] for v in mesh["vertices"]] + [[5.0, 5.0, 5.0]]
    loaded = swqp.load_moveit_scene(scene["world"])
    assert [o.name for o in loaded] == ["crate/0", "crate/1", "crate/2"]
    np.testing.assert_allclose(loaded[0].rotation, np.eye(3))
    assert np.abs(loaded[2].vertices).max() == pytest.approx(0.1)


def test_base_pose_forms_agree_and_move_the_obstacles():
    angle = 0.7
    scene_from_base = _transform([0.3, -0.2, 0.1], _rz(angle))
    half = angle / 2
    quaternion_wxyz = [np.cos(half), 0.0, 0.0, np.sin(half)]
    forms = [
        scene_from_base,
        scene_from_base.tolist(),
        ([0.3, -0.2, 0.1], quaternion_wxyz),
        ((0.3, -0.2, 0.1), _rz(angle)),
    ]
    points = np.random.default_rng(2).uniform(-1.0, 1.0, (60, 3))
    in_scene = swqp.load_moveit_scene(MOVEIT_YAML)
    assert [o.name for o in swqp.load_moveit_scene(MOVEIT_YAML, np.eye(4))] == MOVEIT_NAMES
    for form in forms:
        in_base = swqp.load_moveit_scene(MOVEIT_YAML, base_pose=form)
        for a, b in zip(in_base, in_scene, strict=True):
            # a point p in the base frame is T p in the scene frame
            np.testing.assert_allclose(
                a.signed_distance(points),
                b.signed_distance(_apply(scene_from_base, points)),
                atol=1e-9,
            )
    # a ball at scene (0.3, 0.55, 0.6) seen from the base: R^T (p - t)
    ball = next(o for o in in_base if o.name == "ball")
    expected = _rz(angle).T @ (np.array([0.3, 0.55, 0.6]) - [0.3, -0.2, 0.1])
    np.testing.assert_allclose(ball.center, expected, atol=1e-12)


def test_base_pose_through_mujoco():
    scene_from_base = _transform([0.2, 0.1, -0.05], _rz(-1.1))
    obstacles = swqp.load_moveit_scene(MOVEIT_YAML, base_pose=scene_from_base)
    _assert_matches_mujoco(obstacles, MOVEIT_REFERENCE, scene_from_base)


@pytest.mark.parametrize(
    ("base_pose", "message"),
    [
        (np.eye(3), "4x4 matrix"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "proper rotation"),
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], "last row"),
        (([0, 0, 0], [0, 0, 0, 0]), "must not be zero"),
        (([0, 0], [1, 0, 0, 0]), "position"),
        (([0, 0, 0], [1, 0, 0]), "quaternion"),
        (([0, 0, 0], "identity"), "quaternion"),
        ("identity", "4x4 matrix"),
    ],
)
def test_bad_base_pose_is_named(base_pose, message):
    with pytest.raises(InvalidInputError, match=message):
        swqp.load_moveit_scene(MOVEIT_YAML, base_pose=base_pose)


def _set(path: tuple, value: object):
    def mutate(scene: dict) -> None:
        node = _crate(scene)
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return mutate


def _delete(path: tuple):
    def mutate(scene: dict) -> None:
        node = _crate(scene)
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]

    return mutate


BAD_FIELDS = {
    "missing id": (_delete(("id",)), r"collision_objects\[0\] is missing the field 'id'"),
    "empty id": (_set(("id",), ""), r"collision_objects\[0\]\.id must be a non-empty string"),
    "missing type": (
        _delete(("primitives", 0, "type")),
        r"'crate'.primitives\[0\] is missing the field 'type'",
    ),
    "missing dimensions": (
        _delete(("primitives", 1, "dimensions")),
        r"'crate'.primitives\[1\] is missing the field 'dimensions'",
    ),
    "box dimensions length": (
        _set(("primitives", 0, "dimensions"), [0.2, 0.3]),
        r"'crate'.primitives\[0\].dimensions of a BOX must be \[x, y, z\] \(3 numbers\), got 2",
    ),
    "cylinder dimensions length": (
        _set(("primitives", 1, "dimensions"), [0.5]),
        r"primitives\[1\].dimensions of a CYLINDER must be \[height, radius\]",
    ),
    "non-numeric dimension": (
        _set(("primitives", 0, "dimensions", 1), "wide"),
        r"'crate'.primitives\[0\].dimensions\[1\] must be a number, got 'wide'",
    ),
    "boolean dimension": (
        _set(("primitives", 0, "dimensions", 1), True),
        r"dimensions\[1\] must be a number, got True",
    ),
    "infinite dimension": (
        _set(("primitives", 0, "dimensions", 2), float("inf")),
        r"dimensions\[2\] must be finite",
    ),
    "huge integer": (
        _set(("primitives", 0, "dimensions", 2), 10**400),
        r"dimensions\[2\] must be finite",
    ),
    "negative size": (
        _set(("primitives", 1, "dimensions"), [0.5, -0.1]),
        r"'crate'.primitives\[1\].dimensions of a CYLINDER \[height, radius\] must be > 0",
    ),
    "unknown type int": (
        _set(("primitives", 0, "type"), 9),
        r"'crate'.primitives\[0\].type: unknown primitive type 9",
    ),
    "unknown type name": (
        _set(("primitives", 0, "type"), "TORUS"),
        r"unknown primitive type 'TORUS'; expected BOX \(1\)",
    ),
    "cone": (
        _set(("primitives", 1), {"type": 4, "dimensions": [0.3, 0.1]}),
        r"'crate'.primitives\[1\]: cones are not supported",
    ),
    "cone by name": (
        _set(("primitives", 1, "type"), "cone"),
        r"'crate'.primitives\[1\]: cones are not supported",
    ),
    "pose count": (
        _set(("primitive_poses",), [{}]),
        r"'crate': primitive_poses has 1 entries for 2 primitives",
    ),
    "mesh pose count": (
        _set(("mesh_poses",), []),
        r"'crate': mesh_poses has 0 entries for 1 meshes",
    ),
    "position field": (
        _delete(("pose", "position", "y")),
        r"'crate'.pose.position is missing the field 'y'",
    ),
    "orientation value": (
        _set(("primitive_poses", 1, "orientation", "w"), "one"),
        r"'crate'.primitive_poses\[1\].orientation.w must be a number",
    ),
    "pose not a mapping": (_set(("pose",), [0, 0, 0]), r"'crate'.pose must be a mapping, got list"),
    "primitives not a list": (
        _set(("primitives",), {"type": 1}),
        r"'crate'.primitives must be a list, got dict",
    ),
    "vertex field": (
        _delete(("meshes", 0, "vertices", 3, "z")),
        r"'crate'.meshes\[0\].vertices\[3\] is missing the field 'z'",
    ),
    "vertex value": (
        _set(("meshes", 0, "vertices", 2, "x"), None),
        r"meshes\[0\].vertices\[2\].x must be a number, got None",
    ),
    "triangle index": (
        _set(("meshes", 0, "triangles", 1), [4, 5, 8]),
        r"'crate'.meshes\[0\].triangles\[1\]\[2\] = 8 is not a vertex index \(0..7\)",
    ),
    "triangle length": (
        _set(("meshes", 0, "triangles", 0), {"vertex_indices": [0, 1]}),
        r"triangles\[0\].vertex_indices must hold 3 vertex indices",
    ),
    "missing vertices": (
        _delete(("meshes", 0, "vertices")),
        r"'crate'.meshes\[0\] is missing the field 'vertices'",
    ),
    "flat mesh": (
        _set(("meshes", 0), {"vertices": [[x, y, 0.0] for x in (0, 1) for y in (0, 1)]}),
        r"'crate'.meshes\[0\]: cannot make a polytope obstacle.*3-D volume",
    ),
    "too few vertices": (
        _set(("meshes", 0), {"vertices": [{"x": 0, "y": 0, "z": 0}]}),
        r"'crate'.meshes\[0\]: a mesh needs at least 4 vertices",
    ),
    "operation": (
        _set(("operation",), 7),
        r"'crate'.operation must be ADD \(0\), REMOVE \(1\), APPEND \(2\) or MOVE \(3\), got 7",
    ),
    "move": (_set(("operation",), "MOVE"), r"'crate'.operation is MOVE"),
    "frame id": (_set(("header", "frame_id"), 3), r"'crate'.header.frame_id must be a string"),
    "far away": (
        _set(("pose", "position", "x"), 500.0),
        r"'crate'.primitives\[0\]: cannot make a box obstacle.*100",
    ),
}


@pytest.mark.parametrize("case", BAD_FIELDS, ids=list(BAD_FIELDS))
def test_a_bad_field_is_named(case):
    mutate, message = BAD_FIELDS[case]
    scene = _minimal_scene()
    mutate(scene)
    with pytest.raises(SceneError, match=message):
        swqp.load_moveit_scene(scene)


def test_objects_in_several_frames_are_refused():
    scene = _minimal_scene()
    other = copy.deepcopy(_crate(scene))
    other["id"], other["header"]["frame_id"] = "bin", "panda_link0"
    scene["world"]["collision_objects"].append(other)
    with pytest.raises(
        SceneError, match=r"several frames: 'world' \(object 'crate'\), 'panda_link0'"
    ):
        swqp.load_moveit_scene(scene)


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ([1, 2], "the document must be a mapping, got list"),
        ({"robot_state": {}}, "no collision objects found"),
        ({"world": {"octomap": {}}}, "world is missing the field 'collision_objects'"),
        ({"world": {"collision_objects": [3]}}, r"collision_objects\[0\] must be a mapping"),
    ],
)
def test_bad_documents_are_named(document, message, tmp_path):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(document))
    with pytest.raises(SceneError, match=message):
        swqp.load_moveit_scene(path)


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("bad.yaml", "world: {collision_objects: [", "is not valid YAML"),
        ("bad.json", '{"world": ', "is not valid JSON"),
        ("binary.yaml", b"\x00\x01\x02", "is a binary file"),
        ("latin1.yaml", "id: caf\xe9".encode("latin-1"), "is not UTF-8 text"),
        ("empty.yaml", "", "the document must be a mapping, got NoneType"),
        (
            "yaml11.yaml",
            "collision_objects:\n- id: ball\n  primitives: [{type: 2, dimensions: [1e-1]}]\n",
            r"'ball'.primitives\[0\].dimensions\[0\] must be a number, got '1e-1' \(a string",
        ),
    ],
)
def test_bad_files_are_named(name, content, message, tmp_path):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    with pytest.raises(SceneError, match=message):
        swqp.load_moveit_scene(path)


def test_missing_files_directories_and_other_arguments(tmp_path):
    with pytest.raises(SceneError, match="does not exist"):
        swqp.load_moveit_scene(tmp_path / "nothing.yaml")
    with pytest.raises(SceneError, match="is a directory"):
        swqp.load_moveit_scene(tmp_path)
    with pytest.raises(SceneError, match="takes a file path or a dict, got int"):
        swqp.load_moveit_scene(3)  # type: ignore[arg-type]


def _leaves(node: object, path: tuple = ()):
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _leaves(value, (*path, i))
    if path:
        yield path


def test_only_scene_errors_leave_for_any_corrupted_field():
    """Every node of the fixture replaced by each kind of junk: the scene loads or a
    SceneError is raised, never another exception."""
    document = yaml.safe_load(MOVEIT_YAML.read_text())
    junk = [None, "x", "1e-3", -1, 0, 2**80, float("nan"), True, [], {}, [1.0], {"x": 1}]
    paths = list(_leaves(document))
    assert len(paths) > 150
    for path in paths:
        for value in junk:
            scene = copy.deepcopy(document)
            node = scene
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = value
            try:
                swqp.load_moveit_scene(scene)
            except SceneError:
                pass


# --------------------------------------------------------------------- MJCF
def test_mjcf_static_geoms_are_loaded_and_the_robot_is_not():
    everything = [o.name for o in swqp.load_mjcf_scene(WORK_CELL)]
    # the arm's base has no joint, so it is static: a prefix excludes it with its links
    assert everything == [*CELL_NAMES, "arm_base", "probe"]
    loaded = swqp.load_mjcf_scene(WORK_CELL, exclude_bodies=("arm", "probe"))
    assert [o.name for o in loaded] == CELL_NAMES
    assert [type(o) for o in loaded] == CELL_KINDS
    collision_only = swqp.load_mjcf_scene(WORK_CELL, exclude_bodies="probe", collision_only=True)
    assert [o.name for o in collision_only] == [n for n in CELL_NAMES if n != "table_skin"] + [
        "arm_base"
    ]
    # never loaded: the floor plane, the free-joint crate, the hinged links and the
    # jointless tool below them
    assert not {"floor", "crate", "arm_link1", "arm_tool"} & set(everything)


def test_mjcf_geoms_match_mujoco(tmp_path):
    obstacles = swqp.load_mjcf_scene(WORK_CELL, exclude_bodies=("arm", "probe"))
    # unnamed geoms have no name in MuJoCo: measure them through a named copy
    named = WORK_CELL.read_text()
    named = named.replace(
        '<geom type="cylinder" pos="-0.5', '<geom name="world/2" type="cylinder" pos="-0.5'
    )
    named = named.replace('<geom type="box" size="0.3', '<geom name="shelf/0" type="box" size="0.3')
    named = named.replace('<geom type="capsule"', '<geom name="shelf/1" type="capsule"')
    copy_path = tmp_path / "work_cell_named.xml"
    copy_path.write_text(named)
    _assert_matches_mujoco(obstacles, copy_path, np.eye(4))
    # the same through a base pose
    scene_from_base = _transform([-0.1, 0.2, 0.3], _rz(2.0))
    moved = swqp.load_mjcf_scene(WORK_CELL, scene_from_base, exclude_bodies=("arm", "probe"))
    _assert_matches_mujoco(moved, copy_path, scene_from_base)


def test_mjcf_rotated_body_by_hand():
    shapes = {o.name: o for o in swqp.load_mjcf_scene(WORK_CELL, exclude_bodies=("arm", "probe"))}
    # shelf body: 45 deg about y at (-0.4, -0.5, 0.8); its capsule 0.1 along body z,
    # turned 90 deg about x (axis along -y)
    s = np.sqrt(0.5)
    np.testing.assert_allclose(shapes["shelf/0"].rotation[:, 2], [s, 0.0, s], atol=1e-9)
    np.testing.assert_allclose(shapes["shelf/1"].center, [-0.4 + 0.1 * s, -0.5, 0.8 + 0.1 * s])
    assert abs(shapes["shelf/1"].rotation[:, 2] @ [0.0, 1.0, 0.0]) == pytest.approx(1.0)
    assert shapes["shelf/1"].half_length == pytest.approx(0.12)
    np.testing.assert_allclose(shapes["table"].half_extents, [0.4, 0.3, 0.35])
    assert len(shapes["hopper"].vertices) == 8


def test_moveit_and_mjcf_of_one_scene_agree():
    from_moveit = swqp.load_moveit_scene(MOVEIT_YAML)
    from_mjcf = swqp.load_mjcf_scene(MOVEIT_REFERENCE, exclude_bodies="probe")
    assert [o.name for o in from_mjcf] == MOVEIT_NAMES
    points = np.random.default_rng(3).uniform(-1.0, 1.2, (200, 3))
    for a, b in zip(from_moveit, from_mjcf, strict=True):
        np.testing.assert_allclose(a.signed_distance(points), b.signed_distance(points), atol=1e-6)


def _world(body: str, asset: str = "") -> str:
    return f"<mujoco><asset>{asset}</asset><worldbody>{body}</worldbody></mujoco>"


@pytest.mark.parametrize(
    ("xml", "message"),
    [
        ("<mujoco><worldbody><geom type='box' size='1 1'", "MuJoCo cannot load the MJCF file"),
        (_world("<geom type='sphere' size='-1'/>"), "MuJoCo cannot load.*size 0 must be positive"),
        (
            _world(
                "<body name='ground'><geom name='terrain' type='hfield' hfield='h'/></body>",
                "<hfield name='h' nrow='2' ncol='2' size='1 1 0.1 0.1'/>",
            ),
            "geom 'terrain' \\(body 'ground'\\): hfield geoms are not supported",
        ),
        (_world("<geom type='box' pos='200 0 0' size='1 1 1'/>"), "geom 'world/0'.*100"),
    ],
)
def test_bad_mjcf_files_are_named(xml, message, tmp_path):
    path = tmp_path / "cell.xml"
    path.write_text(xml)
    with pytest.raises(SceneError, match=message):
        swqp.load_mjcf_scene(path)


def test_mjcf_missing_files_and_bad_arguments(tmp_path):
    with pytest.raises(SceneError, match="MJCF file .* does not exist"):
        swqp.load_mjcf_scene(tmp_path / "cell.xml")
    with pytest.raises(SceneError, match="is a directory"):
        swqp.load_mjcf_scene(tmp_path)
    with pytest.raises(InvalidInputError, match="exclude_bodies must be strings"):
        swqp.load_mjcf_scene(WORK_CELL, exclude_bodies=[3])
    with pytest.raises(InvalidInputError, match="base_pose"):
        swqp.load_mjcf_scene(WORK_CELL, base_pose=np.zeros((4, 4)))


# --------------------------------------------------------------------- docs
def test_docs_examples_run(monkeypatch):
    text = (ROOT / "docs" / "scenes.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(ROOT)
    for i, block in enumerate(blocks):
        namespace: dict = {}
        exec(compile(block, f"docs/scenes.md block {i}", "exec"), namespace)  # noqa: S102
        assert namespace["obstacles"], f"block {i} loaded no obstacles"
