"""Approach ``optimal``: a continuous-time interval model solved by OR-Tools CP-SAT, with a proven gap.

Split by concern: :mod:`.jobs` (ticks, jobs, spatial pairs, cliques), :mod:`.decoder` (the list
schedule), :mod:`.warm_start` (priority rules, iterated greedy), :mod:`.model` (the CP-SAT model and
its hint), :mod:`.phase` (one search phase), :mod:`.certify` (rounded bound -> certified bound) and
:mod:`.search` (the phases, early stop, the plan's planner record). See docs/optimal.md.
"""

from .certify import certified_bounds, lower_bound, relaxation_bound, rounding_slack_s
from .decoder import list_schedule
from .jobs import TICKS_PER_S, ModelData, model_data, to_schedule
from .search import solve
from .warm_start import best_list_schedule

__all__ = [
    "TICKS_PER_S",
    "ModelData",
    "best_list_schedule",
    "certified_bounds",
    "list_schedule",
    "lower_bound",
    "model_data",
    "relaxation_bound",
    "rounding_slack_s",
    "solve",
    "to_schedule",
]
