"""The search-strategy interface. Concrete strategies live in nnltl_plugins.search."""

from __future__ import annotations

from abc import ABC, abstractmethod

from nnltl.compose.verdict import SearchOutcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.config.settings import Configured
from nnltl.problem.automaton import PrunedDFA
from nnltl.sets import ConvexSet
from nnltl.stage import Stage


class SearchStrategy(Stage, Configured, ABC):
    """Searches the unfolded DFA for a sequence of verified edges from `root` to an accepting state.

    `root` is the DFA state after reading L(x_0); `initial_set` is X0. The verifier records every
    attempt; the strategy returns the verified edges it keeps, in order. Its settings are its `Settings`
    dataclass (nnltl.config.settings), in `self.config`; `settings()` is exactly them.
    """

    name = "abstract"

    @abstractmethod
    def search(self, root: str, initial_set: ConvexSet, pruned: PrunedDFA, verifier: EdgeVerifier) -> SearchOutcome:
        """Run the search."""
