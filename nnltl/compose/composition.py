"""The composition stage (config group `composition`): how controllers are switched, as a plugin contract.

A composition is given the problem, its task automaton, the reach backend and the run's context, and
returns a CompositionOutcome: verified or not, its strategy, every attempt and its notes. It owns what
depends on it: the first symbol its automaton starts after (`first_symbol`), the Monte-Carlo check of
its strategy (`validate`), its result.json fields (the outcome's `edge_rule`, its `kind`) and its figures
(`figures`). The orchestrator knows no composition by name. The built-in ones live in
nnltl_plugins.composition (`time`: a controller per DFA edge for a fixed horizon, `event`: a controller
per DFA state).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from nnltl.compose.verdict import Outcome
from nnltl.config.settings import Configured
from nnltl.problem.automaton import TaskAutomaton, state_text
from nnltl.problem.problem import Problem
from nnltl.problem.regions import Symbol
from nnltl.reach.backend import ReachBackend
from nnltl.reach.fixed_point import FixedPointSettings, InvariantBox
from nnltl.stage import Stage

# The consumers of a run's randomness, each with its own stream spawned from the one seed.
RANDOM_STREAMS = ("counterexample", "validation", "plots", "refutation")


def random_stream(seed: int, consumer: str) -> np.random.Generator:
    """`consumer`'s generator: child RANDOM_STREAMS.index(consumer) of SeedSequence(seed) (independent of the others)."""
    return np.random.default_rng(
        np.random.SeedSequence(seed).spawn(len(RANDOM_STREAMS))[RANDOM_STREAMS.index(consumer)]
    )


@dataclass(frozen=True)
class RunContext:
    """The run-level settings a composition may use (config keys of the same names, checked before the run)."""

    seed: int
    horizon_cap: int
    progress_s: float
    keep_sets: int
    fixed_point: FixedPointSettings
    counterexample_samples: int  # initial states simulated per failed edge (0: off)
    counterexample_first: int  # initial states simulated per edge before its reach sets (0: off)
    shared_cache: bool = False  # the run's reach cache serves other compositions too (composition=auto): keep it

    def random(self, consumer: str) -> np.random.Generator:
        """The seeded generator of one consumer of RANDOM_STREAMS."""
        return random_stream(self.seed, consumer)


class Strategy(Protocol):
    """A verified strategy: `to_dict()` is result.json's `strategy` (read back by the type's `from_dict`), `path` the
    DFA states it visits after the root, `summary(names)` its line of the printed summary, `brief()` a few words."""

    @property
    def total_horizon(self) -> int: ...

    @property
    def path(self) -> list[str]: ...

    def to_dict(self) -> Any: ...

    def summary(self, names: dict[str, str]) -> str: ...

    def brief(self) -> str: ...


class Report(Protocol):
    """A Monte-Carlo validation report (nnltl.compose.validation, nnltl.compose.event_validation): clean or not, its
    counts (result.json's `validation`, read back by `from_dict`) and its line of the printed summary."""

    samples: int

    @property
    def clean(self) -> bool: ...

    def to_dict(self) -> dict[str, Any]: ...

    def summary(self) -> str: ...


@dataclass
class CompositionOutcome:
    """What a composition's run returns: the verified strategy (None if none), every attempt (each with
    to_dict()), its notes (result.json's `search`), the seconds its reach computations took and the edge rule
    it applied (result.json's `edge_rule`; None for a composition without one). A composition made of others
    (composition=auto) also gives the DFA state its deciding search started in (`root`, when not the run's) and
    what each one it tried found (`compositions`, result.json's)."""

    verified: bool
    strategy: Strategy | None
    attempts: list[Any]
    notes: dict[str, Any] = field(default_factory=dict)
    reach_seconds: float = 0.0
    edge_rule: str | None = None
    root: str | None = None
    compositions: list[dict[str, Any]] = field(default_factory=list)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM inside a composition's run, with the attempts done so far and their reach seconds."""

    def __init__(self, attempts: list[Any], reach_seconds: float):
        super().__init__("interrupted")
        self.attempts, self.reach_seconds = attempts, reach_seconds


class Composition(Stage, Configured, ABC):
    """A composition stage; `kind` is the name result.json records (`composition`). Its settings are its `Settings`
    dataclass (nnltl.config.settings), in `self.config`; `settings()` is exactly them."""

    kind: str = "abstract"

    def first_symbol(self, problem: Problem) -> Symbol | None:
        """The symbol the automaton reads first, X0's (a one-line SpecError when X0 straddles label cells), or None
        to start in the DFA's initial state itself."""
        return problem.labeller.symbol_of_set(problem.initial_set)

    @abstractmethod
    def run(
        self, problem: Problem, automaton: TaskAutomaton, backend: ReachBackend, context: RunContext
    ) -> CompositionOutcome:
        """Search for a verified strategy; a KeyboardInterrupt may carry what was done (Interrupted)."""

    @abstractmethod
    def validate(
        self, problem: Problem, automaton: TaskAutomaton, strategy: Any, samples: int, rng: np.random.Generator
    ) -> Report:
        """The Monte-Carlo check of a verified strategy: `samples` simulated initial states."""

    @abstractmethod
    def figures(
        self,
        problem: Problem,
        automaton: TaskAutomaton,
        outcome: CompositionOutcome,
        out_dir: Path,
        rng: np.random.Generator,
        style: Any,
        max_edges: int,
        trajectories: int,
    ) -> list[str]:
        """Draw this composition's figures (nnltl.figures.plots) into out_dir; their file names."""


@dataclass
class ModeAttempt:
    """One (DFA state, controller) tried by an event search, judged by the tube it leads to.

    `outcome` and `detail` are those of the search below this choice: verified, or its most informative failure
    (nnltl.compose.tube.TubeFailure.informativeness; the detail names the step, the failing piece's DFA state and
    symbol); `invariant` is the box that proved a tube's pieces can never finish, when that stopped it."""

    state: str
    controller: str
    from_step: int  # the step at which pieces first needed a controller in `state`
    outcome: Outcome
    step: int
    detail: str
    seconds: float
    undecided: bool = False
    invariant: InvariantBox | None = None

    @property
    def verified(self) -> bool:
        return self.outcome is Outcome.VERIFIED

    def to_dict(self) -> dict[str, Any]:
        return {
            "state": self.state,
            "controller": self.controller,
            "from_step": self.from_step,
            "outcome": self.outcome.value,
            "step": self.step,
            "detail": self.detail,
            "seconds": round(self.seconds, 6),
            **({"undecided": True} if self.undecided else {}),
            **({"invariant": self.invariant.to_dict()} if self.invariant is not None else {}),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModeAttempt:
        return cls(
            str(data["state"]),
            str(data["controller"]),
            int(data["from_step"]),
            Outcome(data["outcome"]),
            int(data["step"]),
            str(data["detail"]),
            float(data["seconds"]),
            bool(data.get("undecided", False)),
            InvariantBox.from_dict(data["invariant"]) if "invariant" in data else None,
        )

    def where(self, names: Mapping[str, str]) -> str:
        """Its DFA state: "in state 1 (start)"."""
        return f"in state {state_text(self.state, names)}"

    @property
    def start_step(self) -> int:
        return self.from_step

    @property
    def dwell(self) -> bool:
        return False

    counterexample = None  # an event search simulates no counterexample
    refinement = None  # nor retries an attempt with a tighter backend
