"""A trial's success tolerances are the scenario's, apart from the controller's goal
tolerance: the position within ``success_tol_m`` and, for a pose goal, the rotation
within ``success_tol_rad``; the simulation stops and the campaign report counts by
that one rule."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import swqp
from swqp.campaign import workcell_families
from swqp.campaign.generators import generate
from swqp.campaign.stats import format_orientations, summarize
from swqp.scenario import Scenario, load_scenario

START = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]


def _write(tmp_path, extra: str):
    path = tmp_path / "tol.toml"
    path.write_text(f"start_q = {START}\ngoal = [0.45, 0.1, 0.4]\n{extra}", encoding="utf-8")
    return path


def test_the_tolerances_are_read_from_a_file_with_their_defaults(tmp_path):
    plain = load_scenario(_write(tmp_path, ""))
    assert plain.success_tol_m == 0.02 and plain.success_tol_rad == 0.1
    sc = load_scenario(_write(tmp_path, "success_tol_m = 0.01\nsuccess_tol_rad = 0.05\n"))
    assert sc.success_tol_m == 0.01 and sc.success_tol_rad == 0.05


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ("success_tol_rad = -0.1", "success_tol_rad must be > 0"),
        ("success_tol_rad = 0", "success_tol_rad must be > 0"),
        ("success_tol_rad = 4.0", "success_tol_rad must be at most 3.14159"),
        ('success_tol_rad = "tight"', "success_tol_rad must be a finite number"),
        ("success_tol_m = 0", "success_tol_m must be > 0"),
    ],
)
def test_a_bad_tolerance_in_a_file_names_its_key(tmp_path, line, match):
    with pytest.raises(swqp.ScenarioError, match=match):
        load_scenario(_write(tmp_path, line + "\n"))


def test_the_controllers_goal_tolerance_is_its_configs_not_the_scenarios():
    sc = load_scenario("wall").with_(success_tol_m=0.005, margin_m=0.08)
    config = sc.controller_config()
    assert config.goal_tolerance_m == swqp.ControllerConfig().goal_tolerance_m
    assert config.margin_m == 0.08  # the scenario's safety margin still goes to it
    assert sc.controller_config(goal_tolerance_m=0.01).goal_tolerance_m == 0.01


def test_success_needs_the_orientation_only_for_a_pose_goal():
    sc = load_scenario("test").with_(success_tol_m=0.01, success_tol_rad=0.1)
    assert sc.reached(0.009, None) and sc.reached(0.009, 3.0)  # position goal
    assert not sc.reached(0.011, None)
    posed = sc.with_(goal_rotation=np.eye(3))
    assert posed.reached(0.009, 0.09)
    assert not posed.reached(0.009, 0.11) and not posed.reached(0.011, 0.0)
    with pytest.raises(swqp.InvalidInputError, match="orientation error"):
        posed.reached(0.0, None)


def _free_pose_goal(panda, turn_rad: float) -> Scenario:
    """No obstacles: the tool 15 cm away, its rotation turned by ``turn_rad`` about z."""
    base = load_scenario("test")
    panda.forward(np.asarray(base.start_q))
    rotation = Rotation.from_rotvec([0.0, 0.0, turn_rad]).as_matrix() @ panda.ee_rotation()
    goal = panda.ee_position() + np.array([0.0, 0.12, -0.08])
    return Scenario("posed", "free pose goal", base.start_q, goal, timeout_s=8.0,
                    success_tol_m=0.01, goal_rotation=rotation)  # fmt: skip


def test_a_pose_trial_stops_and_succeeds_only_with_both_tolerances_met():
    panda = swqp.Panda()
    sc = _free_pose_goal(panda, 0.6)
    result = swqp.simulate(sc, mode="starworld", record=False)
    assert result.success and result.stop_reason == "goal_reached"
    assert result.final_error < 0.01 and result.final_orientation_error < 0.1
    assert (result.success_tol_m, result.success_tol_rad) == (0.01, 0.1)
    # the controller's tolerance (2 cm) does not stop the arm short of the trial's 1 cm
    assert swqp.ControllerConfig().goal_tolerance_m > sc.success_tol_m
    strict = swqp.simulate(sc.with_(success_tol_rad=1e-6, timeout_s=4.0), record=False)
    assert strict.final_error < 0.01  # the position is reached ...
    assert not strict.success and strict.stop_reason == "timeout"  # ... the angle is not 1e-6
    assert strict.time_to_goal is None


def test_the_work_cell_families_have_the_issues_target_tolerances():
    for family in workcell_families.WORKCELL_FAMILIES:
        sc = generate(family, 0)
        assert (sc.success_tol_m, sc.success_tol_rad) == (0.01, 0.1)
        assert sc.goal_rotation is not None


def _row(success: bool, error: float, turn: float, recorded: bool = True) -> dict:
    row = {"family": "shelf", "method": "starworld+qp", "status": "ok", "success": success,
           "final_error": error, "final_orientation_error": turn}  # fmt: skip
    if recorded:
        row.update(success_tol_m=0.01, success_tol_rad=0.1)
    return row


def test_the_report_counts_a_pose_goals_success_as_the_table_does():
    rows = [
        _row(True, 0.004, 0.05),
        _row(False, 0.003, 0.3),  # the position alone
        _row(False, 0.2, 0.05),
        # written before rows recorded their tolerances: success was the position's
        _row(True, 0.015, 0.08, recorded=False),
        _row(True, 0.015, 0.25, recorded=False),
    ]
    (group,) = summarize(rows)
    assert group.successes == 2
    text = format_orientations(rows)
    assert "position and orientation reached 2/5, position alone 2" in text
    assert "median 0.165" in text  # over the four that reached the position
