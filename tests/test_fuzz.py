"""Random valid input of every kind: the controller answers each tick with a command the
arm accepts (finite, inside the velocity, acceleration and position limits, tick to
tick), and nothing but swqp's own errors ever leaves ``step``.

A few hundred states in the default suite; thousands with ``SWQP_SLOW=1``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import swqp

PANDA = swqp.Panda()
CONTROLLERS = {
    (mode, ik): swqp.Controller(PANDA, mode=mode, ik=ik)
    for mode in ("raw", "starworld")
    for ik in ("qp", "apf")
}
KINDS = ("sphere", "ellipsoid", "box", "cylinder", "capsule")


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def random_obstacle(rng: np.random.Generator, near: np.ndarray) -> swqp.Obstacle:
    kind = KINDS[int(rng.integers(len(KINDS)))]
    center = near + rng.uniform(-0.6, 0.6, 3)
    velocity = rng.normal(0.0, 0.3, 3) if rng.random() < 0.4 else None
    size = rng.uniform(0.02, 0.25, 3)
    rot = _rotation(rng)
    if kind == "sphere":
        return swqp.Sphere(center, size[0], velocity=velocity)
    if kind == "ellipsoid":
        return swqp.Ellipsoid(center, size, rotation=rot, velocity=velocity)
    if kind == "box":
        return swqp.Box(center, size, rotation=rot, velocity=velocity)
    if kind == "cylinder":
        return swqp.Cylinder(center, size[0], size[1], rotation=rot, velocity=velocity)
    return swqp.Capsule(center, size[0], size[1], rotation=rot, velocity=velocity)


def check_rollout(seed: int, mode: str, ik: str, ticks: int) -> set[str]:
    """One random state and a short kinematic rollout; the flags seen."""
    rng = np.random.default_rng(seed)
    robot = PANDA
    ctrl = CONTROLLERS[(mode, ik)]
    ctrl.reset()
    q = rng.uniform(robot.q_min, robot.q_max)
    if rng.random() < 0.3:  # at, or up to 1e-3 rad past, a limit
        j = int(rng.integers(7))
        q[j] = (robot.q_min[j] - rng.uniform(0, 1e-3)) if rng.random() < 0.5 else robot.q_max[j]
    robot.forward(np.clip(q, robot.q_min, robot.q_max))
    x = robot.ee_position()
    goal = x + rng.uniform(-0.8, 0.8, 3) * (5.0 if rng.random() < 0.1 else 1.0)
    obstacles = [random_obstacle(rng, x) for _ in range(int(rng.integers(0, 21)))]
    dt = float(np.exp(rng.uniform(np.log(1e-4), np.log(0.1))))
    measured = rng.normal(0.0, 0.5, 7) if rng.random() < 0.2 else None
    prev = np.zeros(7) if measured is None else measured
    low = np.minimum(q, robot.q_min)
    high = np.maximum(q, robot.q_max)
    seen: set[str] = set()
    for k in range(ticks):
        cmd = ctrl.step(q, goal, obstacles, dt, qdot_measured=measured if k == 0 else None)
        qdot = cmd.qdot
        seen.update(cmd.flags)
        assert "internal_error" not in cmd.flags, repr(ctrl.last_error)
        assert qdot.shape == (7,) and np.isfinite(qdot).all()
        assert np.all(np.abs(qdot - prev) <= robot.a_max * dt + 1e-9), "rate limit"
        speed_ok = np.abs(qdot) <= robot.v_max + 1e-9
        # a measured speed beyond the limit may only come down at a_max
        assert np.all(speed_ok | (np.abs(qdot) <= np.abs(prev))), "velocity limit"
        q = q + qdot * dt
        # never past a limit (or further past it than at the start), except a joint
        # whose measured speed toward it could not be stopped: it brakes at a_max
        beyond = (q < low - 1e-9) | (q > high + 1e-9)
        braking = np.abs(qdot) <= np.abs(prev) - robot.a_max * dt + 1e-9
        assert np.all(~beyond | braking), "position limit"
        if np.any(q < robot.q_min - 1e-3) or np.any(q > robot.q_max + 1e-3):
            break  # braked past what step accepts (a measured speed it could not stop)
        low, high = np.minimum(low, q), np.maximum(high, q)
        low, high = np.minimum(low, robot.q_min), np.maximum(high, robot.q_max)
        prev = qdot
        obstacles = [o.predicted(dt) if o.is_moving else o for o in obstacles]
    return seen


@pytest.mark.parametrize("mode", ["raw", "starworld"])
@pytest.mark.parametrize("ik", ["qp", "apf"])
@settings(max_examples=75, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_random_states_get_commands_the_arm_accepts(mode, ik, seed):
    check_rollout(seed, mode, ik, ticks=4)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["raw", "starworld"])
@pytest.mark.parametrize("ik", ["qp", "apf"])
@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_many_random_states_get_commands_the_arm_accepts(mode, ik, seed):
    check_rollout(seed, mode, ik, ticks=10)
