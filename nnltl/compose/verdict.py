"""What a verification run produces: per-edge attempts, the strategy, and the verdict."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from nnltl.sets import ConvexSet
from nnltl.reach.trace import SetTrace


class Outcome(str, Enum):
    VERIFIED = "verified"
    ENTERS_FORBIDDEN = "enters_forbidden"
    GOAL_NOT_REACHED = "goal_not_reached"
    SOLVER_FAILED = "solver_failed"


@dataclass
class Attempt:
    """One reachability check of DFA edge src -> dst from `initial_set` with one controller.

    `sets` traces R_1 .. R_step (R_H = sets.last when verified; long traces keep every stride-th
    step, nnltl.reach.trace); `step` is the step of the decision. `invariant` is the proof that stopped a
    hopeless attempt early ({step, lo, hi}: nnltl.reach.fixed_point), when one did.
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
    sets: SetTrace = field(default_factory=SetTrace)
    counterexample: dict[str, Any] | None = None
    refinement: dict[str, Any] | None = None  # a retry with a tighter backend: {"level": k, "settings": the changed ones}
    invariant: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.sets, SetTrace):
            self.sets = SetTrace(self.sets)  # a plain sequence of sets R_1 .. R_n, every one kept

    @property
    def verified(self) -> bool:
        return self.outcome is Outcome.VERIFIED

    @property
    def horizon(self) -> int:
        return self.step

    @property
    def final_set(self) -> ConvexSet:
        return self.sets.last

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
        if self.invariant is not None:
            out["invariant"] = self.invariant
        if self.counterexample is not None:
            out["counterexample"] = self.counterexample
        return out


@dataclass
class SearchOutcome:
    """What a search strategy returns: the verified edges in order (empty if none) and its notes."""

    verified: bool
    strategy: list[Attempt]
    notes: dict[str, Any] = field(default_factory=dict)


@dataclass
class TimeStrategy:
    """Time-triggered: controller k runs H_k steps, switched at fixed times (one verified edge per step)."""

    steps: list[Attempt]

    def to_dict(self) -> list[dict[str, Any]]:
        return [{"controller": a.controller, "horizon": a.horizon, "from": a.src, "to": a.dst, "t0": a.t0,
                 **({"refinement": a.refinement} if a.refinement else {})} for a in self.steps]

    @property
    def total_horizon(self) -> int:
        return sum(a.horizon for a in self.steps)

    @property
    def path(self) -> list[str]:
        return [a.dst for a in self.steps]
