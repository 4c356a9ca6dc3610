"""The simulation oracle of the event-triggered runtime: is some mode map good on N sampled runs?

A task is simulation-feasible when some mode map DFA state -> controller, over every state a run
can be in while it is not done (reachable in the pruned DFA once x_0 is read, not a good prefix, not
a rejecting sink) and every configured controller, makes every one of the sampled runs
of nnltl.compose.supervisor.Supervisor (the class that validation and deployment use) end `done`: a good
prefix, no rejecting sink, inside the workspace, within the horizon cap. Every map is simulated on
the same initial states.
"""

from __future__ import annotations

import itertools
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nnltl.compose.supervisor import Status, Supervisor
from nnltl.compose.tube import good_prefix_states
from nnltl.problem.automaton import DFA, PrunedDFA
from nnltl.problem.problem import Problem


@dataclass
class MapOutcome:
    """One mode map's simulated runs: how many ended with each status."""

    mode: dict[str, str]
    status: dict[str, int]

    @property
    def all_done(self) -> bool:
        return set(self.status) == {Status.DONE.value}

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "status": self.status}


@dataclass
class OracleResult:
    samples: int
    states: list[str]  # the states a map covers
    maps: list[MapOutcome] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def feasible(self) -> bool:
        return any(m.all_done for m in self.maps)

    @property
    def good_maps(self) -> list[dict[str, str]]:
        return [m.mode for m in self.maps if m.all_done]

    def to_dict(self) -> dict[str, Any]:
        return {
            "feasible": self.feasible,
            "samples": self.samples,
            "states": self.states,
            "good_maps": self.good_maps,
            "maps": [m.to_dict() for m in self.maps],
            "seconds": round(self.seconds, 3),
        }


def mapped_states(pruned: PrunedDFA) -> list[str]:
    """States a run can be in after reading x_0 (reachable over feasible edges from the successors of the initial
    state) that are neither good prefixes nor rejecting sinks."""
    good = good_prefix_states(pruned)
    seen = {pruned.dfa.step(pruned.dfa.initial, sym) for sym in pruned.feasible}
    todo = list(seen)
    while todo:
        q = todo.pop()
        for dst in pruned.successors(q):
            if dst not in seen:
                seen.add(dst)
                todo.append(dst)
    return [q for q in pruned.dfa.states if q in seen and q not in good and not pruned.is_rejecting_sink(q)]


def simulation_oracle(problem: Problem, dfa: DFA, horizon_cap: int, x0: np.ndarray) -> OracleResult:
    """Every mode map over mapped_states x the problem's controllers, simulated from the rows of x0."""
    tick = time.perf_counter()
    states = mapped_states(PrunedDFA(dfa, problem.labeller.feasible))
    result = OracleResult(len(x0), states)
    for choice in itertools.product(problem.controllers, repeat=len(states)):
        mode = dict(zip(states, choice, strict=True))
        supervisor = Supervisor(dfa, problem.labeller, problem.controllers, mode, problem.system, horizon_cap)
        counts = Counter(s.value for s in supervisor.simulate(x0).status)
        result.maps.append(MapOutcome(mode, dict(sorted(counts.items()))))
    result.seconds = time.perf_counter() - tick
    return result
