"""Scenarios: a start configuration, a goal, and obstacles with their motions.

A :class:`Scenario` is a value, built in code or read from a TOML file by
:func:`load_scenario`. The files shipped with swqp live in ``scenarios/`` at the
repository root; :func:`list_scenarios` names them.

TOML schema (every length in m, time in s)::

    name = "wall"                      # optional, defaults to the file stem
    description = "one line"           # optional
    notes = "free text"                # optional
    start_q = [0.0, -0.785, ...]       # (7,) rad
    goal = [0.45, 0.3, 0.4]            # (3,) end-effector goal, m
    margin_m = 0.10                    # optional, safety inflation
    timeout_s = 60.0                   # optional
    success_tol_m = 0.02               # optional: success within this distance, m
    success_tol_rad = 0.1              # optional: and, for a pose goal, this angle, rad
    control_rate_hz = 100.0            # optional, else the controller config's
    goal_rotation = [1, 0, 0, 0]       # optional: the tool's goal rotation, a 3x3
                                       # matrix or a quaternion (w, x, y, z)

    [[obstacles]]
    type = "sphere"                    # sphere | ellipsoid | box | cylinder | capsule
    center = [0.45, 0.0, 0.4]          # position at t = 0
    radius = 0.08                      # sphere, cylinder, capsule
    # axes = [a, b, c]                 # ellipsoid semi-axes
    # half_extents = [hx, hy, hz]      # box
    # half_height = 0.1                # cylinder (axis = local z)
    # half_length = 0.1                # capsule: half the segment length (local z)
    # rotation = [[...], [...], [...]] # or rpy_deg = [roll, pitch, yaw] (fixed XYZ)

    [obstacles.motion]                 # optional; absent = static
    type = "sinusoidal"                # static | linear | sinusoidal | waypoints
    amplitude = [0.0, 0.0, 0.1]        # sinusoidal: A, m
    frequency_hz = 0.1                 #             f, Hz
    phase_rad = 0.0                    #             phi, rad
    # velocity = [vx, vy, vz]          # linear, m/s
    # lower = [...]; upper = [...]     # linear, optional bounds, m
    # bounce = true                    # linear: bounce (true) or stop at bounds
    # points = [[...], ...]            # waypoints visited after `center`, m
    # speed_mps = 0.05                 # waypoints speed, m/s
    # loop = false                     # waypoints: loop back to `center`

Every motion starts at the obstacle's ``center`` (see :mod:`swqp.motion`).
"""

from __future__ import annotations

import math
import stat
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

import swqp.geometry as _geometry
from swqp._validation import as_positive, as_rotation, as_vector
from swqp.config import ControllerConfig
from swqp.errors import InvalidInputError, ScenarioError
from swqp.geometry.base import Obstacle
from swqp.geometry.sphere import Sphere
from swqp.motion import LinearMotion, Motion, SinusoidalMotion, StaticMotion, WaypointMotion

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Directory of the scenario files shipped with swqp (repository root / scenarios).
SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"

#: Tolerance on ``motion.position(0) == obstacle.center``, m.
_START_TOL_M = 1e-9


@dataclass(frozen=True)
class Scenario:
    """A reaching task among (possibly moving) obstacles.

    Attributes:
        name: short identifier.
        description: one-line human description.
        start_q: (nq,) start joint configuration, rad.
        goal: (3,) end-effector goal position, world frame, m.
        obstacles: pairs (obstacle at t = 0, motion); the constructor also takes
            bare obstacles (static) and ``(obstacle, None)``. Obstacles are the
            *uninflated* shapes; ``motion.position(0)`` must equal their centre.
        margin_m: safety inflation used by the controller, m.
        timeout_s: trial length, s.
        success_tol_m: the trial succeeds when the tool centre point ends within
            this distance of the goal, m (:meth:`reached`). The trial's criterion
            only: the controller's own ``goal_tolerance_m`` is its config's.
        control_rate_hz: controller rate, Hz; ``None`` = the controller config's.
        notes: free text (design rationale, provenance).
        goal_rotation: (3, 3) goal rotation of the tool frame (a pose goal: the
            controller is given it as ``orientation``), or ``None`` (position only);
            a quaternion (w, x, y, z) is taken too.
        success_tol_rad: for a pose goal, the trial also needs the tool's rotation to
            end within this angle of ``goal_rotation``, rad; unused without one.
    """

    name: str
    description: str
    start_q: np.ndarray
    goal: np.ndarray
    obstacles: tuple[tuple[Obstacle, Motion], ...] = ()
    margin_m: float = 0.10
    timeout_s: float = 60.0
    success_tol_m: float = 0.02
    control_rate_hz: float | None = None
    notes: str = ""
    goal_rotation: np.ndarray | None = None
    success_tol_rad: float = 0.1

    def __post_init__(self) -> None:
        q = as_vector(self.start_q, "Scenario start_q").copy()
        goal = as_vector(self.goal, "Scenario goal", 3).copy()
        q.setflags(write=False)
        goal.setflags(write=False)
        object.__setattr__(self, "start_q", q)
        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "obstacles", _normalise_obstacles(self.obstacles))
        object.__setattr__(self, "margin_m", as_positive(self.margin_m, "margin_m", True))
        object.__setattr__(self, "timeout_s", as_positive(self.timeout_s, "timeout_s"))
        object.__setattr__(self, "success_tol_m", as_positive(self.success_tol_m, "success_tol_m"))
        tol_rad = as_positive(self.success_tol_rad, "success_tol_rad", bound=math.pi)
        object.__setattr__(self, "success_tol_rad", tol_rad)
        if self.control_rate_hz is not None:
            rate = as_positive(self.control_rate_hz, "control_rate_hz")
            object.__setattr__(self, "control_rate_hz", rate)
        if self.goal_rotation is not None:
            rotation = as_rotation(self.goal_rotation, 3, "Scenario goal_rotation").copy()
            rotation.setflags(write=False)
            object.__setattr__(self, "goal_rotation", rotation)

    @property
    def num_obstacles(self) -> int:
        """Number of obstacles."""
        return len(self.obstacles)

    @property
    def is_dynamic(self) -> bool:
        """True when at least one obstacle moves."""
        return any(not motion.is_static for _, motion in self.obstacles)

    def obstacles_at(self, t: float) -> list[Obstacle]:
        """The uninflated obstacles at time ``t`` (s), each with its current velocity."""
        return [motion.apply(obs, t) for obs, motion in self.obstacles]

    def inflated_obstacles_at(self, t: float) -> list[Obstacle]:
        """The obstacles at time ``t`` (s) grown by :attr:`margin_m`."""
        return [obs.inflated(self.margin_m) for obs in self.obstacles_at(t)]

    def with_(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (e.g. ``timeout_s=10``)."""
        return replace(self, **changes)

    def reached(self, position_error_m: float, orientation_error_rad: float | None) -> bool:
        """Whether a tool pose this far from the goal counts as success: the position
        within :attr:`success_tol_m` and, for a pose goal, the rotation's angle within
        :attr:`success_tol_rad` (``orientation_error_rad`` is then required)."""
        if not position_error_m < self.success_tol_m:
            return False
        if self.goal_rotation is None:
            return True
        if orientation_error_rad is None:
            raise InvalidInputError("a pose goal's success needs the orientation error")
        return orientation_error_rad < self.success_tol_rad

    def controller_config(self, **changes: Any) -> ControllerConfig:
        """The :class:`ControllerConfig` defaults with this scenario's margin and (if
        set) control rate, plus ``changes``. The success tolerances are the trial's,
        not the controller's: its ``goal_tolerance_m`` is the config's own (pass it in
        ``changes`` to set it)."""
        overrides: dict[str, Any] = {"margin_m": self.margin_m}
        if self.control_rate_hz is not None:
            overrides["control_rate_hz"] = self.control_rate_hz
        overrides.update(changes)
        return ControllerConfig(**overrides)


def _normalise_obstacles(items: Iterable[Any]) -> tuple[tuple[Obstacle, Motion], ...]:
    out: list[tuple[Obstacle, Motion]] = []
    for i, item in enumerate(items):
        if isinstance(item, Obstacle):
            obs, motion = item, None
        elif isinstance(item, Sequence) and len(item) == 2 and isinstance(item[0], Obstacle):
            obs, motion = item
        else:
            raise InvalidInputError(
                f"Scenario obstacles[{i}] must be an Obstacle or an (Obstacle, Motion) pair, "
                f"got {item!r}"
            )
        if obs.dim != 3:
            raise InvalidInputError(f"Scenario obstacles[{i}] must be 3-D, got dimension {obs.dim}")
        if motion is None:
            motion = StaticMotion(obs.center)
        elif not isinstance(motion, Motion):
            raise InvalidInputError(
                f"Scenario obstacles[{i}] motion must be a Motion, got {motion!r}"
            )
        if motion.dim != 3:
            raise InvalidInputError(f"Scenario obstacles[{i}] motion must be 3-D")
        gap = float(np.linalg.norm(motion.position(0.0) - obs.center))
        if gap > _START_TOL_M:
            raise InvalidInputError(
                f"Scenario obstacles[{i}]: the motion starts at {motion.position(0.0)} but the "
                f"obstacle centre is {obs.center}; a motion must start at the obstacle's centre"
            )
        out.append((obs, motion))
    return tuple(out)


# --------------------------------------------------------------------------- files
def list_scenarios() -> list[str]:
    """Names of the scenario files shipped in :data:`SCENARIO_DIR`, sorted."""
    if not SCENARIO_DIR.is_dir():
        return []
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """The file a name (``"wall"``) or a path (``"my/scene.toml"``) refers to.

    Raises:
        ScenarioError: unknown name (the message lists the valid ones) or missing file.
    """
    text = str(name_or_path)
    looks_like_path = (
        isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text or "\\" in text
    )
    if looks_like_path:
        path = Path(name_or_path).expanduser()
        try:
            mode = path.stat().st_mode
        except (FileNotFoundError, NotADirectoryError):
            raise ScenarioError(f"scenario file {str(path)!r} does not exist") from None
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario file {str(path)!r}: {_reason(exc)}") from exc
        if stat.S_ISDIR(mode):
            raise ScenarioError(f"scenario file {str(path)!r} is a directory; give a .toml file")
        if not stat.S_ISREG(mode):
            # a device or a pipe: reading it could block or never end
            raise ScenarioError(f"scenario file {str(path)!r} is not a regular file")
        return path
    path = SCENARIO_DIR / f"{text}.toml"
    if not path.is_file():
        names = ", ".join(list_scenarios()) or "(none found)"
        raise ScenarioError(
            f"unknown scenario {text!r}; valid names: {names} (or pass a path to a .toml file)"
        )
    return path


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read a scenario by name (a file in ``scenarios/``) or from a TOML file path.

    Raises:
        ScenarioError: unknown name; a missing file, a directory or another
            non-regular file; an unreadable, binary or not UTF-8 file; invalid
            TOML; or a missing / malformed key (the message names the file and
            what is wrong).
    """
    path = scenario_path(name_or_path)
    where = repr(str(path))
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {where}: {_reason(exc)}") from exc
    if b"\0" in raw:  # TOML text never holds a NUL byte
        raise ScenarioError(f"scenario file {where} is a binary file, not TOML text")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"scenario file {where} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
            f"{exc.start}); TOML files must be saved as UTF-8"
        ) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file {where} is not valid TOML: {exc}") from exc
    return scenario_from_dict(data, default_name=path.stem, source=str(path))


def _reason(exc: OSError) -> str:
    """``"Permission denied"`` rather than ``"[Errno 13] Permission denied: '...'"``."""
    return exc.strerror or str(exc)


_TOP_KEYS = {
    "name",
    "description",
    "notes",
    "start_q",
    "goal",
    "margin_m",
    "timeout_s",
    "success_tol_m",
    "success_tol_rad",
    "control_rate_hz",
    "goal_rotation",
    "obstacles",
}


def scenario_from_dict(
    data: dict[str, Any], default_name: str = "scenario", source: str = "<dict>"
) -> Scenario:
    """Build a :class:`Scenario` from the parsed TOML schema of this module.

    Raises:
        ScenarioError: a key is missing, unknown or malformed; the message says which.
    """
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ScenarioError(f"{source}: unknown key(s) {unknown}; valid keys: {sorted(_TOP_KEYS)}")
    for key in ("start_q", "goal"):
        if key not in data:
            raise ScenarioError(f"{source}: missing required key {key!r}")
    raw_obstacles = data.get("obstacles", [])
    if not isinstance(raw_obstacles, list):
        raise ScenarioError(f"{source}: 'obstacles' must be an array of tables ([[obstacles]])")
    obstacles = [
        _obstacle_from_dict(item, f"{source}: obstacles[{i}]")
        for i, item in enumerate(raw_obstacles)
    ]
    kwargs: dict[str, Any] = {
        "name": _as_str(data.get("name", default_name), f"{source}: name"),
        "description": _as_str(data.get("description", ""), f"{source}: description"),
        "notes": _as_str(data.get("notes", ""), f"{source}: notes"),
        "start_q": _vector(data["start_q"], f"{source}: start_q"),
        "goal": _vector(data["goal"], f"{source}: goal", 3),
        "obstacles": obstacles,
    }
    for key in ("margin_m", "timeout_s", "success_tol_m", "success_tol_rad", "control_rate_hz"):
        if key in data:
            kwargs[key] = _number(data[key], f"{source}: {key}")
    if "goal_rotation" in data:
        kwargs["goal_rotation"] = data["goal_rotation"]
    try:
        return Scenario(**kwargs)
    except InvalidInputError as exc:
        raise ScenarioError(f"{source}: {exc}") from exc


def _obstacle_from_dict(item: Any, where: str) -> tuple[Obstacle, Motion]:
    if not isinstance(item, dict):
        raise ScenarioError(f"{where} must be a table")
    kind = item.get("type")
    shapes = ("sphere", "ellipsoid", "box", "cylinder", "capsule")
    if kind not in shapes:
        raise ScenarioError(f"{where}: 'type' must be one of {list(shapes)}, got {kind!r}")
    required = {
        "sphere": ("center", "radius"),
        "ellipsoid": ("center", "axes"),
        "box": ("center", "half_extents"),
        "cylinder": ("center", "radius", "half_height"),
        "capsule": ("center", "radius", "half_length"),
    }[kind]
    allowed = {"type", "name", "motion", *required}
    if kind != "sphere":
        allowed |= {"rotation", "rpy_deg"}
    unknown = sorted(set(item) - allowed)
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key(s) {unknown} for a {kind}; valid: {sorted(allowed)}"
        )
    for key in required:
        if key not in item:
            raise ScenarioError(f"{where}: a {kind} needs key {key!r}")
    center = _vector(item["center"], f"{where}.center", 3)
    try:
        if kind == "sphere":
            obs: Obstacle = Sphere(center, _number(item["radius"], f"{where}.radius"))
        else:
            cls = getattr(_geometry, kind.capitalize(), None)
            if cls is None:
                raise ScenarioError(
                    f"{where}: obstacle type {kind!r} is not available in this swqp"
                )
            rotation = _rotation(item, where)
            if kind == "ellipsoid":
                obs = cls(center, _vector(item["axes"], f"{where}.axes", 3), rotation=rotation)
            elif kind == "box":
                half = _vector(item["half_extents"], f"{where}.half_extents", 3)
                obs = cls(center, half, rotation=rotation)
            else:
                radius = _number(item["radius"], f"{where}.radius")
                half = "half_height" if kind == "cylinder" else "half_length"
                obs = cls(center, radius, _number(item[half], f"{where}.{half}"), rotation=rotation)
    except InvalidInputError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    motion = _motion_from_dict(item.get("motion"), center, f"{where}.motion")
    return obs, motion


_MOTION_KEYS = {
    "static": (set(), set()),
    "linear": ({"velocity"}, {"lower", "upper", "bounce"}),
    "sinusoidal": ({"amplitude", "frequency_hz"}, {"phase_rad"}),
    "waypoints": ({"points", "speed_mps"}, {"loop"}),
}


def _motion_from_dict(item: Any, center: np.ndarray, where: str) -> Motion:
    if item is None:
        return StaticMotion(center)
    if not isinstance(item, dict):
        raise ScenarioError(f"{where} must be a table")
    kind = item.get("type")
    if kind not in _MOTION_KEYS:
        raise ScenarioError(f"{where}: 'type' must be one of {list(_MOTION_KEYS)}, got {kind!r}")
    required, optional = _MOTION_KEYS[kind]
    unknown = sorted(set(item) - required - optional - {"type"})
    if unknown:
        valid = sorted(required | optional | {"type"})
        raise ScenarioError(f"{where}: unknown key(s) {unknown} for {kind} motion; valid: {valid}")
    for key in sorted(required):
        if key not in item:
            raise ScenarioError(f"{where}: {kind} motion needs key {key!r}")
    try:
        if kind == "static":
            return StaticMotion(center)
        if kind == "linear":
            return LinearMotion(
                center,
                _vector(item["velocity"], f"{where}.velocity", 3),
                lower=_bounds(item.get("lower"), f"{where}.lower"),
                upper=_bounds(item.get("upper"), f"{where}.upper"),
                bounce=_as_bool(item.get("bounce", True), f"{where}.bounce"),
            )
        if kind == "sinusoidal":
            return SinusoidalMotion(
                center,
                _vector(item["amplitude"], f"{where}.amplitude", 3),
                _number(item["frequency_hz"], f"{where}.frequency_hz"),
                _number(item.get("phase_rad", 0.0), f"{where}.phase_rad"),
            )
        points = np.asarray(item["points"], dtype=float) if _is_matrix(item["points"]) else None
        if points is None or points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 1:
            raise ScenarioError(f"{where}.points must be a list of [x, y, z] points")
        return WaypointMotion(
            np.vstack([center, points]),
            _number(item["speed_mps"], f"{where}.speed_mps"),
            loop=_as_bool(item.get("loop", False), f"{where}.loop"),
        )
    except InvalidInputError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc


# ----------------------------------------------------------------- field parsers
def _as_str(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise ScenarioError(f"{where} must be a string, got {value!r}")
    return value


def _as_bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"{where} must be true or false, got {value!r}")
    return value


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _vector(value: Any, where: str, size: int | None = None) -> np.ndarray:
    if not isinstance(value, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        raise ScenarioError(f"{where} must be an array of numbers, got {value!r}")
    arr = np.asarray(value, dtype=float)
    if size is not None and arr.shape != (size,):
        raise ScenarioError(f"{where} must have {size} numbers, got {len(value)}")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{where} must be finite, got {value!r}")
    return arr


def _bounds(value: Any, where: str) -> np.ndarray | None:
    # inf is allowed in bounds (TOML writes it as inf / -inf)
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 3:
        raise ScenarioError(f"{where} must be an array of 3 numbers, got {value!r}")
    arr = np.asarray([_number_or_inf(v, where) for v in value])
    return arr


def _number_or_inf(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        raise ScenarioError(f"{where} must contain numbers (inf allowed), got {value!r}")
    return float(value)


def _is_matrix(value: Any) -> bool:
    return isinstance(value, list) and all(
        isinstance(row, list)
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)
        for row in value
    )


def _rotation(item: dict[str, Any], where: str) -> np.ndarray | None:
    if "rotation" in item and "rpy_deg" in item:
        raise ScenarioError(f"{where}: give either 'rotation' or 'rpy_deg', not both")
    if "rotation" in item:
        if not _is_matrix(item["rotation"]):
            raise ScenarioError(f"{where}.rotation must be a 3x3 array of numbers")
        rot = np.asarray(item["rotation"], dtype=float)
        if rot.shape != (3, 3):
            raise ScenarioError(f"{where}.rotation must be 3x3, got shape {rot.shape}")
        return rot
    if "rpy_deg" in item:
        return rpy_to_matrix(np.radians(_vector(item["rpy_deg"], f"{where}.rpy_deg", 3)))
    return None


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix of roll-pitch-yaw angles (rad) about fixed x, y, z: Rz Ry Rx."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx
