"""Obstacle motion models: where an obstacle is at time t, and how fast it moves.

Every model is an immutable value with analytic :meth:`Motion.position` and
:meth:`Motion.velocity` (the exact time derivative of the position wherever it is
differentiable). Positions are absolute, in the world frame, m; times in s.

The convention used by :class:`swqp.Scenario`: a motion starts where its obstacle
is, ``motion.position(0) == obstacle.center``. :func:`obstacle_at` turns an
obstacle and its motion into the obstacle at time t, carrying its current velocity
(the controller uses it for relative modulation and the QP's velocity dampers).

Models:

* :class:`StaticMotion` -- does not move;
* :class:`LinearMotion` -- constant velocity, optionally inside an axis-aligned box
  where it stops at, or bounces off, the faces;
* :class:`SinusoidalMotion` -- p(t) = p0 + A (sin(2 pi f t + phi) - sin(phi));
* :class:`WaypointMotion` -- piecewise linear through waypoints at constant speed,
  stopping at the last one or looping back to the first.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field

import numpy as np

from swqp._validation import as_points, as_positive, as_vector
from swqp.errors import InvalidInputError
from swqp.geometry.base import Obstacle


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=float)
    arr.setflags(write=False)
    return arr


def _time(t: float) -> float:
    t = float(t)
    if not math.isfinite(t):
        raise InvalidInputError(f"time must be finite, got {t!r}")
    return t


class Motion(abc.ABC):
    """A trajectory of an obstacle's centre; subclasses are frozen dataclasses."""

    @property
    @abc.abstractmethod
    def dim(self) -> int:
        """Dimension n of the positions (2 or 3)."""

    @property
    def is_static(self) -> bool:
        """True when the position never changes."""
        return False

    @abc.abstractmethod
    def position(self, t: float) -> np.ndarray:
        """(n,) position of the centre at time ``t`` (s), m."""

    @abc.abstractmethod
    def velocity(self, t: float) -> np.ndarray:
        """(n,) velocity of the centre at time ``t`` (s), m/s.

        At a kink (a bounce, a waypoint) it is the velocity just after ``t``.
        """

    def apply(self, obstacle: Obstacle, t: float) -> Obstacle:
        """``obstacle`` moved to :meth:`position` (t), carrying :meth:`velocity` (t)."""
        return obstacle.moved_to(self.position(t), self.velocity(t))


@dataclass(frozen=True)
class StaticMotion(Motion):
    """An obstacle that stays at ``start`` (n,), m."""

    start: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _frozen(as_vector(self.start, "StaticMotion start")))

    @property
    def dim(self) -> int:
        return int(self.start.shape[0])

    @property
    def is_static(self) -> bool:
        return True

    def position(self, t: float) -> np.ndarray:
        _time(t)
        return self.start.copy()

    def velocity(self, t: float) -> np.ndarray:
        _time(t)
        return np.zeros(self.dim)


@dataclass(frozen=True)
class LinearMotion(Motion):
    """Constant velocity from ``start``, optionally confined to a box.

    Attributes:
        start: (n,) position at t = 0, m.
        velocity_mps: (n,) velocity, m/s.
        lower, upper: (n,) optional axis-aligned bounds, m (``None`` = unbounded;
            use ``-inf``/``inf`` for free axes). ``start`` must lie inside.
        bounce: at a bound, reverse that velocity component (a triangle wave) if
            True, otherwise stop moving along that axis.
    """

    start: np.ndarray
    velocity_mps: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    bounce: bool = True
    _bounds: tuple[tuple[int, float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p0 = as_vector(self.start, "LinearMotion start")
        n = p0.shape[0]
        v = as_vector(self.velocity_mps, "LinearMotion velocity", n)
        lo = np.full(n, -np.inf) if self.lower is None else _bound(self.lower, "lower", n)
        hi = np.full(n, np.inf) if self.upper is None else _bound(self.upper, "upper", n)
        if np.any(lo >= hi):
            raise InvalidInputError(f"LinearMotion bounds need lower < upper, got {lo} and {hi}")
        if np.any(p0 < lo) or np.any(p0 > hi):
            raise InvalidInputError(f"LinearMotion start {p0} is outside the bounds [{lo}, {hi}]")
        object.__setattr__(self, "start", _frozen(p0))
        object.__setattr__(self, "velocity_mps", _frozen(v))
        object.__setattr__(self, "lower", _frozen(lo))
        object.__setattr__(self, "upper", _frozen(hi))
        object.__setattr__(self, "bounce", bool(self.bounce))
        bounded = np.isfinite(lo) | np.isfinite(hi)
        axes = tuple((int(i), float(lo[i]), float(hi[i])) for i in np.flatnonzero(bounded))
        object.__setattr__(self, "_bounds", axes)

    @property
    def dim(self) -> int:
        return int(self.start.shape[0])

    @property
    def is_static(self) -> bool:
        return not np.any(self.velocity_mps)

    def _state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        t = _time(t)
        pos = (self.start + self.velocity_mps * t).tolist()
        vel = self.velocity_mps.tolist()
        # scalar loop over the (few) bounded axes: cheaper than masks on 3-vectors
        for i, lo, hi in self._bounds:
            x = pos[i]
            if not self.bounce:
                if x <= lo and vel[i] < 0 or x >= hi and vel[i] > 0:
                    pos[i], vel[i] = min(max(x, lo), hi), 0.0
            elif math.isfinite(lo) and math.isfinite(hi):
                # fold the free motion into [lo, hi]: a triangle wave of period 2 L,
                # on whose descending half the velocity is reversed
                length = hi - lo
                s = (x - lo) % (2.0 * length)
                if s < length:
                    pos[i] = lo + s
                else:
                    pos[i], vel[i] = lo + 2.0 * length - s, -vel[i]
            elif x < lo:  # a half-bounded axis bounces once, then moves away for ever
                pos[i], vel[i] = 2.0 * lo - x, -vel[i]
            elif x > hi:
                pos[i], vel[i] = 2.0 * hi - x, -vel[i]
        return np.array(pos), np.array(vel)

    def position(self, t: float) -> np.ndarray:
        return self._state(t)[0]

    def velocity(self, t: float) -> np.ndarray:
        return self._state(t)[1]


def _bound(value: object, name: str, n: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"LinearMotion {name} must be numbers, got {value!r}") from exc
    if arr.shape != (n,) or np.any(np.isnan(arr)):
        raise InvalidInputError(
            f"LinearMotion {name} must have length {n} and no NaN, got {value!r}"
        )
    return arr


@dataclass(frozen=True)
class SinusoidalMotion(Motion):
    r"""Harmonic oscillation that starts at ``start``.

    :math:`p(t) = p_0 + A\,(\sin(2\pi f t + \varphi) - \sin\varphi)`, so the
    oscillation is about :math:`p_0 - A \sin\varphi` (:attr:`mean`).

    Attributes:
        start: (n,) position p0 at t = 0, m.
        amplitude: (n,) amplitude vector A, m.
        frequency_hz: f, Hz, > 0.
        phase_rad: phi, rad.
    """

    start: np.ndarray
    amplitude: np.ndarray
    frequency_hz: float
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        p0 = as_vector(self.start, "SinusoidalMotion start")
        amp = as_vector(self.amplitude, "SinusoidalMotion amplitude", p0.shape[0])
        f = as_positive(self.frequency_hz, "SinusoidalMotion frequency_hz")
        phase = float(self.phase_rad)
        if not math.isfinite(phase):
            raise InvalidInputError(f"SinusoidalMotion phase_rad must be finite, got {phase!r}")
        object.__setattr__(self, "start", _frozen(p0))
        object.__setattr__(self, "amplitude", _frozen(amp))
        object.__setattr__(self, "frequency_hz", f)
        object.__setattr__(self, "phase_rad", phase)

    @property
    def dim(self) -> int:
        return int(self.start.shape[0])

    @property
    def is_static(self) -> bool:
        return not np.any(self.amplitude)

    @property
    def mean(self) -> np.ndarray:
        """(n,) centre of the oscillation, m."""
        return self.start - self.amplitude * math.sin(self.phase_rad)

    def position(self, t: float) -> np.ndarray:
        arg = 2.0 * math.pi * self.frequency_hz * _time(t) + self.phase_rad
        return self.start + self.amplitude * (math.sin(arg) - math.sin(self.phase_rad))

    def velocity(self, t: float) -> np.ndarray:
        omega = 2.0 * math.pi * self.frequency_hz
        return self.amplitude * omega * math.cos(omega * _time(t) + self.phase_rad)


@dataclass(frozen=True)
class WaypointMotion(Motion):
    """Piecewise-linear motion through waypoints at a constant speed.

    Attributes:
        points: (k, n) waypoints, m, k >= 2; ``points[0]`` is the position at t = 0.
        speed_mps: speed along the path, m/s, > 0.
        loop: after the last waypoint go back to the first and repeat if True;
            otherwise stop at the last waypoint.
    """

    points: np.ndarray
    speed_mps: float
    loop: bool = False
    _cum: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float) if self.points is not None else None
        if pts is None or pts.ndim != 2 or pts.shape[0] < 2:
            raise InvalidInputError("WaypointMotion needs at least 2 waypoints as a (k, n) array")
        pts = as_points(pts, "WaypointMotion points", pts.shape[1])
        speed = as_positive(self.speed_mps, "WaypointMotion speed_mps")
        path = np.vstack([pts, pts[:1]]) if self.loop else pts
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        if np.any(seg <= 0.0):
            raise InvalidInputError("WaypointMotion: consecutive waypoints must differ")
        object.__setattr__(self, "points", _frozen(pts))
        object.__setattr__(self, "speed_mps", speed)
        object.__setattr__(self, "loop", bool(self.loop))
        object.__setattr__(self, "_cum", _frozen(np.concatenate([[0.0], np.cumsum(seg)])))

    @property
    def dim(self) -> int:
        return int(self.points.shape[1])

    @property
    def path_length(self) -> float:
        """Length of one pass (one lap when looping), m."""
        return float(self._cum[-1])

    def _path(self) -> np.ndarray:
        return np.vstack([self.points, self.points[:1]]) if self.loop else self.points

    def _locate(self, t: float) -> tuple[int, float, bool]:
        """Segment index, arc length into it, and whether the motion has ended."""
        s = self.speed_mps * max(_time(t), 0.0)
        total = self._cum[-1]
        if self.loop:
            s = s % total
        elif s >= total:
            return len(self._cum) - 2, float(self._cum[-1] - self._cum[-2]), True
        i = int(np.searchsorted(self._cum, s, side="right") - 1)
        i = min(i, len(self._cum) - 2)
        return i, s - float(self._cum[i]), False

    def position(self, t: float) -> np.ndarray:
        i, s, _ = self._locate(t)
        path = self._path()
        seg = path[i + 1] - path[i]
        return path[i] + seg * (s / np.linalg.norm(seg))

    def velocity(self, t: float) -> np.ndarray:
        i, _, ended = self._locate(t)
        if ended or t < 0:
            return np.zeros(self.dim)
        path = self._path()
        seg = path[i + 1] - path[i]
        return seg * (self.speed_mps / np.linalg.norm(seg))


def obstacle_at(obstacle: Obstacle, motion: Motion | None, t: float) -> Obstacle:
    """The obstacle at time ``t`` (s) under ``motion``, with its current velocity.

    ``None`` means static: the obstacle itself, with zero velocity.
    """
    if motion is None:
        if obstacle.is_moving:
            return obstacle.moved_to(obstacle.center, np.zeros(obstacle.dim))
        return obstacle
    return motion.apply(obstacle, t)
