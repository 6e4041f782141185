"""Input checks shared by the public entry points.

They turn bad input into a clear :class:`~swqp.errors.InvalidInputError` that names
the argument, so that nothing malformed reaches the control loop.
"""

from __future__ import annotations

import math

import numpy as np

from swqp.errors import InvalidInputError


def as_vector(value: object, name: str, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array, checking its length."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be an array of numbers, got {value!r}") from exc
    if arr.ndim != 1:
        raise InvalidInputError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise InvalidInputError(f"{name} must have length {size}, got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        raise InvalidInputError(f"{name} contains NaN or inf: {arr}")
    return arr


def as_points(value: object, name: str, dim: int) -> np.ndarray:
    """Return ``value`` as a finite ``(m, dim)`` float array; a single point gives m = 1."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be an array of numbers, got {value!r}") from exc
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidInputError(f"{name} must have shape (m, {dim}), got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} contains NaN or inf")
    return arr


def as_positive(value: object, name: str, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float > 0 (or >= 0 with ``allow_zero``)."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidInputError(f"{name} must be finite and {bound}, got {value!r}")
    return x


def as_rotation(value: object, dim: int, name: str = "rotation") -> np.ndarray:
    """Return a proper rotation matrix of size ``dim`` (identity for ``None``)."""
    if value is None:
        return np.eye(dim)
    try:
        rot = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a {dim}x{dim} matrix") from exc
    if rot.shape != (dim, dim) or not np.all(np.isfinite(rot)):
        raise InvalidInputError(
            f"{name} must be a finite {dim}x{dim} matrix, got shape {rot.shape}"
        )
    if not np.allclose(rot.T @ rot, np.eye(dim), atol=1e-6) or np.linalg.det(rot) < 0:
        raise InvalidInputError(f"{name} must be a proper rotation (R^T R = I, det R = +1)")
    return rot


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
