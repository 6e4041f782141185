"""The xarm7 of example-robot-data reaching among random spheres and boxes.

Usage::

    python examples/xarm7.py --viewer none             # one task, both modes, mesh-checked
    python examples/xarm7.py --viewer video --figure   # MP4s with the capsules, and their figure
    python examples/xarm7.py --seeds 20 --workers 2    # the closed-loop table of seeds 0-19

See :mod:`swqp.campaign.arm_example` for every option and the exit status.
"""

import sys

from swqp.campaign.arm_example import main

if __name__ == "__main__":
    sys.exit(main("xarm7", sys.argv[1:]))
