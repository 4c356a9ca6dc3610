"""The run record: what one run found, as one typed object.

`RunRecord.to_dict()` is result.json (its keys are documented in docs/results.md and stay stable
for users' scripts); `RunRecord.metrics()` is what a tracker logs. Every reader of a run's outcome
(the printed summary, the tracker, the sweep summary) goes through this module.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from nnltl.compose.composition import Report, Strategy


class Verdict(str, Enum):
    VERIFIED = "verified"
    NOT_VERIFIED = "not_verified"
    ERROR = "error"


@dataclass
class DFAInfo:
    """The automaton as result.json shows it (feasible edges with their symbols, pruned edges, sinks)."""

    states: list[str]
    initial: str
    search_root: str
    accepting: list[str]
    rejecting_sinks: list[str]
    edges: list[list[Any]]
    pruned_edges: list[list[str]]
    feasible_alphabet: list[list[str]]
    state_names: dict[str, str] = field(default_factory=dict)  # state -> what it means (PrunedDFA.describe_state)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class RunRecord:
    """One run's outcome. A run that ended in an error before a verdict has only `error` (and `traceback`)."""

    verdict: Verdict
    name: str | None = None
    seed: int | None = None
    formula: str | None = None
    edge_rule: str | None = None
    strategy: Strategy | None = None
    root: str | None = None
    attempts: list[Any] = field(default_factory=list)  # Attempt (time) or ModeAttempt (event): each has to_dict()
    validation: Report | None = None
    dfa: DFAInfo | None = None
    search: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    controllers: dict[str, dict[str, str | None]] = field(default_factory=dict)  # name -> file, sha256, weights_sha256
    plots: list[str] = field(default_factory=list)
    error: str | None = None
    traceback: str | None = None
    reason: str | None = None  # why a run ended without a verdict: "interrupted" (Ctrl-C, SIGTERM)
    composition: str | None = None  # the kind of the composition searched, with or without a strategy

    @classmethod
    def failed(cls, name: str | None, error: str, traceback: str | None = None) -> RunRecord:
        """The record of a run stopped by bad input or an internal error."""
        return cls(Verdict.ERROR, name=name, error=error, traceback=traceback)

    @property
    def decided(self) -> bool:
        """True when the run got as far as a verdict of the search (the record has a DFA and attempts)."""
        return self.dfa is not None

    def to_dict(self) -> dict[str, Any]:
        """result.json."""
        if not self.decided:
            out: dict[str, Any] = {"verdict": self.verdict.value, "error": self.error, "name": self.name}
            if self.traceback:
                out["traceback"] = self.traceback
            if self.reason:  # an interrupted run keeps what it had done
                out.update(reason=self.reason, attempts=[a.to_dict() for a in self.attempts], warnings=self.warnings,
                           timings={k: round(v, 6) for k, v in self.timings.items()})
            return out
        strategy = self.strategy.to_dict() if self.strategy is not None else []
        out = {
            "verdict": self.verdict.value,
            "formula": self.formula,
            "edge_rule": self.edge_rule,
            "composition": self.composition,
            "strategy": self._named(strategy) if isinstance(strategy, list) else strategy,
            "total_horizon": self.strategy.total_horizon if self.strategy is not None else 0,
            "dfa_path": [self.root] + (self.strategy.path if self.strategy is not None else []),
            "attempts": self._named([a.to_dict() for a in self.attempts]),
            "validation": self.validation.to_dict() if self.validation else None,
            "dfa": self.dfa.to_dict(),
            "search": self.search,
            "warnings": self.warnings,
            "timings": {k: round(v, 6) for k, v in self.timings.items()},
            "versions": self.versions,
            "controllers": self.controllers,
        }
        if self.error:
            out["error"] = self.error
        out.update(name=self.name, seed=self.seed, plots=self.plots)
        return out

    def _named(self, entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """Strategy steps or attempts with the meaning of each DFA state they name beside it: `from_name` and
        `to_name` next to `from` and `to`, `state_name` next to `state`."""
        names = self.dfa.state_names
        return [{**e, **{f"{k}_name": names[e[k]] for k in ("from", "to", "state") if e.get(k) in names}} for e in entries]

    def metrics(self) -> dict[str, float]:
        """What a tracker logs: the verdict (1 verified, 0 otherwise), seconds per stage, search and DFA sizes."""
        out = {"verdict": 1.0 if self.verdict is Verdict.VERIFIED else 0.0}
        out.update({f"seconds_{k}": round(float(v), 6) for k, v in self.timings.items()})  # as in result.json
        if self.decided:
            out["reach_calls"] = float(self.search.get("reach_calls", 0))
            out.update(dfa_states=float(len(self.dfa.states)), dfa_edges=float(len(self.dfa.edges)),
                       dfa_pruned_edges=float(len(self.dfa.pruned_edges)))
        return out
