"""docs/extending.md's example search strategy: from each DFA state, the first outgoing edge that verifies, never
backtracking; at most `max_depth` edges. Use it with `search._target_=first_edge_search.FirstEdgeSearch` once this
file's folder is on PYTHONPATH (or with a YAML of its own and its schema registered, as the reach backend example)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from nnltl.compose.search import SearchStrategy
from nnltl.compose.verdict import Attempt, SearchNotes, SearchOutcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.config.settings import StageSettings, setting
from nnltl.errors import ConfigError
from nnltl.problem.automaton import PrunedDFA
from nnltl.sets import ConvexSet


@dataclass(frozen=True)
class FirstEdgeSettings(StageSettings):
    group: ClassVar[str] = "search"
    max_depth: int = setting(10, help="the most DFA edges in a strategy")

    def check(self) -> None:
        if self.max_depth < 1:
            raise ConfigError(f"search.max_depth must be a positive integer, got {self.max_depth}")


class FirstEdgeSearch(SearchStrategy):
    name = "first_edge"
    Settings = FirstEdgeSettings

    def search(self, root: str, initial_set: ConvexSet, pruned: PrunedDFA, verifier: EdgeVerifier) -> SearchOutcome:
        notes = SearchNotes(details={"max_depth": self.config.max_depth})
        q, x, t0, strategy = root, initial_set, 0, list[Attempt]()
        while not pruned.is_accepting(q):
            if len(strategy) == self.config.max_depth:
                notes.hit("max_depth")
                return SearchOutcome(False, [], notes)
            targets = [d for d in pruned.target_states(q) if d != q and not pruned.is_rejecting_sink(d)]
            attempt = next((a for a in (verifier.verify_edge(q, d, x, t0) for d in targets) if a is not None), None)
            if attempt is None:
                return SearchOutcome(False, [], notes)
            strategy.append(attempt)
            q, x, t0 = attempt.dst, attempt.final_set, t0 + attempt.horizon
        return SearchOutcome(True, strategy, notes)
