"""The run record: what one run found, as one typed object, written and read back.

`RunRecord.to_dict()` is result.json (its keys are documented in docs/results.md and stay stable
for users' scripts); `RunRecord.from_dict()` reads it back typed, refusing (RecordError, one line) a
record of a version it does not understand (`record_version`); `RunRecord.metrics()` is what a tracker
logs. Every reader of a run's outcome (the printed summary, the tracker, the sweep summary, the export)
goes through this module.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from enum import StrEnum
from pathlib import Path
from typing import Any

from nnltl.compose.composition import ModeAttempt, Report, Strategy
from nnltl.compose.event_validation import EventValidationReport
from nnltl.compose.tube import EventStrategy
from nnltl.compose.validation import ValidationReport
from nnltl.compose.verdict import Attempt, TimeStrategy
from nnltl.errors import ConfigError

# The version of result.json this nnltl writes, and those it reads back. 2: typed counterexamples, one `caps_hit`
# list for every search (no `depth_cap_hit`), `record_version` itself. 3: `compositions`, what each composition
# tried found (composition=auto tries several; `composition` is the deciding one's kind).
RECORD_VERSION = 3
READABLE_VERSIONS = (2, 3)
REPORT_TYPES: tuple[type[ValidationReport] | type[EventValidationReport], ...] = (
    ValidationReport,
    EventValidationReport,
)  # result.json's `validation`, by its keys
STRATEGY_KINDS: dict[str, type[EventStrategy]] = {
    EventStrategy.kind: EventStrategy
}  # a strategy written as a dict names its kind


class RecordError(ConfigError):
    """A result.json that cannot be read back: malformed, or of a record version this nnltl does not understand."""


class Verdict(StrEnum):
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

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DFAInfo:
        return cls(**{f.name: data[f.name] for f in fields(cls) if f.name in data})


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
    attempts: list[Attempt | ModeAttempt] = field(default_factory=list)  # over DFA edges, or per DFA state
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
    composition: str | None = None  # the kind of the deciding composition, with or without a strategy
    compositions: list[dict[str, Any]] = field(default_factory=list)  # each composition tried: kind, verdict, ...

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
        if self.dfa is None:  # not decided
            out: dict[str, Any] = {"verdict": self.verdict.value, "error": self.error, "name": self.name}
            if self.traceback:
                out["traceback"] = self.traceback
            if self.reason:  # an interrupted run keeps what it had done
                out.update(
                    reason=self.reason,
                    attempts=[a.to_dict() for a in self.attempts],
                    warnings=self.warnings,
                    timings={k: round(v, 6) for k, v in self.timings.items()},
                )
            out["record_version"] = RECORD_VERSION
            return out
        strategy = self.strategy.to_dict() if self.strategy is not None else []
        out = {
            "verdict": self.verdict.value,
            "formula": self.formula,
            "edge_rule": self.edge_rule,
            "composition": self.composition,
            "compositions": self.compositions,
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
        out.update(name=self.name, seed=self.seed, plots=self.plots, record_version=RECORD_VERSION)
        return out

    @classmethod
    def from_dict(cls, data: Any, source: str | Path = "result.json") -> RunRecord:
        """The record of a result.json's contents (`source` names it in errors); a RecordError (one line) for a
        record of another version or one that is malformed."""
        if not isinstance(data, dict):
            raise RecordError(f"{source} cannot be read: it is not a JSON object")
        version = data.get("record_version", 1)
        if version not in READABLE_VERSIONS:
            raise RecordError(
                f"{source} cannot be read: it has record version {version!r}, this nnltl reads version(s) "
                f"{', '.join(map(str, READABLE_VERSIONS))}: run the verification again with this nnltl"
            )
        try:
            return cls._parse(data)
        except KeyError as exc:
            raise RecordError(f"{source} cannot be read: it has no key {exc.args[0]!r}") from None
        except (TypeError, ValueError, AttributeError, IndexError) as exc:
            detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise RecordError(f"{source} cannot be read: {detail}") from None

    @classmethod
    def read(cls, path: str | Path) -> RunRecord:
        """The record of the result.json at `path` (a RecordError, one line, when it cannot be read back)."""
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise RecordError(f"{path} cannot be read: {exc.strerror if isinstance(exc, OSError) else exc}") from None
        return cls.from_dict(data, path)

    @classmethod
    def _parse(cls, data: dict[str, Any]) -> RunRecord:
        out = cls(
            Verdict(data["verdict"]),
            name=data.get("name"),
            error=data.get("error"),
            traceback=data.get("traceback"),
            reason=data.get("reason"),
            attempts=[attempt_from_dict(a) for a in data.get("attempts", [])],
            warnings=list(data.get("warnings", [])),
            timings={k: float(v) for k, v in data.get("timings", {}).items()},
        )
        if data.get("dfa") is None:
            return out
        out.formula, out.edge_rule, out.composition = data["formula"], data["edge_rule"], data["composition"]
        out.seed, out.root, out.dfa = data["seed"], data["dfa_path"][0], DFAInfo.from_dict(data["dfa"])
        out.strategy = strategy_from_dict(data["strategy"])
        out.validation = report_from_dict(data["validation"]) if data["validation"] is not None else None
        out.search, out.versions, out.controllers = (
            dict(data["search"]),
            dict(data["versions"]),
            dict(data["controllers"]),
        )
        out.plots = list(data["plots"])
        out.compositions = [dict(c) for c in data["compositions"]] if "compositions" in data else _one(out)
        return out

    def _named(self, entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """Strategy steps or attempts with the meaning of each DFA state they name beside it: `from_name` and
        `to_name` next to `from` and `to`, `state_name` next to `state`."""
        names = self.dfa.state_names if self.dfa is not None else {}  # an undecided run names no states
        return [
            {**e, **{f"{k}_name": names[e[k]] for k in ("from", "to", "state") if e.get(k) in names}} for e in entries
        ]

    def metrics(self) -> dict[str, float]:
        """What a tracker logs: the verdict (1 verified, 0 otherwise), seconds per stage, search and DFA sizes."""
        out = {"verdict": 1.0 if self.verdict is Verdict.VERIFIED else 0.0}
        out.update({f"seconds_{k}": round(float(v), 6) for k, v in self.timings.items()})  # as in result.json
        if self.dfa is not None:  # decided
            calls = [int(c.get("reach_calls", 0)) for c in self.compositions]  # every composition tried
            out["reach_calls"] = float(sum(calls) if calls else self.search.get("reach_calls", 0))
            out.update(
                dfa_states=float(len(self.dfa.states)),
                dfa_edges=float(len(self.dfa.edges)),
                dfa_pruned_edges=float(len(self.dfa.pruned_edges)),
            )
        return out


def _one(record: RunRecord) -> list[dict[str, Any]]:
    """The `compositions` of a version 2 record (one composition per run): its kind, verdict and reach calls."""
    verdict = "verified" if record.strategy is not None else "not_verified"
    calls = int(record.search.get("reach_calls", 0))
    return [{"kind": record.composition, "verdict": verdict, "reach_calls": calls, "deciding": True}]


def attempt_from_dict(data: dict[str, Any]) -> Attempt | ModeAttempt:
    """An attempt of result.json: over a DFA edge (it has `from`), else in a DFA state."""
    return Attempt.from_dict(data) if "from" in data else ModeAttempt.from_dict(data)


def strategy_from_dict(data: Any) -> Strategy | None:
    """result.json's `strategy`: None for `[]` (not verified), a sequence of edges for a list, else the strategy type
    of the kind it names."""
    if isinstance(data, list):
        return TimeStrategy.from_dict(data) if data else None
    kind = data["kind"]
    if kind not in STRATEGY_KINDS:
        raise ValueError(f"strategy of unknown kind {kind!r}")
    return STRATEGY_KINDS[kind].from_dict(data)


def report_from_dict(data: dict[str, Any]) -> Report:
    """result.json's `validation`: the report type whose fields are its keys."""
    for report in REPORT_TYPES:
        if set(data) == {f.name for f in fields(report)}:
            return report.from_dict(data)
    raise ValueError(f"validation with unknown keys {sorted(data)}")
