"""The paper's Table I, ours: all six scenarios in raw and star-world mode.

Usage::

    python examples/compare.py                    # all six, both modes
    python examples/compare.py --modes raw        # one mode
    python examples/compare.py --scenarios wall corridor --json out/compare.json

The same as ``swqp compare`` (:func:`swqp.campaign.compare_scenarios`); its
columns are described in :func:`swqp.metrics.format_comparison_row`. The paper's
numbers (single PyBullet runs) are in docs/design.md §8.4. Exit status 0 when every run
completed, whatever the outcomes; 1 on an unknown scenario or a failed run.
"""

from __future__ import annotations

import sys

from swqp.cli import main

if __name__ == "__main__":
    sys.exit(main(["compare", *sys.argv[1:]]))
