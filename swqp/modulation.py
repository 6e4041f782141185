r"""Dynamical-system modulation: the end-effector velocity target (docs/design.md §4).

A nominal attractor :math:`f(x) = k (x_g - x)`, saturated at a maximum speed, is
deformed around every obstacle (or star-world proxy) so that the flow slides along
obstacle boundaries instead of entering them, following Huber, Billard & Slotine,
"Avoidance of convex and concave obstacles with convergence ensured through
contraction", RA-L 2019 (below *Huber 2019*), and Huber, Slotine & Billard,
"Avoiding dense and dynamic obstacles in enclosed spaces", T-RO 2022 (*Huber 2022*).

Per obstacle (Huber 2019, Sec. III):

.. math::

    \dot x = M(x)\, f(x), \qquad M = E D E^{-1}, \qquad
    E = [r, e_1, \dots, e_{n-1}], \qquad
    D = \mathrm{diag}(1 - h, 1 + h, \dots, 1 + h), \qquad h = \Gamma^{-1/\rho},

with :math:`r = (x - x_r)/\|x - x_r\|` the reference direction and
:math:`e_j` an orthonormal basis of the tangent hyperplane :math:`n^\perp`. Because
all tangent eigenvalues are equal, :math:`M` does not depend on which tangent basis
is chosen: writing :math:`v = a r + t` with :math:`t \perp n` gives
:math:`a = n^\top v / n^\top r` and

.. math::

    M v = \lambda_e v + (\lambda_r - \lambda_e) \frac{n^\top v}{n^\top r}\, r .

The hot path uses this basis-free form. It is continuous in :math:`n` everywhere,
so the tangent-basis jump of the reference code (normal near :math:`\pm z`) cannot
occur, and it holds in any dimension. :func:`tangent_basis` and
:func:`modulation_matrix` build the explicit :math:`E D E^{-1}` for inspection and
tests. On the boundary :math:`\Gamma = 1`: :math:`n^\top M v = \lambda_r n^\top v = 0`
(impenetrability), for any reference direction with :math:`n^\top r \ne 0`.

What this module adds to, or fixes in, the reference implementation (docs/design.md §4.7):

* a cut-off per obstacle: beyond ``cutoff_gamma`` an obstacle has no effect, with a
  C1 blend; a far obstacle never disables the others;
* the tail effect is removed (Huber 2019, Sec. III-D) with a C1 fade to identity;
* moving obstacles are avoided in their own frame (Huber 2019, Sec. V):
  :math:`\dot x_i = M_i (f - v_i + s_i) + v_i`, with a **sidestep** :math:`s_i`.
  Without it, an obstacle coming straight at x (or at a goal x holds) is a saddle
  of the relative flow: :math:`f - v_i` points at its centre, M removes the normal
  part and nothing is left, so x is pushed ahead of the obstacle at its speed (a
  snowplough) until the arm runs out of room or into a joint limit. The sidestep
  is the part of the approach the obstacle makes toward x, :math:`\sigma\,
  \max(n^\top v_i, 0)` (``ModulationParams.sidestep`` = σ), turned along the
  tangent pointing away from the obstacle's line of travel: the way out of its path
  that is shortest. It is added only while :math:`f - v_i` points into the
  obstacle, and it is tangent, so the impenetrability below is unchanged;
* several obstacles are combined either as Huber does (weighted mean of the
  modulated directions in the tangent space of the sphere at the nominal
  direction, Huber 2019, Sec. IV) or as the seed paper does (a weighted sum of
  matrices, rescaled to the nominal speed);
* an enclosing workspace boundary is modulated as an inverted obstacle
  (Huber 2022, Sec. III, "inverted obstacles"): :class:`swqp.workspace.WorkspaceBoundary`.

Guarantees (impenetrability, convergence) hold for disjoint obstacles with the goal
outside all of them, in continuous time; the QP's distance constraints keep a
discrete-time robot safe (docs/design.md §5.3).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swqp._modulation_kernels import modulate_sets
from swqp._validation import as_positive, as_vector, plain
from swqp.errors import InvalidInputError
from swqp.geometry.base import Obstacle
from swqp.geometry.table import ShapeTable, embed_point
from swqp.sets import SetPack
from swqp.starworld.hull import Proxy
from swqp.workspace import WorkspaceBoundary


# ---------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class ModulationParams:
    r"""Parameters of :func:`modulate`. Defaults suit a Panda end effector.

    Attributes:
        max_speed_mps: cap of the nominal speed, m/s. The modulated speed never
            exceeds it near static obstacles; near moving obstacles it may exceed it
            by at most the obstacles' speed (escape, see :func:`modulate`).
        attractor_gain: gain k of the nominal DS :math:`f = k (x_g - x)`, 1/s,
            saturated at ``max_speed_mps``. Linear near the goal so that the flow
            converges (the seed paper's unit vector chatters at the goal).
        reactivity: Huber's :math:`\rho > 0` in :math:`h = \Gamma^{-1/\rho}`; larger
            values make an obstacle felt from further away.
        cutoff_gamma: :math:`\Gamma_c > 1`; an obstacle with :math:`\Gamma \ge \Gamma_c`
            has no effect at all. Both the eigenvalue offset h and the weight reach
            zero there with zero slope (C1). Per obstacle.
        cutoff_blend: fraction of :math:`[1, \Gamma_c]`, at its far end, over which h
            is blended to zero, in (0, 1]. Closer than that, h is Huber's exactly.
        combination: ``"directional"`` (Huber 2019, Sec. IV: weighted mean of the
            modulated directions in angle space, magnitude the weighted mean of the
            magnitudes) or ``"matrix"`` (the seed paper: :math:`\sum_i w_i M_i`
            applied to the nominal velocity, rescaled to the nominal speed).
        tail_effect: ``False`` removes the tail effect: when the velocity relative
            to an obstacle points away from it (:math:`n^\top v \ge 0`) the radial
            contraction is not applied and the tangential stretch fades out.
        tail_blend: width, in :math:`\cos` of the angle between the relative velocity
            and the tangent plane, over which the tangential stretch fades to 1 when
            moving away, in (0, 1]. Beyond it M = I exactly.
        weight_power: exponent p of the raw weights
            :math:`\tilde w = (1/(\Gamma - 1) - 1/(\Gamma_c - 1))^p`, >= 1 (p > 1
            makes the weights C1 at the cut-off).
        sidestep: gain of the sidestep around an approaching moving obstacle, >= 0
            (:func:`modulate`); 0 is Huber's moving-obstacle modulation unchanged.
    """

    max_speed_mps: float = 0.25
    attractor_gain: float = 2.0
    reactivity: float = 1.0
    cutoff_gamma: float = 5.0
    cutoff_blend: float = 0.5
    combination: str = "directional"
    tail_effect: bool = False
    tail_blend: float = 0.2
    weight_power: float = 2.0
    sidestep: float = 1.0

    def __post_init__(self) -> None:
        for name in ("max_speed_mps", "attractor_gain", "reactivity"):
            as_positive(getattr(self, name), f"ModulationParams.{name}")
        c = self.cutoff_gamma
        if not (np.isfinite(c) and c > 1.0):
            raise InvalidInputError(
                f"ModulationParams.cutoff_gamma must be finite and > 1, got {c!r}"
            )
        for name in ("cutoff_blend", "tail_blend"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.0 < value <= 1.0):
                raise InvalidInputError(f"ModulationParams.{name} must be in (0, 1], got {value!r}")
        if not (np.isfinite(self.weight_power) and self.weight_power >= 1.0):
            raise InvalidInputError(
                f"ModulationParams.weight_power must be >= 1, got {self.weight_power!r}"
            )
        if not (np.isfinite(self.sidestep) and self.sidestep >= 0.0):
            raise InvalidInputError(
                f"ModulationParams.sidestep must be >= 0, got {self.sidestep!r}"
            )
        if self.combination not in ("directional", "matrix"):
            raise InvalidInputError(
                "ModulationParams.combination must be 'directional' or 'matrix', "
                f"got {self.combination!r}"
            )

    @classmethod
    def from_config(cls, config: object, **changes: object) -> ModulationParams:
        """Speed cap, gain and sidestep from a :class:`swqp.config.ControllerConfig`, plus
        ``changes``."""
        base = {
            "max_speed_mps": float(config.max_ee_speed_mps),  # type: ignore[attr-defined]
            "attractor_gain": float(config.attractor_gain),  # type: ignore[attr-defined]
            "sidestep": float(config.sidestep_gain),  # type: ignore[attr-defined]
        }
        base.update(changes)
        return cls(**base)  # type: ignore[arg-type]


DEFAULT_PARAMS = ModulationParams()


# ---------------------------------------------------------------------- obstacles
class StarShaped(Protocol):
    """What :func:`modulate` needs of an obstacle or star-world proxy."""

    @property
    def reference_point(self) -> np.ndarray: ...

    def gamma(self, points: np.ndarray) -> np.ndarray: ...

    def normal(self, points: np.ndarray) -> np.ndarray: ...


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class Modulation:
    """Result of :func:`modulate` at one point.

    Attributes:
        velocity: (n,) modulated velocity target, m/s.
        nominal: (n,) nominal attractor velocity, m/s.
        gammas: (k,) Γ of every obstacle at x (same order as the input).
        weights: (k,) weight of every obstacle in the combination (0 beyond its
            cut-off).
        nominal_weight: weight left on the unmodulated nominal velocity, in [0, 1].
        inside: index of the obstacle containing x (smallest Γ < 1), or -1.
        boundary_gamma: Γ_b of the workspace boundary (inf when there is none).
        boundary_weight: weight of the boundary in the combination.
        outside_boundary: True when x is outside the workspace boundary (Γ_b < 1).
    """

    velocity: np.ndarray
    nominal: np.ndarray
    gammas: np.ndarray
    weights: np.ndarray
    nominal_weight: float
    inside: int
    boundary_gamma: float = float("inf")
    boundary_weight: float = 0.0
    outside_boundary: bool = False

    @property
    def speed(self) -> float:
        """Norm of :attr:`velocity`, m/s."""
        return float(np.linalg.norm(self.velocity))

    @property
    def is_modulated(self) -> bool:
        """True when some obstacle (or the boundary) is within its cut-off."""
        return bool(self.nominal_weight < 1.0 or self.inside >= 0 or self.outside_boundary)


# ---------------------------------------------------------------------- building blocks
def _saturated_attractor(x: np.ndarray, goal: np.ndarray, params: ModulationParams) -> np.ndarray:
    v = params.attractor_gain * (goal - x)
    speed = float(np.sqrt(v @ v))
    if speed > params.max_speed_mps:
        v *= params.max_speed_mps / speed
    return v


def nominal_velocity(
    x: np.ndarray, goal: np.ndarray, params: ModulationParams = DEFAULT_PARAMS
) -> np.ndarray:
    r"""Nominal attractor velocity :math:`f(x) = k (x_g - x)` saturated at ``max_speed_mps``.

    Args:
        x: (n,) position, m.
        goal: (n,) attractor, m.
        params: gain and speed cap.

    Returns:
        (n,) velocity, m/s; exactly zero at the goal.
    """
    p = as_vector(x, "x")
    return _saturated_attractor(p, as_vector(goal, "goal", p.shape[0]), params)


def tangent_basis(normal: np.ndarray) -> np.ndarray:
    r"""(n, n-1) orthonormal basis of the hyperplane orthogonal to a unit ``normal``.

    The fixed basis :math:`e_1, \dots, e_{n-1}` is carried by the rotation that takes
    :math:`e_0` to ``normal`` in the plane they span (Rodrigues):
    :math:`R = I + K + K^2/(1 + c)`, :math:`K = n e_0^\top - e_0 n^\top`,
    :math:`c = n_0`. It is smooth for every normal except :math:`-e_0` (pointing
    along -x), in particular around :math:`\pm z`; at -x it returns
    :math:`e_1, \dots, e_{n-1}` (a jump there only: no continuous tangent frame
    exists on the whole sphere). :func:`modulate` does not need it
    (see the module docstring).
    """
    nv = as_vector(normal, "normal")
    nv = nv / np.linalg.norm(nv)
    dim = nv.shape[0]
    eye = np.eye(dim)
    c = nv[0]
    if c < -1.0 + 1e-12:
        return eye[:, 1:]
    k = np.outer(nv, eye[0]) - np.outer(eye[0], nv)
    rot = eye + k + (k @ k) / (1.0 + c)
    return rot[:, 1:]


def modulation_matrix(
    reference_direction: np.ndarray,
    normal: np.ndarray,
    gamma: float,
    reactivity: float = 1.0,
) -> np.ndarray:
    r"""Huber 2019's :math:`M = E D E^{-1}` built explicitly (inspection and tests).

    :math:`E = [r, e_1, \dots]` with :func:`tangent_basis` of ``normal``,
    :math:`D = \mathrm{diag}(1 - h, 1 + h, \dots)`, :math:`h = \Gamma^{-1/\rho}`
    (no cut-off, no tail handling). For :math:`\Gamma < 1` the same formula is used
    (h > 1); :func:`modulate` does not use it there.
    """
    r = as_vector(reference_direction, "reference_direction")
    n = as_vector(normal, "normal", r.shape[0])
    g = as_positive(gamma, "gamma")
    h = g ** (-1.0 / as_positive(reactivity, "reactivity"))
    e = np.column_stack([r / np.linalg.norm(r), tangent_basis(n)])
    d = np.diag(np.r_[1.0 - h, np.full(r.shape[0] - 1, 1.0 + h)])
    return e @ d @ np.linalg.inv(e)


def _point(value: object, name: str, size: int | None = None) -> np.ndarray:
    """Fast check of a 1-D finite float vector (the common case costs ~1 us).

    A read-only or strided vector comes back as a copy (:func:`plain`)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1:
        if size is not None and value.shape[0] != size:
            raise InvalidInputError(f"{name} must have length {size}, got {value.shape[0]}")
        if not np.isfinite(value).all():
            raise InvalidInputError(f"{name} contains NaN or inf: {value}")
    else:
        value = as_vector(value, name, size)
    return plain(value)


def _evaluate(
    x: np.ndarray, sets: Sequence[StarShaped] | SetPack, cutoff: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Γ (k,), outward normals (k, n), reference points (k, n) and velocities (k, n) of
    every set at x. A set that is surely beyond its cut-off (x farther from its
    reference point than ``cutoff`` times the radius of a ball about it that holds it)
    gets Γ = inf and no normal. swqp's sets (proxies, obstacles) are evaluated packed
    (:class:`swqp.sets.SetPack`, one compiled pass); other star-shaped objects through
    their own ``gamma`` and ``normal``."""
    dim = x.shape[0]
    if not isinstance(sets, SetPack) and all(isinstance(s, (Proxy, Obstacle)) for s in sets):
        if any(s.dim != dim for s in sets):
            raise InvalidInputError(f"the obstacles must be {dim}-D, as x")
        sets = SetPack(sets)
    if isinstance(sets, SetPack):
        gam, normal = sets.gamma_normal(embed_point(x), cutoff)
        if np.isnan(gam).any():
            raise InvalidInputError("an obstacle returned a non-finite gamma")
        return gam, normal[:, :dim], sets.ref[:, :dim], sets.vel[:, :dim]
    k = len(sets)
    gam = np.full(k, np.inf)
    normal = np.zeros((k, dim))
    ref = np.empty((k, dim))
    vel = np.zeros((k, dim))
    for i, s in enumerate(sets):
        try:
            rp = np.asarray(s.reference_point, dtype=float).reshape(-1)
            v = getattr(s, "velocity", None)
            radius = getattr(s, "bounding_radius", None)
        except AttributeError as exc:
            raise InvalidInputError(
                f"obstacle {i} ({type(s).__name__}) must expose reference_point, "
                "gamma(points) and normal(points)"
            ) from exc
        if rp.shape[0] != dim:
            raise InvalidInputError(f"obstacle {i} is {rp.shape[0]}-D but x has length {dim}")
        ref[i] = rp
        if v is not None:
            vel[i] = v
        d = x - rp
        if radius is not None and float(d @ d) >= (cutoff * float(radius)) ** 2:
            continue
        pair = getattr(s, "gamma_normal", None)
        if pair is not None:
            g, n = pair(x[None, :])
        else:
            g, n = s.gamma(x[None, :]), s.normal(x[None, :])
        gam[i] = float(np.asarray(g).reshape(-1)[0])
        normal[i] = np.asarray(n, dtype=float).reshape(-1)[:dim]
    if not (np.isfinite(normal).all() and np.isfinite(vel).all()) or np.isnan(gam).any():
        raise InvalidInputError("an obstacle returned a non-finite gamma, normal or velocity")
    return gam, normal, ref, vel


def _escape(*candidates: np.ndarray) -> np.ndarray:
    """The first of ``candidates`` that is not (nearly) zero, normalised; else e_0."""
    for cand in candidates:
        norm = float(np.sqrt(cand @ cand))
        if norm > 1e-12:
            return cand / norm
    out = np.zeros_like(candidates[0])
    out[0] = 1.0
    return out


#: a moving obstacle counts as closer by the way it travels in this time, s
CLEAR_LOOKAHEAD_S = 1.0


def clear_goal_radius(goal: np.ndarray, raw: ShapeTable, clearance_m: float, cap_m: float) -> float:
    """Radius of the clear goal ball of :func:`modulate`, m: the distance from ``goal``
    (3,) to the nearest of the real obstacles ``raw`` less ``clearance_m`` (a moving
    one's also less the way it travels in :data:`CLEAR_LOOKAHEAD_S`), in [0, ``cap_m``].

    The ball is free of the real obstacles, not of their inflation: inside it the end
    effector may enter an obstacle's margin layer on its way to a goal next to it, as
    the links may (their distance rows keep ``clearance_m`` from the real shapes).
    """
    if cap_m <= 0.0 or len(raw) == 0:
        return max(cap_m, 0.0)
    d = raw.point_distance(np.arange(len(raw)), embed_point(goal)[None, :])[0][:, 0]
    if raw.velocity.any():
        d = d - CLEAR_LOOKAHEAD_S * np.sqrt(np.einsum("nd,nd->n", raw.velocity, raw.velocity))
    return min(max(float(d.min()) - clearance_m, 0.0), cap_m)


def _kernel_params(
    params: ModulationParams,
) -> tuple[float, float, bool, float, float, float, bool, float]:
    """The fields of ``params`` as the trailing arguments of the compiled kernels."""
    return (
        params.reactivity,
        params.cutoff_blend,
        params.tail_effect,
        params.tail_blend,
        params.weight_power,
        params.max_speed_mps,
        params.combination == "matrix",
        params.sidestep,
    )


def modulate(
    x: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[StarShaped] | SetPack,
    params: ModulationParams = DEFAULT_PARAMS,
    boundary: WorkspaceBoundary | None = None,
    goal_clear_m: float = 0.0,
) -> Modulation:
    r"""Velocity target at ``x``: the nominal attractor modulated around ``obstacles``.

    For each obstacle (or proxy) i within its cut-off, with :math:`v_i` its velocity
    (Huber 2019, Sec. III and V):

    .. math::

        u_i = M_i(x)\,(f(x) - v_i), \qquad \dot x_i = \mathrm{sat}(u_i) + v_i,

    where sat scales :math:`u_i` down to ``max_speed_mps`` without turning it. On
    :math:`\Gamma_i = 1` the relative velocity :math:`\dot x_i - v_i` has no inward
    normal component, and the weight of obstacle i is 1, so the combined velocity
    inherits this: the flow cannot enter an obstacle (continuous time).

    Combination (weights :math:`w_i` of Huber 2022, :math:`w_0` on f):

    * ``"directional"`` (Huber 2019, Sec. IV): with :math:`\hat f = f/\|f\|`,
      :math:`\bar\kappa = \sum_i w_i \log_{\hat f}(\dot x_i/\|\dot x_i\|)`,
      :math:`\dot x = (w_0\|f\| + \sum_i w_i \|\dot x_i\|)\, \exp_{\hat f}(\bar\kappa)`;
    * ``"matrix"`` (seed paper, Sec. "Modulation Matrix"):
      :math:`u = w_0 f + \sum_i w_i M_i (f - v_i)`, rescaled to the norm of the
      unmodulated :math:`w_0 f + \sum_i w_i (f - v_i)` (capped at
      ``max_speed_mps``), plus :math:`\sum_i w_i v_i`. Unlike the paper, speeding
      u up never speeds up its component into the dominant obstacle (the paper's
      plain rescaling drove trajectories into obstacles near the saddle point).

    The workspace ``boundary`` takes part as one more (inverted) obstacle.

    **Clear goal ball.** Near a goal close to a set the modulation keeps the flow safe
    but slow: Γ is near 1 there, and the part of f toward the set is scaled by
    :math:`1 - 1/\Gamma`, so the last centimetres take many seconds. Inside a ball of
    radius :math:`\rho` = ``goal_clear_m`` about the goal that the caller knows to be
    free (:func:`clear_goal_radius`), the field is blended into f:
    :math:`\dot x = (1 - \beta)\,\dot x_{mod} + \beta f` with
    :math:`\beta = \mathrm{smoothstep}(2 - 2\|x - x_g\|/\rho)` (f alone within
    :math:`\rho/2`, the field alone from :math:`\rho` on). Outside the ball the
    field is untouched; inside it x moves toward the goal and cannot leave the free
    ball that way.

    Edge cases, chosen to be safe and never NaN:

    * no obstacle within its cut-off: the nominal velocity, exactly;
    * x inside an obstacle (Γ < 1, the one with smallest Γ): escape along its outward
      normal at ``max_speed_mps`` relative to the obstacle,
      :math:`\dot x = v_i + s_{max} n_i` (away from x_r if the normal is degenerate,
      e.g. at the reference point; along f if both are);
    * x outside the workspace boundary: back in along the inward normal at
      ``max_speed_mps`` (an obstacle containing x takes precedence);
    * x at the goal with static obstacles: zero; with a moving obstacle in range the
      field still moves x out of its way;
    * speed: at most ``max_speed_mps`` plus the largest speed of an obstacle in range
      (equal to ``max_speed_mps`` when they are all static).

    Args:
        x: (n,) end-effector position, m.
        goal: (n,) attractor, m.
        obstacles: obstacles or star-world proxies, all n-D (or a
            :class:`swqp.sets.SetPack` of them); other sets need ``reference_point``,
            ``gamma(points)``, ``normal(points)`` (outward unit) and optionally
            ``velocity`` (m/s).
        params: see :class:`ModulationParams`.
        boundary: optional enclosing workspace region.
        goal_clear_m: radius of a free ball about the goal, m (the clear goal ball
            above); 0: none.

    Returns:
        :class:`Modulation`.

    Raises:
        InvalidInputError: non-finite or mis-shaped x / goal, obstacles of another
            dimension, or an obstacle returning non-finite values.
    """
    x = _point(x, "x")
    dim = x.shape[0]
    goal = _point(goal, "goal", dim)
    if boundary is not None and boundary.dim != dim:
        raise InvalidInputError(f"boundary is {boundary.dim}-D but x has length {dim}")
    f = _saturated_attractor(x, goal, params)
    cutoff = params.cutoff_gamma
    gam, normals, refs, vels = _evaluate(x, obstacles, cutoff)
    k = gam.shape[0]
    b_gamma = float("inf")
    if boundary is not None:
        b_gamma, b_normal = boundary.gamma_normal_at(x)

    def result(
        velocity: np.ndarray, weights: np.ndarray, w0: float, inside: int, wb: float = 0.0
    ) -> Modulation:
        return Modulation(velocity, f, gam, weights, w0, inside, b_gamma, wb, b_gamma < 1.0)

    # ------------------------------------------------ inside an obstacle / outside boundary
    nearest = float(gam.min()) if k else math.inf
    if nearest < 1.0:
        i = int(np.argmin(gam))
        direction = _escape(normals[i], x - refs[i], f)
        weights = np.zeros(k)
        weights[i] = 1.0
        return result(vels[i] + params.max_speed_mps * direction, weights, 0.0, i)
    if b_gamma < 1.0:
        direction = _escape(b_normal, boundary.center - x, f)  # type: ignore[union-attr]
        return result(params.max_speed_mps * direction, np.zeros(k), 0.0, -1, 1.0)

    # ------------------------------------------------ far from everything: identity
    b_active = boundary is not None and b_gamma < boundary.cutoff_gamma
    if nearest >= cutoff and not b_active:
        return result(f, np.zeros(k), 1.0, -1)

    if boundary is None:
        b_direction, b_normal, b_cutoff = f, f, 1.0  # read only when b_gamma < b_cutoff
    else:
        b_direction, b_cutoff = boundary.center - x, boundary.cutoff_gamma
    own = np.ones(k, dtype=bool)
    sets = (f, plain(x - refs), normals, own, gam, vels, cutoff)
    sets += (plain(b_direction), plain(b_normal), b_gamma, b_cutoff)
    velocity, weights, w0, wb, finite = modulate_sets(*sets, *_kernel_params(params))
    if not finite:
        raise InvalidInputError("an obstacle returned a non-finite normal")
    if goal_clear_m > 0.0:
        d = goal - x
        t = min(max(2.0 - 2.0 * math.sqrt(float(d @ d)) / goal_clear_m, 0.0), 1.0)
        beta = t * t * (3.0 - 2.0 * t)
        if beta > 0.0:
            velocity = (1.0 - beta) * velocity + beta * f
    return result(velocity, weights, w0, -1, wb)
