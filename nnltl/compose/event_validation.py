"""Monte-Carlo validation of an event-triggered strategy through the deployed supervisor's own logic.

Samples of X0 (a quarter on its boundary) run under nnltl.compose.supervisor.Supervisor.simulate. Clean when
every run ends in a good prefix within the horizon cap, never leaves the workspace, and every state
x_t lies in the union of the tube's pieces for its DFA state at step t (membership is exact).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from nnltl.compose.supervisor import Status, Supervisor
from nnltl.compose.tube import EventStrategy
from nnltl.problem.automaton import DFA
from nnltl.problem.problem import Problem
from nnltl.sets import ConvexSet


@dataclass
class EventValidationReport:
    samples: int
    done: int
    rejected: int
    left_workspace: int
    horizon_cap: int
    no_mode: int
    outside_tube: int  # states outside every tube piece of their DFA state at their step

    @property
    def clean(self) -> bool:
        return self.done == self.samples and self.outside_tube == 0

    def to_dict(self) -> dict[str, int]:
        return dict(self.__dict__)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EventValidationReport:
        return cls(**{k: int(v) for k, v in data.items()})

    def summary(self) -> str:
        """Its line of the printed summary."""
        return (
            f"validation (supervisor): {self.samples} samples, {self.done} reach a good prefix, {self.rejected} rejected, "
            f"{self.left_workspace} outside the workspace, {self.horizon_cap} at the cap, {self.outside_tube} outside the tube"
        )


def validate_event(
    supervisor: Supervisor, initial_set: ConvexSet, strategy: EventStrategy, samples: int, rng: np.random.Generator
) -> EventValidationReport:
    """Simulate `samples` initial states under `supervisor` and check them against `strategy`'s tube."""
    if strategy.tube is None:
        raise ValueError("a strategy read back from result.json has no tube to validate against")
    tube = strategy.tube
    if samples == 0:  # validation.samples=0: nothing simulated, nothing to report
        return EventValidationReport(0, 0, 0, 0, 0, 0, 0)
    run = supervisor.simulate(initial_set.sample(samples, rng))
    outside = 0
    for t in range(len(run.dfa_states)):
        at_t = run.dfa_states[t]
        for q in {s for s in at_t if s is not None}:
            pts = run.states[t, at_t == q]
            inside = np.zeros(len(pts), dtype=bool)
            for R in tube.sets_at(t, q):
                todo = ~inside
                inside[todo] = R.contains_points(pts[todo])
            outside += int(np.count_nonzero(~inside))
    counts = Counter(run.status)
    return EventValidationReport(
        samples,
        counts[Status.DONE],
        counts[Status.REJECTED],
        counts[Status.LEFT_WORKSPACE],
        counts[Status.HORIZON_CAP],
        counts[Status.NO_MODE],
        outside,
    )


def validate_strategy(
    problem: Problem, dfa: DFA, strategy: EventStrategy, samples: int, rng: np.random.Generator
) -> EventValidationReport:
    """validate_event with the supervisor the run would deploy (the problem's controllers, system and labelling)."""
    supervisor = Supervisor(
        dfa, problem.labeller, problem.controllers, strategy.mode, problem.system, strategy.horizon_cap
    )
    return validate_event(supervisor, problem.initial_set, strategy, samples, rng)
