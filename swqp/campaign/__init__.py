"""Randomized scenario families and campaigns over them.

* :mod:`~swqp.campaign.generators` -- ``generate(family, seed) -> Scenario``, the
  families and their ranges;
* :mod:`~swqp.campaign.validity` -- the rejection rules (start / goal in collision,
  goal out of reach);
* :mod:`~swqp.campaign.episodes` -- one episode (family, seed, method): planned, run;
* :mod:`~swqp.campaign.runner` -- ``run_campaign``: seeds x families x methods on
  a backend (:mod:`~swqp.campaign.backends`: this process, a process pool or Ray),
  resumable, with a progress line (:mod:`~swqp.campaign.progress`);
* :mod:`~swqp.campaign.store` -- crash-safe JSON-lines rows and the CSV export;
* :mod:`~swqp.campaign.stats` -- Wilson intervals and the summary table;
* :mod:`~swqp.campaign.compare` -- the six shipped scenarios x modes table.
"""

from swqp.campaign.compare import PAPER_ORDER, compare_scenarios
from swqp.campaign.episodes import METHODS, Episode, parse_method, plan_episodes, run_episode
from swqp.campaign.generators import (
    FAMILIES,
    PAPER_FAMILIES,
    ClutterRanges,
    GeneratedInstance,
    GenerationError,
    Perturbation,
    generate,
    generate_instance,
)
from swqp.campaign.runner import CampaignResult, load_rows, run_campaign
from swqp.campaign.stats import (
    GroupSummary,
    format_rejections,
    format_table,
    rejection_counts,
    summarize,
    wilson_interval,
)
from swqp.campaign.store import EpisodeStore, export_csv
from swqp.campaign.validity import MAX_REACH_M, REJECTION_REASONS, rejection_reason
from swqp.errors import CampaignError

__all__ = [
    "CampaignError",
    "CampaignResult",
    "ClutterRanges",
    "compare_scenarios",
    "Episode",
    "EpisodeStore",
    "export_csv",
    "FAMILIES",
    "format_rejections",
    "format_table",
    "generate",
    "generate_instance",
    "GeneratedInstance",
    "GenerationError",
    "GroupSummary",
    "load_rows",
    "MAX_REACH_M",
    "METHODS",
    "PAPER_FAMILIES",
    "PAPER_ORDER",
    "parse_method",
    "Perturbation",
    "plan_episodes",
    "REJECTION_REASONS",
    "rejection_counts",
    "rejection_reason",
    "run_campaign",
    "run_episode",
    "summarize",
    "wilson_interval",
]
