"""Input checks shared by the public entry points.

They turn bad input into a clear :class:`~swqp.errors.InvalidInputError` that names
the argument, so that nothing malformed reaches the control loop. Only real numbers
are numbers here: ``bool``, strings, bytes, complex values and objects are refused,
not converted (``True`` is not a radius, ``"0.01"`` not a period).

Magnitudes are bounded (docs/reliability.md): a coordinate beyond
:data:`MAX_COORDINATE_M` or a speed beyond :data:`MAX_SPEED_MPS` is an error, so
that no later product or square can overflow inside a control tick.
"""

from __future__ import annotations

import functools
import math
import numbers

import numpy as np

from swqp.errors import InvalidInputError

#: largest accepted |coordinate| or length, m
MAX_COORDINATE_M = 100.0
#: largest accepted |velocity| of an obstacle or the end effector, m/s
MAX_SPEED_MPS = 100.0
#: largest accepted control period, s
MAX_PERIOD_S = 1.0
#: largest accepted |joint velocity| (a measured one), rad/s
MAX_JOINT_SPEED = 100.0

#: numpy dtype kinds of real numbers: signed and unsigned integers, floats
_REAL_KINDS = "iuf"


def _real_array(value: object, name: str) -> np.ndarray:
    """``value`` as a float array, refusing anything that is not real numbers."""
    if isinstance(value, (str, bytes)):
        raise InvalidInputError(f"{name} must be numbers, got the string {value!r}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be an array of numbers, got {value!r}") from exc
    if isinstance(value, (list, tuple)) and raw.dtype.kind in _REAL_KINDS:
        # numpy turns [True, 0.5] into numbers: look at the elements themselves
        flat = _flatten(value)
        bad = next((v for v in flat if not _is_real(v)), None)
        if bad is not None:
            raise InvalidInputError(f"{name} must hold real numbers only, got {bad!r}")
    if raw.dtype.kind not in _REAL_KINDS:
        if raw.dtype.kind == "O":  # e.g. a list of numbers and objects, or ragged
            try:
                items = [v for v in raw.ravel()]
            except TypeError:  # pragma: no cover - an object array iterates
                items = []
            bad = next((v for v in items if not _is_real(v)), value)
            raise InvalidInputError(f"{name} must hold real numbers only, got {bad!r}")
        kind = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes"}
        what = kind.get(raw.dtype.kind, f"{raw.dtype} values")
        raise InvalidInputError(f"{name} must be real numbers, got {what}: {value!r}")
    return raw.astype(float, copy=False)


def _flatten(value: object) -> list:
    """The leaves of nested lists and tuples."""
    if isinstance(value, (list, tuple)):
        return [leaf for item in value for leaf in _flatten(item)]
    return [value]


def _is_real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def as_real_array(value: object, name: str) -> np.ndarray:
    """``value`` as a finite float array (only real numbers: no bool, str or complex)."""
    array = _real_array(value, name)
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} must be finite")
    return array


def as_real(value: object, name: str) -> float:
    """``value`` as a finite float; bool, str, complex and non-numbers are refused."""
    if not _is_real(value):
        raise InvalidInputError(f"{name} must be a real number, got {value!r}")
    x = float(value)  # type: ignore[arg-type]
    if not math.isfinite(x):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    return x


def as_vector(
    value: object, name: str, size: int | None = None, bound: float | None = None
) -> np.ndarray:
    """``value`` as a finite 1-D float array of length ``size``, entries within ``bound``."""
    arr = _real_array(value, name)
    if arr.ndim != 1:
        raise InvalidInputError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise InvalidInputError(f"{name} must have length {size}, got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        raise InvalidInputError(f"{name} contains NaN or inf: {arr}")
    if bound is not None and arr.size and np.abs(arr).max() > bound:
        raise InvalidInputError(f"{name} must lie within +-{bound:g}, got {arr}")
    return arr


def as_points(value: object, name: str, dim: int) -> np.ndarray:
    """Return ``value`` as a finite ``(m, dim)`` float array; a single point gives m = 1."""
    arr = _real_array(value, name)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidInputError(f"{name} must have shape (m, {dim}), got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} contains NaN or inf")
    return arr


def as_positive(
    value: object, name: str, allow_zero: bool = False, bound: float | None = None
) -> float:
    """``value`` as a finite float > 0 (or >= 0 with ``allow_zero``), at most ``bound``."""
    x = as_real(value, name)
    if x < 0 or (x == 0 and not allow_zero):
        raise InvalidInputError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    if bound is not None and x > bound:
        raise InvalidInputError(f"{name} must be at most {bound:g}, got {value!r}")
    return x


def as_rotation(value: object, dim: int, name: str = "rotation") -> np.ndarray:
    """Return a proper rotation matrix of size ``dim`` (identity for ``None``); in 3-D a
    unit quaternion (w, x, y, z) is taken too (normalised; its sign does not matter)."""
    if value is None:
        return np.eye(dim)
    rot = _real_array(value, name)
    if dim == 3 and rot.shape == (4,):
        norm = float(np.linalg.norm(rot)) if np.all(np.isfinite(rot)) else 0.0
        if not norm > 1e-9:
            raise InvalidInputError(f"{name} as a quaternion (w, x, y, z) must be finite, not 0")
        w, x, y, z = rot / norm
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ])  # fmt: skip
    if rot.shape != (dim, dim) or not np.all(np.isfinite(rot)):
        raise InvalidInputError(
            f"{name} must be a finite {dim}x{dim} matrix, got shape {rot.shape}"
        )
    gram = rot.T @ rot
    gram.flat[:: dim + 1] -= 1.0  # R^T R - I
    if (np.abs(gram) > _gram_tolerance(dim)).any() or _determinant(rot) < 0.0:
        raise InvalidInputError(f"{name} must be a proper rotation (R^T R = I, det R = +1)")
    return rot


@functools.cache
def _gram_tolerance(dim: int) -> np.ndarray:
    """How far a rotation's R^T R may be from I, entry by entry (numpy.allclose's 1e-6
    absolute and 1e-5 relative tolerances)."""
    return 1e-6 + 1e-5 * np.eye(dim)


def _determinant(rot: np.ndarray) -> float:
    """The determinant of a square matrix (2x2 and 3x3 written out: faster)."""
    if rot.shape[0] == 2:
        return float(rot[0, 0] * rot[1, 1] - rot[0, 1] * rot[1, 0])
    if rot.shape[0] != 3:
        return float(np.linalg.det(rot))
    (a, b, c), (d, e, f), (g, h, i) = rot.tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def plain(array: np.ndarray) -> np.ndarray:
    """``array`` as a C-ordered, writable float64 array: itself if it is one, else a copy.

    The compiled kernels are loaded for such arrays; a read-only (e.g.
    ``np.frombuffer`` of a message), strided, Fortran-ordered or float32 one would
    have numba compile them again, for seconds, inside the call that passes it.
    """
    flags = array.flags
    if array.dtype == np.float64 and flags.c_contiguous and flags.writeable:
        return array
    return np.array(array, dtype=np.float64, order="C")
