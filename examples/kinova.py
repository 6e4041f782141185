"""The kinova of example-robot-data reaching among random spheres and boxes.

Usage::

    python examples/kinova.py --viewer none             # one task, both modes, mesh-checked
    python examples/kinova.py --viewer video --figure   # MP4s with the capsules, and their figure
    python examples/kinova.py --seeds 20 --workers 2    # the closed-loop table of seeds 0-19

See :mod:`swqp.campaign.arm_example` for every option and the exit status.
"""

import sys

from swqp.campaign.arm_example import main

if __name__ == "__main__":
    sys.exit(main("kinova", sys.argv[1:]))
