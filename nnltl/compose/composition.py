"""The composition stage (config group `composition`): how controllers are switched.

`time` (TimeTriggered): the existing time-triggered strategy, one controller per DFA edge for a
fixed horizon, found by the `search` stage. `event` (an EventComposition, e.g.
nnltl_plugins.composition.event.EventTriggered): a mode map DFA state -> controller, verified by
the tube of nnltl.compose.tube and deployed by nnltl.compose.supervisor.Supervisor.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

from nnltl.problem.automaton import PrunedDFA
from nnltl.problem.problem import Problem
from nnltl.reach.backend import ReachBackend
from nnltl.compose.tube import EventStrategy
from nnltl.compose.verdict import Outcome
from nnltl.stage import Stage


class Composition(Stage, ABC):
    """A composition stage; `kind` tells the orchestrator which pipeline to run."""

    kind: str = "abstract"

    def settings(self) -> dict[str, Any]:
        return {}


class TimeTriggered(Composition):
    """Marks the time-triggered composition: the `search` stage over DFA edges (nnltl.compose.search)."""

    kind = "time"


@dataclass
class ModeAttempt:
    """One (DFA state, controller) tried by an event search, judged by the tube it leads to.

    `outcome` and `detail` are those of the search below this choice: verified, or the failure that
    ended its last alternative (the detail names the step, the failing piece's DFA state and symbol)."""

    state: str
    controller: str
    from_step: int  # the step at which pieces first needed a controller in `state`
    outcome: Outcome
    step: int
    detail: str
    seconds: float
    undecided: bool = False

    @property
    def verified(self) -> bool:
        return self.outcome is Outcome.VERIFIED

    def to_dict(self) -> dict[str, Any]:
        return {"state": self.state, "controller": self.controller, "from_step": self.from_step,
                "outcome": self.outcome.value, "step": self.step, "detail": self.detail,
                "seconds": round(self.seconds, 6), **({"undecided": True} if self.undecided else {})}


@dataclass
class EventSearchOutcome:
    """What an event search returns: the verified strategy (or None), every attempt, and its notes."""

    verified: bool
    strategy: EventStrategy | None
    attempts: list[ModeAttempt]
    notes: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"verified": self.verified, "strategy": self.strategy.to_dict() if self.strategy else None,
                "attempts": [a.to_dict() for a in self.attempts], "search": dict(self.notes),
                "seconds": round(self.seconds, 6)}


class EventComposition(Composition):
    """Searches mode maps DFA state -> controller whose tube verifies (nnltl.compose.tube)."""

    kind = "event"

    @abstractmethod
    def search(self, problem: Problem, pruned: PrunedDFA, backend: ReachBackend) -> EventSearchOutcome:
        """Find a verified mode map for `problem` (the tube starts from X0 at pruned.dfa.initial)."""

