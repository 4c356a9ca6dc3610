"""What a verification run produces: per-edge attempts, the strategy, and the verdict."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from nnltl.sets import ConvexSet


class Outcome(str, Enum):
    VERIFIED = "verified"
    ENTERS_FORBIDDEN = "enters_forbidden"
    GOAL_NOT_REACHED = "goal_not_reached"
    SOLVER_FAILED = "solver_failed"


@dataclass
class Attempt:
    """One reachability check of DFA edge src -> dst from `initial_set` with one controller.

    `sets` holds R_1 .. R_step (R_H = sets[-1] when verified); `step` is the step of the decision.
    """

    src: str
    dst: str
    controller: str
    outcome: Outcome
    step: int
    detail: str
    seconds: float
    reach_seconds: float
    initial_set: ConvexSet
    t0: int
    sets: list[ConvexSet] = field(default_factory=list)
    counterexample: dict[str, Any] | None = None
    refinement: dict[str, Any] | None = None  # a retry with a tighter backend: {"level": k, "settings": the changed ones}

    @property
    def verified(self) -> bool:
        return self.outcome is Outcome.VERIFIED

    @property
    def horizon(self) -> int:
        return self.step

    @property
    def final_set(self) -> ConvexSet:
        return self.sets[-1]

    def to_dict(self) -> dict[str, Any]:
        out = {
            "from": self.src,
            "to": self.dst,
            "controller": self.controller,
            "outcome": self.outcome.value,
            "step": self.step,
            "detail": self.detail,
            "seconds": round(self.seconds, 6),
            "reach_seconds": round(self.reach_seconds, 6),
            "t0": self.t0,
        }
        if self.refinement is not None:
            out["refinement"] = self.refinement
        if self.counterexample is not None:
            out["counterexample"] = self.counterexample
        return out


@dataclass
class SearchOutcome:
    """What a search strategy returns: the verified edges in order (empty if none) and its notes."""

    verified: bool
    strategy: list[Attempt]
    notes: dict[str, Any] = field(default_factory=dict)
