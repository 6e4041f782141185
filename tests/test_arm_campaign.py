"""Random tasks for any arm, and closed loops checked on the real collision meshes."""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp.campaign.arms import (
    ArmTaskRanges,
    arm_scenario,
    format_arm_table,
    run_arm_campaign,
    summarize_arm_trials,
)
from swqp.campaign.stats import JOINT_LIMIT_TOL_RAD
from swqp.mesh_clearance import MeshClearance, obstacle_shape
from swqp.metrics import capsule_clearance
from swqp.robots.library import example_arm

try:
    import coal as fcl
except ImportError:  # pragma: no cover
    import hppfcl as fcl  # type: ignore[no-redef]


@pytest.fixture(scope="module")
def ur5() -> swqp.UrdfRobot:
    return example_arm("ur5")


def test_tasks_are_seeded_and_valid(ur5):
    for seed in range(4):
        a, b = arm_scenario(ur5, seed), arm_scenario(ur5, seed)
        np.testing.assert_array_equal(a.start_q, b.start_q)
        np.testing.assert_array_equal(a.goal, b.goal)
        assert a.num_obstacles >= 2
        assert {type(o).__name__ for o, _ in a.obstacles} <= {"Sphere", "Box"}
        ur5.forward(a.start_q)
        p0, p1 = ur5.capsule_segments()
        inflated = a.inflated_obstacles_at(0.0)
        assert capsule_clearance(p0, p1, ur5.capsule_radii, inflated) > 0.0
        assert min(float(o.signed_distance(a.goal[None])[0]) for o in inflated) > 0.0
        assert a.goal[2] >= ArmTaskRanges().min_goal_height_m
    assert not np.array_equal(arm_scenario(ur5, 0).goal, arm_scenario(ur5, 1).goal)


def test_mesh_clearance_is_coal_on_the_meshes_and_a_lower_bound_when_far(ur5):
    meter = MeshClearance(ur5)
    q = ur5.q_nominal
    ur5.forward(q)
    p0, p1 = ur5.capsule_segments()
    forearm = next(i for i, c in enumerate(ur5.capsules) if c.body == "forearm_link")
    middle = 0.5 * (p0[forearm] + p1[forearm])
    for offset, exact in ((0.09, True), (0.6, False)):
        sphere = swqp.Sphere(middle + np.array([0.0, 0.0, offset]), 0.03)
        measured = meter(q, [sphere])
        # coal on every link mesh, no bounding balls
        shape, pose = obstacle_shape(sphere)
        truth = min(
            fcl.distance(
                obj.geometry,
                meter._transform(k),
                shape,
                pose,
                fcl.DistanceRequest(),
                fcl.DistanceResult(),
            )  # fmt: skip
            for k, obj in enumerate(ur5.geometry_model.geometryObjects)
        )
        if exact:
            assert measured.obstacle == pytest.approx(truth, abs=1e-9)
        else:
            assert measured.obstacle <= truth
    touching = swqp.Sphere(middle, 0.03)  # inside the forearm's mesh hull
    assert meter(q, [touching]).obstacle <= 0.0
    assert meter(q, []).self > 0.0 and meter.self_pairs


@pytest.mark.parametrize("arm", ["ur5", "kinova"])
def test_closed_loop_keeps_the_meshes_apart_and_the_joints_inside(arm):
    """Short runs of two tasks in both modes: no mesh collision (coal), no
    self-collision, joint limits held."""
    ranges = ArmTaskRanges(timeout_s=3.0)
    trials = run_arm_campaign(arm, [0, 1], ranges=ranges)
    assert len(trials) == 4
    for trial in trials:
        assert not trial.mesh_collision and trial.mesh_clearance > 0.0, trial
        assert not trial.self_collision and trial.mesh_self_distance > 0.0, trial
        assert trial.joint_limit_violation <= JOINT_LIMIT_TOL_RAD, trial
        assert trial.capsule_clearance >= swqp.ControllerConfig().link_clearance_m - 1e-3
    table = format_arm_table(summarize_arm_trials(trials))
    assert table.count(f"| {arm} |") == 2


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["ur5", "kinova", "xarm7"])
def test_closed_loop_long(arm):
    """Ten tasks at full length in both modes (SWQP_SLOW=1)."""
    trials = run_arm_campaign(arm, range(10), workers=2)
    for trial in trials:
        assert not trial.mesh_collision and not trial.self_collision, trial
        assert trial.joint_limit_violation <= JOINT_LIMIT_TOL_RAD, trial
