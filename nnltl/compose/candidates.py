"""Which controllers a composition tries for a goal: the goal regions' own controllers first, then every other one.

A region's own controller is `spec.controller_of[region]`, else lN -> xiN (any other name r -> xi_r). A goal of
which some region has no configured controller of its own (a thin gate, a waypoint), or which needs no region at all
(a safety task's "anywhere but the obstacles"), is tried with every configured controller, its regions' own first.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from nnltl.problem.problem import Problem


def default_controller_name(region: str) -> str:
    """The controller of region lN is xiN; of any other region name r, xi_r."""
    m = re.fullmatch(r"l(\d+)", region)
    return f"xi{m.group(1)}" if m else f"xi_{region}"


def controller_map(problem: Problem) -> dict[str, str]:
    """Region -> the name of its own controller (configured or not)."""
    return {r: problem.controller_of.get(r, default_controller_name(r)) for r in problem.labeller.names}


def candidate_controllers(problem: Problem, regions: Iterable[str], every: bool = False) -> list[str]:
    """The configured controllers of `regions` in config order; then, with `every`, when some region has no
    configured controller of its own or when there is no region, every other configured controller in config order."""
    controller_of = controller_map(problem)
    regions = set(regions)
    own = {controller_of[r] for r in regions}
    first = [n for n in problem.controllers if n in own]
    if not every and regions and own <= set(problem.controllers):
        return first
    return first + [n for n in problem.controllers if n not in own]
