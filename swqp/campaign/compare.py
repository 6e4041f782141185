"""The paper's Table I, ours: shipped scenarios x controller modes, one run each.

:func:`compare_scenarios` runs every pair and streams one line per run
(:func:`swqp.metrics.format_comparison_row`) as it finishes; ``swqp compare`` and
``examples/compare.py`` are thin wrappers. The paper's numbers (single PyBullet
runs) are in docs/design.md §8.4.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TextIO

from swqp.metrics import COMPARISON_HEADER, SimResult, format_comparison_row
from swqp.scenario import load_scenario

#: the paper's scenarios, in its order
PAPER_ORDER = ("test", "overlap", "simple", "moderate", "corridor", "wall")


def compare_scenarios(
    scenarios: Sequence[str] = PAPER_ORDER,
    modes: Sequence[str] = ("raw", "starworld"),
    ik: str = "qp",
    timeout_s: float | None = None,
    stream: TextIO | None = None,
) -> list[SimResult]:
    """Simulate every scenario in every mode, printing the table as it goes.

    Args:
        scenarios: names or paths accepted by :func:`swqp.load_scenario`.
        modes: controller modes (``"raw"``, ``"starworld"``).
        ik: execution layer, ``"qp"`` or ``"apf"``.
        timeout_s: trial length override, s; ``None`` keeps each scenario's.
        stream: where the table goes; default stdout.

    Returns:
        the results, scenario-major.

    Raises:
        ScenarioError: an unknown scenario (before anything runs).
        SwqpError: a simulation failed.
    """
    from swqp.simulation import simulate  # noqa: PLC0415  (MuJoCo only when running)

    out = stream if stream is not None else sys.stdout
    loaded = [load_scenario(name) for name in scenarios]  # fail early on a bad name
    print(COMPARISON_HEADER, file=out)
    print("-" * len(COMPARISON_HEADER), file=out, flush=True)
    results = []
    for scenario in loaded:
        if timeout_s is not None:
            scenario = scenario.with_(timeout_s=timeout_s)
        for mode in modes:
            result = simulate(scenario, mode=mode, viewer="none", ik=ik, record=False)
            print(format_comparison_row(result), file=out, flush=True)
            results.append(result)
    return results
