"""Collision mesh files: their vertices, their fitted capsules cached on disk, and
STL copies of the meshes MuJoCo cannot read.

Meshes are read with trimesh (STL, OBJ, PLY, OFF, GLB; COLLADA ``.dae`` through
pycollada). Fitting capsules to a mesh takes up to a few seconds
(:mod:`swqp.robots.capsule_fit`), so each fit is computed once and kept in the user
cache folder (:func:`cache_dir`), in a file named after the SHA-256 of the mesh
file's bytes, its scale and the fit's parameters: an edited mesh gets a new fit,
and a cache file that cannot be read or does not hold a valid fit is ignored and
written again.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from swqp.errors import RobotModelError
from swqp.robots.capsule_fit import CapsuleFit, FitParams, FittedCapsule, fit_capsules

#: version of the fit's algorithm, part of every cache key: bump it when the fit changes
FIT_VERSION = 2
#: mesh formats MuJoCo's compiler reads itself (others are converted to STL)
MUJOCO_MESH_SUFFIXES = (".stl", ".obj", ".msh")


def cache_dir() -> Path:
    """The folder of swqp's cached files.

    ``$SWQP_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/swqp``, else
    ``~/.cache/swqp``. It is created when something is written to it.
    """
    explicit = os.environ.get("SWQP_CACHE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "swqp"


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, hexadecimal."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _load_trimesh(path: Path) -> object:
    try:
        import trimesh  # noqa: PLC0415  (heavy; only for meshes)
    except ImportError as exc:  # pragma: no cover - a dependency of swqp
        raise RobotModelError(
            "reading collision meshes needs trimesh: pip install trimesh"
        ) from exc
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001  (any loader's error: name the file)
        hint = " (COLLADA needs pycollada: pip install pycollada)" if path.suffix == ".dae" else ""
        raise RobotModelError(f"could not read the mesh {path}: {exc}{hint}") from exc
    if len(getattr(mesh, "vertices", ())) == 0:
        raise RobotModelError(f"the mesh {path} has no vertices")
    return mesh


def mesh_vertices(path: str | Path, scale: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) vertices of a mesh file in its own frame, m, times ``scale`` (3,)."""
    mesh = _load_trimesh(Path(path))
    vertices = np.asarray(mesh.vertices, dtype=float)  # type: ignore[attr-defined]
    if scale is not None:
        vertices = vertices * np.asarray(scale, dtype=float)
    return vertices


def write_atomically(path: Path, write: object) -> None:
    """Write ``path`` with ``write(tmp)`` into a temporary file renamed over it (readers
    never see half a file); skipped when the cache folder cannot be written (a
    read-only home: the fit is then recomputed)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        os.close(handle)
        try:
            write(Path(tmp))  # type: ignore[operator]
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    except OSError:
        pass


def _fit_to_json(fit: CapsuleFit) -> str:
    capsules = [[c.p0.tolist(), c.p1.tolist(), c.radius] for c in fit.capsules]
    return json.dumps({"version": FIT_VERSION, "hull_volume": fit.hull_volume,
                       "capsules": capsules})  # fmt: skip


def _fit_from_json(text: str) -> CapsuleFit | None:
    """The fit in a cache file, or None when it is not a valid one."""
    try:
        data = json.loads(text)
        if data["version"] != FIT_VERSION:
            return None
        capsules = []
        for p0, p1, radius in data["capsules"]:
            a, b, r = np.array(p0, dtype=float), np.array(p1, dtype=float), float(radius)
            if a.shape != (3,) or b.shape != (3,) or not np.isfinite([*a, *b, r]).all() or r < 0:
                return None
            capsules.append(FittedCapsule(a, b, r))
        hull_volume = float(data["hull_volume"])
    except (ValueError, KeyError, TypeError):
        return None
    if not capsules or not np.isfinite(hull_volume):
        return None
    return CapsuleFit(tuple(capsules), hull_volume)


def mesh_capsules(
    path: str | Path, scale: np.ndarray | None = None, params: FitParams | None = None
) -> CapsuleFit:
    """The capsules of a mesh file, in the mesh's frame, from the cache or fitted now.

    Args:
        path: the mesh file.
        scale: (3,) per-axis scale of the vertices (URDF ``<mesh scale>``); ones if None.
        params: the fit's parameters (:class:`FitParams` defaults if None).
    """
    params = params or FitParams()
    file = Path(path)
    scale_v = np.ones(3) if scale is None else np.asarray(scale, dtype=float)
    key = hashlib.sha256(
        f"{file_digest(file)}|{scale_v.tolist()}|{params.key()}|{FIT_VERSION}".encode()
    ).hexdigest()
    cached = cache_dir() / "capsules" / f"{key}.json"
    try:
        hit = _fit_from_json(cached.read_text())
    except (OSError, UnicodeDecodeError):
        hit = None
    if hit is not None:
        return hit
    fit = fit_capsules(mesh_vertices(file, scale_v), params)
    text = _fit_to_json(fit)
    write_atomically(cached, lambda tmp: tmp.write_text(text))
    return fit


def _is_binary_stl(path: Path) -> bool:
    """Whether ``path`` is a whole binary STL file: 84 header bytes, then 50 per
    triangle, as many as the header says (a cut or foreign file is not)."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as handle:
            handle.seek(80)
            count = int.from_bytes(handle.read(4), "little")
    except OSError:
        return False
    return count > 0 and size == 84 + 50 * count


def mujoco_mesh(path: str | Path) -> Path:
    """A mesh file MuJoCo can read: ``path`` itself (STL, OBJ), else an STL copy
    converted with trimesh into the cache folder (named after the source's hash)."""
    file = Path(path)
    if file.suffix.lower() in MUJOCO_MESH_SUFFIXES:
        return file
    target = cache_dir() / "meshes" / f"{file.stem}-{file_digest(file)[:16]}.stl"
    if _is_binary_stl(target):
        return target
    mesh = _load_trimesh(file)
    write_atomically(target, lambda tmp: mesh.export(str(tmp), file_type="stl"))  # type: ignore[attr-defined]
    if not target.is_file():
        raise RobotModelError(
            f"could not write an STL copy of {file} into {target.parent}; set SWQP_CACHE_DIR "
            "to a writable folder"
        )
    return target
