"""Random scenes and invariant checks shared by the star-world tests and benchmark."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linprog

import swqp
from swqp.starworld import Proxy, StarWorld

MARGIN = 0.1


def _rotation(rng: np.random.Generator, dim: int) -> np.ndarray:
    if dim == 2:
        a = rng.uniform(0, 2 * math.pi)
        return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def available_kinds(dim: int) -> list[str]:
    """Shape kinds importable from swqp for dimension ``dim``."""
    kinds = ["sphere"]
    if getattr(swqp, "Ellipsoid", None) is not None:
        kinds.append("ellipsoid")
    if getattr(swqp, "Box", None) is not None:
        kinds.append("box")
    if dim == 3 and getattr(swqp, "Cylinder", None) is not None:
        kinds.append("cylinder")
    kinds += ["capsule", "polytope"]
    return kinds


def random_obstacle(rng: np.random.Generator, dim: int, kind: str, spread: float) -> swqp.Obstacle:
    """One uninflated obstacle with centre in [-spread, spread]^n and size 0.05..0.35 m."""
    c = rng.uniform(-spread, spread, size=dim)
    if kind == "sphere":
        return swqp.Sphere(c, rng.uniform(0.05, 0.3))
    if kind == "ellipsoid":
        return swqp.Ellipsoid(c, rng.uniform(0.05, 0.35, size=dim), rotation=_rotation(rng, dim))
    if kind == "box":
        return swqp.Box(c, rng.uniform(0.03, 0.3, size=dim), rotation=_rotation(rng, dim))
    if kind == "capsule":
        return swqp.Capsule(
            c, rng.uniform(0.03, 0.2), rng.uniform(0.0, 0.2), rotation=_rotation(rng, dim)
        )
    if kind == "polytope":
        return swqp.Polytope(c + rng.normal(size=(3 * dim + 2, dim)) * rng.uniform(0.05, 0.2))
    return swqp.Cylinder(
        c, rng.uniform(0.05, 0.25), rng.uniform(0.05, 0.3), rotation=_rotation(rng, dim)
    )


def random_scene(
    seed: int,
    dim: int,
    count: int,
    kinds: list[str] | None = None,
    spread: float | None = None,
    robot_points: int = 3,
) -> tuple[list[swqp.Obstacle], np.ndarray, np.ndarray]:
    """Obstacles, robot points (k, n) and goal (n,), the points outside every obstacle grown
    by :data:`MARGIN`."""
    rng = np.random.default_rng(seed)
    kinds = kinds or available_kinds(dim)
    spread = spread if spread is not None else 0.35 * count ** (1.0 / dim) + 0.2
    obstacles = [
        random_obstacle(rng, dim, kinds[int(rng.integers(len(kinds)))], spread)
        for _ in range(count)
    ]
    points = []
    box = spread + 0.6
    while len(points) < robot_points + 1:
        cand = rng.uniform(-box, box, size=(64, dim))
        free = (
            np.all([o.signed_distance(cand) > MARGIN + 1e-3 for o in obstacles], axis=0)
            if obstacles
            else np.ones(64, bool)
        )
        points.extend(cand[free][: robot_points + 1 - len(points)])
    pts = np.array(points)
    return obstacles, pts[:-1], pts[-1]


def _boundary_samples(
    obstacle: swqp.Obstacle, grow: float, count: int, rng: np.random.Generator
) -> np.ndarray:
    """Points of the obstacle grown by ``grow`` (a ball's radius, exactly): points of its
    boundary (pushed in by 1e-9 of their distance to the centre) and of its interior."""
    dim = obstacle.dim
    u = rng.normal(size=(count, dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    raw = obstacle.center + obstacle.radial(u)[:, None] * u
    boundary = raw + grow * obstacle.normal(raw)
    return np.vstack(
        [
            obstacle.center + (1.0 - 1e-9) * (boundary - obstacle.center),
            obstacle.center + rng.uniform(0, 1, size=(count, 1)) * (boundary - obstacle.center),
        ]
    )


def grown_ray_hits(
    obstacle: swqp.Obstacle, grow: float, x: np.ndarray, dirs: np.ndarray
) -> np.ndarray:
    """(m,) whether the rays from x along ``dirs`` meet the obstacle grown by ``grow``:
    the ray's segment as far as the obstacle reaches comes within ``grow`` of it."""
    u = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    length = float(np.linalg.norm(x - obstacle.center)) + obstacle.bounding_radius + grow + 1.0
    start = np.broadcast_to(x, u.shape)
    return obstacle.segment_distance(start, start + length * u).distance <= grow


def _polytope_overlap_depth(
    a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]
) -> float:
    """Largest t with a ball... the depth max t s.t. A y + t <= b for both polytopes."""
    A = np.vstack([a[0], b[0]])
    rhs = np.concatenate([a[1], b[1]])
    dim = A.shape[1]
    c = np.zeros(dim + 1)
    c[-1] = -1.0
    res = linprog(
        c,
        A_ub=np.hstack([A, np.ones((A.shape[0], 1))]),
        b_ub=rhs,
        bounds=[(None, None)] * dim + [(None, 1.0)],
        method="highs",
    )
    return float(res.x[-1]) if res.status == 0 else -np.inf


def _pieces(p: Proxy) -> list[tuple[np.ndarray, np.ndarray]]:
    pieces = p.pieces
    assert pieces is not None
    dim = p.dim  # the faces of a 2-D world have no z component
    return [(pieces[0][i][:, :dim], pieces[1][i]) for i in range(pieces[0].shape[0])]


def check_invariants(
    world: StarWorld,
    obstacles: list[swqp.Obstacle],
    robot: np.ndarray,
    goal: np.ndarray,
    seed: int = 0,
    margin: float = MARGIN,
) -> dict[str, bool]:
    """Assert every star-world invariant that applies; return which were checked."""
    rng = np.random.default_rng(seed + 7)
    dim = goal.shape[0]
    excluded = np.vstack([robot, goal])
    checked = {"disjoint": False}
    proxies = world.proxies

    # every obstacle is a member of exactly one proxy
    members = sorted(m for p in proxies for m in p.members)
    assert members == list(range(len(obstacles))), world.status

    for p in proxies:
        # members are contained (their reduced shapes, when gap-aware merging shrank them)
        for m, shrink in zip(p.members, p.shrink, strict=True):
            pts = _boundary_samples(obstacles[m], margin - shrink, 24, rng)
            assert np.all(p.contains(pts)), f"member {m} not inside {p}"
        # reference point in CH(K), kernel points inside the proxy
        K = p.kernel_points
        assert K.shape == (dim + 1, dim)
        bary = np.linalg.solve(
            np.vstack([K.T, np.ones(dim + 1)]), np.append(p.reference_point, 1.0)
        )
        assert np.all(bary > 0.0), bary
        assert np.all(p.contains(K)), p
        assert p.contains(p.reference_point)[0]
        # excluded points outside (all of them are outside every obstacle here)
        assert not np.any(p.contains(excluded)), f"{p} contains an excluded point"
        assert np.all(p.distance(excluded) > 0.0)
        # the kernel is admissible, by the exact ray test: no x̄ in CH(O_i ∪ K)
        w = rng.dirichlet(np.ones(dim + 1), size=16)
        hull_pts = np.vstack([K, w @ K, p.reference_point[None, :]])
        for m, shrink in zip(p.members, p.shrink, strict=True):
            for x in excluded:
                assert not np.any(grown_ray_hits(obstacles[m], margin - shrink, x, x - hull_pts)), (
                    f"kernel of {p} not admissible"
                )
        # star-shaped w.r.t. the reference point: containment along rays is monotone
        _, radius = p.bounding_ball()
        u = rng.normal(size=(48, dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        s = np.linspace(0.0, 1.2 * radius, 60)
        ray_pts = p.reference_point + s[None, :, None] * u[:, None, :]
        inside = p.contains(ray_pts.reshape(-1, dim)).reshape(48, 60)
        assert np.all(np.diff(inside.astype(int), axis=1) <= 0), f"{p} is not star-shaped"
        # Γ agrees with containment, and the normal points outward
        probe = ray_pts[:, 1:].reshape(-1, dim)
        g = p.gamma(probe)
        contained = p.contains(probe)
        assert np.all((g <= 1.0 + 1e-9) | ~contained) and np.all((g >= 1.0 - 1e-9) | contained)
        outside = probe[~contained]
        rel = outside - p.reference_point
        assert np.all(np.einsum("ij,ij->i", p.normal(outside), rel) > 0.0)
        # the proxy's bounding ball contains it
        assert not np.any(p.contains(p.reference_point + 1.01 * radius * u))

    if "overlap" in world.status:
        return checked
    checked["disjoint"] = True
    for a in range(len(proxies)):
        for b in range(a + 1, len(proxies)):
            pa, pb = proxies[a], proxies[b]
            if pa.is_exact and pb.is_exact:
                oa, ob = pa.obstacle, pb.obstacle
                assert oa is not None and ob is not None
                pts = np.vstack(
                    [
                        _boundary_samples(oa, pa.margin, 200, rng),
                        _boundary_samples(ob, pb.margin, 200, rng),
                    ]
                )
                assert not np.any(pa.contains(pts) & pb.contains(pts)), (pa, pb)
                continue
            if not pa.is_exact and not pb.is_exact:
                for x in _pieces(pa):
                    for y in _pieces(pb):
                        assert _polytope_overlap_depth(x, y) <= 1e-7, (pa, pb, world.status)
                continue
            exact, poly = (pa, pb) if pa.is_exact else (pb, pa)
            assert exact.obstacle is not None
            pts = _boundary_samples(exact.obstacle, exact.margin, 400, rng)
            assert not np.any(poly.contains(pts)), (exact, poly)
    return checked


def same_world(a: StarWorld, b: StarWorld) -> bool:
    """True when two worlds are identical (members, kernels, polytopes, status)."""
    if a.status != b.status or len(a.proxies) != len(b.proxies):
        return False
    for p, q in zip(a.proxies, b.proxies, strict=True):
        if p.members != q.members or not np.array_equal(p.kernel_points, q.kernel_points):
            return False
        if (p.pieces is None) != (q.pieces is None):
            return False
        if p.pieces is not None and q.pieces is not None:
            if not all(np.array_equal(x, y) for x, y in zip(p.pieces, q.pieces, strict=True)):
                return False
    return True


def test_random_scene_points_are_free() -> None:
    for dim in (2, 3):
        obstacles, robot, goal = random_scene(3, dim, 6)
        pts = np.vstack([robot, goal])
        assert len(obstacles) == 6 and pts.shape == (4, dim)
        assert all(np.all(o.signed_distance(pts) > MARGIN) for o in obstacles)
