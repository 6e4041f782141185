"""Pick from a bookshelf read from a MoveIt planning scene.

Usage::

    python examples/shelf.py --viewer none             # every object in turn, star world
    python examples/shelf.py --object object_3 --mode raw
    python examples/shelf.py --guide                   # with the global guide (swqp[guide])
    python examples/shelf.py --viewer video --out out/ # an MP4 per pick

The scene (``scenarios/shelf_scene.yaml``, a ``moveit_msgs/PlanningScene``) is read
with :func:`swqp.load_moveit_scene`. For each object the goal is its pre-grasp pose
(:func:`swqp.campaign.workcell_families.pre_grasp`: the tool 8 cm off the object,
pointing at it, from the robot's side under a board, else from above), given to the
controller as a pose goal; goal-aware inflation makes room for it next to the boards.
The Panda starts at its ready pose and is simulated in MuJoCo. An object is skipped,
with the reason, when its pick breaks a rule of the campaign's work-cell families
(:func:`swqp.campaign.workcell_families.rejection_reason`): its pre-grasp out of reach,
closer than 5 cm to the furniture (no room for the hand), or taken by no arm pose with
every link 2 cm clear of the furniture. The last line counts the picks.

Exit status 0 when the runs completed, whatever their outcome; 1 on an swqp error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import swqp
from swqp.campaign.workcell_families import (
    GOAL_CLEARANCE_M,
    GOAL_POSE_CLEARANCE_M,
    pre_grasp,
    rejection_reason,
)
from swqp.metrics import format_summary

SCENE = Path(__file__).resolve().parents[1] / "scenarios" / "shelf_scene.yaml"
#: why a pick is skipped, by the work-cell families' rejection reasons
SKIPPED = {
    "goal_unreachable": "its pre-grasp is out of the arm's reach",
    "goal_collision": f"its pre-grasp is closer than {GOAL_CLEARANCE_M * 100:.0f} cm to the "
    "furniture: no room for the hand",
    "goal_pose_in_collision": "no arm pose takes its pre-grasp with every link "
    f"{GOAL_POSE_CLEARANCE_M * 100:.0f} cm clear",
    "start_collision": "the ready pose is too close to the furniture",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", type=Path, default=SCENE, help="a MoveIt scene file")
    parser.add_argument("--object", default=None, help="the object to pick (default: each)")
    parser.add_argument("--mode", choices=("raw", "starworld"), default="starworld")
    parser.add_argument("--viewer", choices=("none", "passive", "video"), default="none")
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder of the videos")
    parser.add_argument("--timeout", type=float, default=30.0, help="trial length, s")
    parser.add_argument("--guide", action="store_true", help="plan with the global guide (OMPL)")
    args = parser.parse_args(argv)
    try:
        obstacles = swqp.load_moveit_scene(args.scene)
        objects = [o for o in obstacles if o.name.startswith("object")]
        parts = [o for o in obstacles if not o.name.startswith("object")]
        chosen = [o for o in objects if args.object in (None, o.name)]
        if not chosen:
            names = ", ".join(o.name for o in objects)
            raise swqp.ScenarioError(f"no object {args.object!r} in {args.scene}; objects: {names}")
        robot = swqp.Panda()
        picked, tried = 0, 0
        for target in chosen:
            goal, rotation = pre_grasp(target, tuple(parts), 0.08)
            scenario = swqp.Scenario(
                name=f"shelf-{target.name}",
                description=f"pre-grasp of {target.name}",
                start_q=robot.q_nominal,
                goal=goal,
                obstacles=tuple(obstacles),
                timeout_s=args.timeout,
                goal_rotation=rotation,
            )
            reason = rejection_reason(scenario, robot)
            if reason is not None:
                print(f"{target.name}: skipped, {SKIPPED.get(reason, reason)}\n")
                continue
            video = None
            if args.viewer == "video":
                video = args.out / f"{scenario.name}_{args.mode}.mp4"
            config = scenario.controller_config(**({"guide": "ompl"} if args.guide else {}))
            result = swqp.simulate(scenario, mode=args.mode, viewer=args.viewer, config=config,
                                   robot=robot, video_path=video)  # fmt: skip
            tried += 1
            picked += result.success
            print(f"{target.name}:")
            print(format_summary(result))
            if video is not None:
                print(f"{'video':<16}{video}")
            print()
        print(f"picked {picked} of {tried} objects ({len(chosen) - tried} skipped)")
    except swqp.SwqpError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
