"""The search-strategy interface. Concrete strategies live in nnltl_plugins.search."""

from __future__ import annotations

from abc import ABC, abstractmethod

from nnltl.problem.automaton import PrunedDFA
from nnltl.sets import ConvexSet
from nnltl.compose.verdict import SearchOutcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.stage import Stage


class SearchStrategy(Stage, ABC):
    """Searches the unfolded DFA for a sequence of verified edges from `root` to an accepting state.

    `root` is the DFA state after reading L(x_0); `initial_set` is X0. The verifier records every
    attempt; the strategy returns the verified edges it keeps, in order.
    """

    name = "abstract"

    @abstractmethod
    def search(self, root: str, initial_set: ConvexSet, pruned: PrunedDFA, verifier: EdgeVerifier) -> SearchOutcome:
        """Run the search."""

    def settings(self) -> dict:
        return {}
