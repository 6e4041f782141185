r"""Offscreen MP4 of a simulated trial: the arm, the obstacles, the star world and the trace.

:func:`swqp.simulate` with ``viewer="video"`` builds a :class:`VideoRecorder` and
calls :meth:`VideoRecorder.on_tick` once per control tick. A frame is due at every
multiple of ``1 / fps`` of *simulated* time, so the video plays in real time
whatever the control rate; when the control period is longer than a frame period
the same picture is written several times.

What a frame shows (MuJoCo's own renderer, offscreen):

* the arm's visual geoms, the floor and the goal marker (green); with
  :attr:`VideoOptions.show_capsules`, also the arm's collision capsules (geom group
  3: the Panda's, or a :class:`swqp.UrdfRobot`'s fitted ones, translucent red);
* every obstacle (red) and, fainter, its inflated shape (orange), as mocap geoms;
* in ``"starworld"`` mode, the **proxies** of the controller's star world
  (translucent blue): the boundary of each proxy as a triangle mesh, the
  vertices :math:`x_r + \rho(u)\,u` for the directions :math:`u` of an icosphere,
  with :math:`\rho` the proxy's radial function from its reference point
  (:meth:`swqp.Proxy.radial`; exact because every proxy is star-shaped with
  respect to :math:`x_r`). The mesh is recomputed at most
  :attr:`VideoOptions.proxy_rate_hz` times per simulated second (the proxies
  drawn may lag moving obstacles by up to that period);
* the end-effector trace (a yellow line) and a text overlay (time, mode,
  number of proxies).

OpenGL backend. MuJoCo chooses its backend from the ``MUJOCO_GL`` environment
variable when ``mujoco`` is *imported*, which is before swqp can see it; this
module therefore creates the OpenGL context itself (:func:`gl_backend`): the
user's ``MUJOCO_GL`` if set (``egl``, ``osmesa`` or ``glfw``), else ``glfw`` when
a display is present, else ``egl`` (headless, e.g. Mesa's software renderer), and
in that last case it also sets ``MUJOCO_GL=egl`` in ``os.environ`` so that child
processes and later MuJoCo renderers agree.

Encoding needs the optional extra ``video`` (``pip install "swqp[video]"``:
``imageio`` and ``imageio-ffmpeg``, which ships its own ffmpeg binary).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import mujoco
import numpy as np
import trimesh

from swqp.errors import InvalidInputError, ViewerError

#: OpenGL backends this module can create a context with
GL_BACKENDS = ("egl", "osmesa", "glfw")
#: RGBA of the star-world proxies and of the end-effector trace
PROXY_RGBA = (0.2, 0.45, 0.95, 0.28)
TRACE_RGBA = (0.95, 0.8, 0.1, 1.0)
#: a frame is due when the simulated time is within this of its time, s
_FRAME_TIME_TOL_S = 1e-6
_INSTALL_HINT = 'pip install "swqp[video]"  (or: pip install imageio imageio-ffmpeg)'


def gl_backend() -> str:
    """The OpenGL backend used for offscreen rendering, one of :data:`GL_BACKENDS`.

    ``MUJOCO_GL`` when the user set it; otherwise ``"glfw"`` with a display
    (``DISPLAY`` or ``WAYLAND_DISPLAY``) and ``"egl"`` without one, in which case
    ``MUJOCO_GL=egl`` is also written to ``os.environ``.

    Raises:
        ViewerError: ``MUJOCO_GL`` names a backend not in :data:`GL_BACKENDS`.
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not chosen:
        if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
            return "glfw"
        os.environ["MUJOCO_GL"] = "egl"
        return "egl"
    if chosen not in GL_BACKENDS:
        raise ViewerError(
            f"MUJOCO_GL={chosen!r} cannot render offscreen here; set it to one of {GL_BACKENDS} "
            "(egl: headless, needs libEGL; osmesa: software, needs libOSMesa)"
        )
    return chosen


def _gl_context(backend: str, width: int, height: int) -> Any:
    if backend == "egl":
        from mujoco.egl import GLContext  # noqa: PLC0415  (each backend loads its own libGL)
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext  # noqa: PLC0415
    else:
        from mujoco.glfw import GLContext  # noqa: PLC0415
    return GLContext(width, height)


@dataclass(frozen=True)
class VideoOptions:
    """How :class:`VideoRecorder` renders and encodes.

    Attributes:
        width, height: frame size, pixels (even numbers, for H.264 / yuv420p).
        fps: frames per second of *simulated* time.
        proxy_rate_hz: the proxies' meshes are recomputed at most this often per
            simulated second.
        proxy_subdivisions: icosphere subdivisions of a proxy's mesh (2: 320
            triangles per proxy, 3: 1280).
        show_proxies, show_trace, show_text: draw the star world's proxies, the
            end-effector trace, the text overlay.
        show_capsules: draw the arm's collision capsules (geom group 3).
        trace_spacing_m: a trace point is added once the end-effector has moved
            this far from the previous one, m.
        trace_width_px: width of the trace's line segments, pixels (lines: a
            capsule per segment would cost ~0.3 ms each with a software renderer).
        shadows: render shadows (about 4x slower with a software renderer).
        azimuth_deg, elevation_deg, distance_m, lookat: free camera; ``None``
            chooses from the scenario (:func:`auto_camera`).
        quality: encoder quality, 0 (worst) to 10 (best), imageio's scale.
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    proxy_rate_hz: float = 4.0
    proxy_subdivisions: int = 2
    show_proxies: bool = True
    show_trace: bool = True
    show_text: bool = True
    show_capsules: bool = False
    trace_spacing_m: float = 0.005
    trace_width_px: float = 4.0
    shadows: bool = False
    azimuth_deg: float | None = None
    elevation_deg: float | None = None
    distance_m: float | None = None
    lookat: tuple[float, float, float] | None = None
    quality: float = 7.0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 16 or value % 2:
                raise InvalidInputError(
                    f"VideoOptions.{name} must be an even integer >= 16, got {value!r}"
                )
        for name in ("fps", "proxy_rate_hz", "trace_spacing_m", "trace_width_px"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InvalidInputError(f"VideoOptions.{name} must be > 0, got {value!r}")
        if self.proxy_subdivisions not in range(5):
            raise InvalidInputError("VideoOptions.proxy_subdivisions must be in 0..4")
        if not 0.0 <= self.quality <= 10.0:
            raise InvalidInputError("VideoOptions.quality must be in [0, 10]")


@dataclass(frozen=True)
class Camera:
    """A free camera: looks at ``lookat`` from ``distance_m`` (MuJoCo's free-camera angles).

    Attributes:
        lookat: (3,) point looked at, m.
        distance_m: distance of the camera from ``lookat``, m.
        azimuth_deg: heading of the view direction about z, deg (0: looking along +x).
        elevation_deg: pitch of the view direction, deg (negative: looking down).
    """

    lookat: tuple[float, float, float]
    distance_m: float
    azimuth_deg: float
    elevation_deg: float

    def to_mjv(self) -> mujoco.MjvCamera:
        """The equivalent :class:`mujoco.MjvCamera`."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance_m
        cam.azimuth = self.azimuth_deg
        cam.elevation = self.elevation_deg
        return cam


def auto_camera(
    points: np.ndarray, start: np.ndarray, goal: np.ndarray, options: VideoOptions | None = None
) -> Camera:
    """A camera framing ``points`` (k, 3), seen across the start-goal direction.

    The view is horizontal-perpendicular to ``goal - start`` (so a detour around an
    obstacle shows as a sideways bulge), turned 35 deg for depth, from the side of
    the scene away from the robot base at the origin, looking down 25 deg. Fields
    of ``options`` that are not ``None`` override the automatic values.
    """
    opts = options or VideoOptions()
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = max(0.25, 0.5 * float(np.linalg.norm(hi - lo)))
    along = np.asarray(goal, dtype=float)[:2] - np.asarray(start, dtype=float)[:2]
    if np.linalg.norm(along) < 1e-6:
        along = np.array([0.0, 1.0])
    side = np.array([-along[1], along[0]])
    if side @ center[:2] < 0.0:  # the camera on the far side from the base
        side = -side
    # MuJoCo: camera = lookat - distance * (cos el cos az, cos el sin az, sin el)
    azimuth = math.degrees(math.atan2(-side[1], -side[0])) - 35.0
    return Camera(
        lookat=tuple(float(v) for v in (opts.lookat if opts.lookat is not None else center)),
        distance_m=opts.distance_m if opts.distance_m is not None else 2.9 * radius,
        azimuth_deg=opts.azimuth_deg if opts.azimuth_deg is not None else azimuth,
        elevation_deg=opts.elevation_deg if opts.elevation_deg is not None else -45.0,
    )


# ------------------------------------------------------------------- geometry
def proxy_surface(proxy: Any, directions: np.ndarray) -> np.ndarray:
    r"""(V, 3) boundary points :math:`x_r + \rho(u)\,u` of a star-shaped proxy, m.

    Args:
        proxy: anything with ``reference_point`` (3,) and ``radial(directions)``
            (a :class:`swqp.Proxy`).
        directions: (V, 3) unit directions.
    """
    rho = np.asarray(proxy.radial(directions), dtype=float)
    rho = np.where(np.isfinite(rho), rho, 0.0)
    return np.asarray(proxy.reference_point, dtype=float) + rho[:, None] * directions


@dataclass(frozen=True)
class _Triangles:
    """User-scene triangles: an ``mjGEOM_TRIANGLE`` spans pos, pos + size0 x, pos + size1 y."""

    pos: np.ndarray  # (T, 3)
    size: np.ndarray  # (T, 3)
    mat: np.ndarray  # (T, 9)

    @classmethod
    def from_mesh(cls, vertices: np.ndarray, faces: np.ndarray) -> _Triangles:
        p0, p1, p2 = (vertices[faces[:, k]] for k in range(3))
        e1, e2 = p1 - p0, p2 - p0
        n = np.cross(e1, e2)
        l1, l2, ln = (np.linalg.norm(a, axis=1) for a in (e1, e2, n))
        keep = (l1 > 1e-9) & (l2 > 1e-9) & (ln > 1e-12)
        e1, e2, n, l1, l2, ln = e1[keep], e2[keep], n[keep], l1[keep], l2[keep], ln[keep]
        # columns: the two (non-orthogonal) edge directions and the face normal, so the
        # triangle's local (size0, 0, 0) and (0, size1, 0) land on p1 and p2 and the
        # lighting normal (inverse transpose of this matrix applied to z) is the face's
        mat = np.stack([e1 / l1[:, None], e2 / l2[:, None], n / ln[:, None]], axis=2)
        size = np.column_stack([l1, l2, np.zeros_like(l1)])
        return cls(pos=p0[keep].copy(), size=size, mat=mat.reshape(-1, 9).copy())


# ------------------------------------------------------------------- rendering
class _OffscreenRenderer:
    """MuJoCo offscreen rendering in an OpenGL context this object owns."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, max_geom: int) -> None:
        backend = gl_backend()
        self._gl: Any = None
        self._con: Any = None
        try:
            # the offscreen framebuffer must be at least the frame size
            model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
            model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
            self._gl = _gl_context(backend, width, height)
            self._gl.make_current()
            self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        except Exception as exc:  # noqa: BLE001  (any missing library / GL failure)
            self.close()
            raise ViewerError(
                f"could not create an offscreen OpenGL context with MUJOCO_GL={backend!r} "
                f"({type(exc).__name__}: {exc}); on a headless machine set MUJOCO_GL=egl "
                "(needs libEGL, e.g. Mesa) or MUJOCO_GL=osmesa (needs libOSMesa)"
            ) from exc
        self.model = model
        self.scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self.option = mujoco.MjvOption()
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)

    def update(self, data: mujoco.MjData, camera: mujoco.MjvCamera) -> None:
        """Fill :attr:`scene` from ``data`` (user geoms can be appended afterwards)."""
        mujoco.mjv_updateScene(
            self.model,
            data,
            self.option,
            None,
            camera,
            mujoco.mjtCatBit.mjCAT_ALL.value,
            self.scene,
        )

    def render(self, overlay: tuple[str, str] | None = None) -> np.ndarray:
        """(height, width, 3) uint8 RGB image of :attr:`scene`, top row first."""
        self._gl.make_current()
        mujoco.mjr_render(self.rect, self.scene, self._con)
        if overlay is not None:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_NORMAL.value,
                mujoco.mjtGridPos.mjGRID_TOPLEFT.value,
                self.rect,
                overlay[0],
                overlay[1],
                self._con,
            )
        mujoco.mjr_readPixels(self._rgb, None, self.rect, self._con)
        return np.flipud(self._rgb).copy()

    def close(self) -> None:
        """Free the MuJoCo render context and the OpenGL context (idempotent)."""
        if self._con is not None:
            if self._gl is not None:
                self._gl.make_current()
            self._con.free()
            self._con = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None


def _imageio() -> Any:
    """``imageio.v2``, after checking that its ffmpeg plugin is installed."""
    try:
        import imageio.v2 as imageio  # noqa: PLC0415  (optional extra "video")
        import imageio_ffmpeg  # noqa: F401, PLC0415
    except ImportError as exc:
        raise ViewerError(
            f'viewer="video" needs the optional extra "video" ({exc.name} is missing): '
            f"{_INSTALL_HINT}"
        ) from exc
    return imageio


def _open_writer(imageio: Any, path: Path, options: VideoOptions) -> Any:
    path.parent.mkdir(parents=True, exist_ok=True)
    return imageio.get_writer(
        str(path),
        format="FFMPEG",
        mode="I",
        fps=options.fps,
        codec="libx264",
        quality=options.quality,
        pixelformat="yuv420p",
        macro_block_size=2,
        ffmpeg_log_level="error",
    )


class VideoRecorder:
    """Renders a running simulation offscreen and encodes it as an MP4.

    Use it as a context manager, or call :meth:`close`. Creating it checks the
    optional extra and the OpenGL context, so that :func:`swqp.simulate` fails
    before simulating.

    Args:
        model: the compiled world (:func:`swqp.sim_world.build_world`); its
            offscreen framebuffer is enlarged to the frame size if needed.
        path: the ``.mp4`` file to write (parent directories are created).
        camera: the view; ``None`` frames the model's geoms at t = 0
            (:func:`auto_camera` needs ``start`` and ``goal`` then).
        options: :class:`VideoOptions`.
        label: text shown in the overlay (e.g. scenario and mode).
        start, goal: (3,) end-effector start and goal, m, for the automatic camera.
        points: (k, 3) points the automatic camera must frame, m.

    Raises:
        ViewerError: the extra ``video`` is not installed, or no OpenGL context.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        path: str | Path,
        camera: Camera | None = None,
        options: VideoOptions | None = None,
        label: str = "",
        start: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        points: np.ndarray | None = None,
    ) -> None:
        self.options = opts = options or VideoOptions()
        self.path = Path(path)
        if camera is None:
            if start is None or goal is None:
                raise InvalidInputError("VideoRecorder needs a camera, or start and goal")
            frame_pts = [np.asarray(start), np.asarray(goal)]
            if points is not None:
                frame_pts.append(np.asarray(points, dtype=float).reshape(-1, 3))
            camera = auto_camera(np.vstack(frame_pts), start, goal, opts)
        self.camera = camera
        self.label = label
        imageio = _imageio()
        sphere = trimesh.creation.icosphere(subdivisions=opts.proxy_subdivisions)
        directions, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
        self._directions, self._faces = directions, faces
        max_geom = model.ngeom + 16 * len(faces) + 4000
        # the OpenGL context first: no file is written when it cannot be created
        self._renderer = _OffscreenRenderer(model, opts.width, opts.height, max_geom)
        try:
            self._writer = _open_writer(imageio, self.path, opts)
        except Exception:
            self._renderer.close()
            raise
        self._renderer.option.geomgroup[3] = int(opts.show_capsules)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = opts.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self._mjv_camera = camera.to_mjv()
        self._next_frame = 0
        self._trace: list[np.ndarray] = []
        self._proxy_meshes: list[_Triangles] = []
        self._proxy_count = 0
        self._proxy_time = -math.inf
        self.frames = 0
        self.render_time_s = 0.0

    # ------------------------------------------------------------------ loop
    def frame_time(self, k: int) -> float:
        """Simulated time of frame ``k``, s."""
        return k / self.options.fps

    def on_tick(self, t: float, data: mujoco.MjData, ee: np.ndarray, world: Any = None) -> None:
        """Record one control tick; render the frames that are due at time ``t``.

        Args:
            t: simulated time of ``data``, s.
            data: the simulation state (only read).
            ee: (3,) end-effector position, m.
            world: the star world of the tick (``cmd.world``) or ``None``.
        """
        ee = np.asarray(ee, dtype=float)
        if not self._trace or np.linalg.norm(ee - self._trace[-1]) >= self.options.trace_spacing_m:
            self._trace.append(ee.copy())
        due = 0
        while self.frame_time(self._next_frame + due) <= t + _FRAME_TIME_TOL_S:
            due += 1
        if due == 0:
            return
        image = self.render(t, data, ee, world)
        for _ in range(due):
            self._writer.append_data(image)
        self._next_frame += due
        self.frames += due

    def render(
        self, t: float, data: mujoco.MjData, ee: np.ndarray, world: Any = None
    ) -> np.ndarray:
        """(height, width, 3) uint8 image of the state ``data`` at time ``t``.

        Raises:
            ViewerError: rendering failed.
        """
        start = time.perf_counter()
        opts = self.options
        r = self._renderer
        try:
            r.update(data, self._mjv_camera)
            if opts.show_proxies:
                self._refresh_proxies(t, world)
                for mesh in self._proxy_meshes:
                    self._add_triangles(mesh)
            if opts.show_trace:
                self._add_trace(np.asarray(ee, dtype=float))
            overlay = None
            if opts.show_text:
                names = ["t", "proxies"] if world is not None else ["t"]
                values = [f"{t:6.2f} s"] + ([str(self._proxy_count)] if world is not None else [])
                if self.label:
                    names.insert(0, "run")
                    values.insert(0, self.label)
                overlay = ("\n".join(names), "\n".join(values))
            image = r.render(overlay)
        except ViewerError:
            raise
        except Exception as exc:  # noqa: BLE001  (any GL / MuJoCo failure mid-run)
            raise ViewerError(
                f"offscreen rendering failed at t = {t:.3f} s ({type(exc).__name__}: {exc})"
            ) from exc
        self.render_time_s += time.perf_counter() - start
        return image

    def close(self) -> None:
        """Finish the MP4 and free the OpenGL context (idempotent)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        self._renderer.close()

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ------------------------------------------------------------- user scene
    def _refresh_proxies(self, t: float, world: Any) -> None:
        if world is None:
            self._proxy_meshes, self._proxy_count, self._proxy_time = [], 0, -math.inf
            return
        if t - self._proxy_time < 1.0 / self.options.proxy_rate_hz - _FRAME_TIME_TOL_S:
            return
        proxies: Sequence[Any] = getattr(world, "proxies", ())
        self._proxy_meshes = [
            _Triangles.from_mesh(proxy_surface(p, self._directions), self._faces) for p in proxies
        ]
        self._proxy_count = len(proxies)
        self._proxy_time = t

    def _free_geoms(self) -> int:
        scene = self._renderer.scene
        return scene.maxgeom - scene.ngeom

    def _add_triangles(self, mesh: _Triangles) -> None:
        scene = self._renderer.scene
        rgba = np.asarray(PROXY_RGBA, dtype=np.float32)
        for k in range(min(len(mesh.pos), self._free_geoms())):
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                mujoco.mjtGeom.mjGEOM_TRIANGLE.value,
                mesh.size[k],
                mesh.pos[k],
                mesh.mat[k],
                rgba,
            )
            scene.ngeom += 1

    def _add_trace(self, ee: np.ndarray) -> None:
        scene = self._renderer.scene
        points = [*self._trace, ee]
        rgba = np.asarray(TRACE_RGBA, dtype=np.float32)
        zeros3, eye9 = np.zeros(3), np.eye(3).reshape(9)
        width = self.options.trace_width_px
        for a, b in zip(points[:-1], points[1:], strict=True):
            if self._free_geoms() <= 0:
                break
            if np.linalg.norm(b - a) < 1e-9:
                continue
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE.value, zeros3, zeros3, eye9, rgba)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE.value, width, a, b)
            scene.ngeom += 1
