"""What a verification run produces: per-edge attempts, the strategy, and the verdict."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from enum import StrEnum
from typing import Any

from nnltl.problem.automaton import edge_text
from nnltl.reach.fixed_point import InvariantBox
from nnltl.reach.trace import SetTrace
from nnltl.sets import ConvexSet


class Outcome(StrEnum):
    VERIFIED = "verified"
    ENTERS_FORBIDDEN = "enters_forbidden"
    GOAL_NOT_REACHED = "goal_not_reached"
    SOLVER_FAILED = "solver_failed"


def _present(obj: Any) -> dict[str, Any]:
    """A record dataclass as a dict of its fields that are set (None fields left out), in field order."""
    return {f.name: getattr(obj, f.name) for f in fields(obj) if getattr(obj, f.name) is not None}


def _known(cls: type, data: dict[str, Any]) -> dict[str, Any]:
    """The keys of `data` that are fields of `cls` (a record read back ignores keys it does not know)."""
    names = {f.name for f in fields(cls)}
    return {k: v for k, v in data.items() if k in names}


@dataclass
class Counterexample:
    """What simulating a failed edge found (nnltl.compose.counterexample.SubtaskSimulator.check): counts of the
    simulated trajectories that break the edge rule and how; for a real failure the first one (`x0`, `kind`, `step`,
    `state`, and for a forbidden move its `symbol` and `dfa_state`); without one, when the trajectories satisfy the
    edge (`goal_steps`) and whether one switching time suits them all (`switching_steps`, else the latest arrival
    and the earliest departure). `refinement`: why no tighter retry followed; `before_reach`: found before any reach set."""

    found: bool
    samples: int
    non_finite: int = 0
    enters_forbidden: int = 0
    left_workspace: int = 0
    goal_not_reached: int = 0
    cap: int | None = None
    rule: str | None = None
    explanation: str | None = None  # real_failure | no_common_switching_time | loose_sets
    kind: str | None = None  # the outcome the counterexample shows: enters_forbidden | goal_not_reached
    x0: list[float] | None = None
    step: int | None = None
    state: list[float] | None = None
    symbol: list[str] | None = None
    dfa_state: str | None = None
    outside_workspace: bool | None = None
    goal_steps: dict[str, int] | None = None  # {first, last}: the earliest and latest first arrival
    one_switching_time_possible: bool | None = None
    switching_steps: dict[str, int] | None = None  # {first, last}: the switching times every trajectory allows
    latest_arrival: dict[str, Any] | None = None  # {x0, arrives}
    earliest_departure: dict[str, Any] | None = None  # {x0, arrives, stays_until}
    refinement: str | None = None
    before_reach: bool | None = None

    def to_dict(self) -> dict[str, Any]:
        return _present(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Counterexample:
        return cls(**_known(cls, data))


@dataclass(frozen=True)
class Refinement:
    """A retry with a tighter backend: its level (1 for the first) and the backend settings it changed; a retry that
    continued the failed attempt from its own R_k (nnltl.reach.repartition) names that step k (`restart_step`) and
    how many pieces R_k was cut into (`pieces`, when the backend's sets say)."""

    level: int
    settings: dict[str, Any]
    restart_step: int | None = None
    pieces: int | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"level": self.level, "settings": dict(self.settings)}
        if self.restart_step is not None:
            out["restart_step"] = self.restart_step
        if self.pieces is not None:
            out["pieces"] = self.pieces
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Refinement:
        step, pieces = data.get("restart_step"), data.get("pieces")
        return cls(
            int(data["level"]),
            dict(data["settings"]),
            None if step is None else int(step),
            None if pieces is None else int(pieces),
        )

    def text(self) -> str:
        """In a summary: the settings changed, and where the attempt was re-partitioned."""
        where = (
            f", re-partitioned at R_{self.restart_step}"
            + (f" into {self.pieces} pieces" if self.pieces is not None else "")
            if self.restart_step is not None
            else ""
        )
        return f"{self.settings}{where}"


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
    initial_set: ConvexSet | None  # None in an attempt read back from result.json
    t0: int
    sets: SetTrace = field(default_factory=SetTrace)
    counterexample: Counterexample | None = None
    refinement: Refinement | None = None  # a retry with a tighter backend
    invariant: InvariantBox | None = None

    def __post_init__(self) -> None:
        self.sets = SetTrace.of(self.sets)  # built from Python, a plain sequence of sets R_1 .. R_n is kept whole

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
        out: dict[str, Any] = {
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
            out["refinement"] = self.refinement.to_dict()
        if self.invariant is not None:
            out["invariant"] = self.invariant.to_dict()
        if self.counterexample is not None:
            out["counterexample"] = self.counterexample.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Attempt:
        """An attempt of result.json (no sets: those are not recorded)."""
        return cls(
            str(data["from"]),
            str(data["to"]),
            str(data["controller"]),
            Outcome(data["outcome"]),
            int(data["step"]),
            str(data["detail"]),
            float(data["seconds"]),
            float(data["reach_seconds"]),
            None,
            int(data["t0"]),
            counterexample=Counterexample.from_dict(data["counterexample"]) if data.get("counterexample") else None,
            refinement=Refinement.from_dict(data["refinement"]) if data.get("refinement") else None,
            invariant=InvariantBox.from_dict(data["invariant"]) if data.get("invariant") else None,
        )

    def where(self, names: Mapping[str, str]) -> str:
        """Its DFA edge: "1 start -> 2 after l1"."""
        return edge_text(self.src, self.dst, names)

    @property
    def start_step(self) -> int:
        return self.t0

    @property
    def dwell(self) -> bool:
        """True for an attempt that stays in its DFA state (an exhaustive search's dwell)."""
        return self.src == self.dst


@dataclass(frozen=True)
class SkippedEdge:
    """A DFA edge a search did not attempt, and why."""

    src: str
    dst: str
    reason: str

    def to_dict(self) -> dict[str, str]:
        return {"from": self.src, "to": self.dst, "reason": self.reason}


@dataclass
class SearchNotes:
    """What a search says beside its strategy: the caps that stopped it (by their setting's name, e.g. max_depth,
    max_reach_calls), the edges it skipped, and counts of its own (`details`, e.g. nodes_expanded)."""

    caps_hit: list[str] = field(default_factory=list)
    skipped_edges: list[SkippedEdge] = field(default_factory=list)
    details: dict[str, Any] = field(default_factory=dict)

    def hit(self, cap: str) -> None:
        if cap not in self.caps_hit:
            self.caps_hit.append(cap)
            self.caps_hit.sort()

    def to_dict(self) -> dict[str, Any]:
        return {
            **self.details,
            "caps_hit": list(self.caps_hit),
            "skipped_edges": [e.to_dict() for e in self.skipped_edges],
        }


@dataclass
class SearchOutcome:
    """What a search strategy returns: the verified edges in order (empty if none) and its notes."""

    verified: bool
    strategy: list[Attempt]
    notes: SearchNotes = field(default_factory=SearchNotes)


@dataclass
class TimeStrategy:
    """Time-triggered: controller k runs H_k steps, switched at fixed times (one verified edge per step)."""

    steps: list[Attempt]

    def to_dict(self) -> list[dict[str, Any]]:
        return [
            {
                "controller": a.controller,
                "horizon": a.horizon,
                "from": a.src,
                "to": a.dst,
                "t0": a.t0,
                **({"refinement": a.refinement.to_dict()} if a.refinement else {}),
            }
            for a in self.steps
        ]

    @classmethod
    def from_dict(cls, data: list[dict[str, Any]]) -> TimeStrategy:
        """A strategy of result.json: its steps as verified attempts without sets."""
        return cls(
            [
                Attempt(
                    str(s["from"]),
                    str(s["to"]),
                    str(s["controller"]),
                    Outcome.VERIFIED,
                    int(s["horizon"]),
                    "",
                    0.0,
                    0.0,
                    None,
                    int(s["t0"]),
                    refinement=Refinement.from_dict(s["refinement"]) if s.get("refinement") else None,
                )
                for s in data
            ]
        )

    def summary(self, names: dict[str, str]) -> str:
        """Its line of the printed summary."""
        steps = ", ".join(
            f"{s.controller} x{s.horizon} ({s.where(names)})" + (f" with {s.refinement.text()}" if s.refinement else "")
            for s in self.steps
        )
        return f"strategy: {steps}; total horizon {self.total_horizon}"

    def brief(self) -> str:
        """In a few words: "xi1 x3, xi2 x2"."""
        return ", ".join(f"{s.controller} x{s.horizon}" for s in self.steps)

    @property
    def total_horizon(self) -> int:
        return sum(a.horizon for a in self.steps)

    @property
    def path(self) -> list[str]:
        return [a.dst for a in self.steps]
