"""Breadth-first search over D': the strategy found has the fewest controller switches."""

from __future__ import annotations

from collections import deque

from nnltl.compose.search import SearchStrategy
from nnltl.compose.verdict import Attempt, SearchNotes, SearchOutcome, SkippedEdge
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA, UnfoldedTree
from nnltl.sets import ConvexSet
from nnltl_plugins.search.settings import BFSSettings


class BreadthFirst(SearchStrategy):
    """Expands D' level by level; like Reach_DFS it keeps the first controller that verifies an edge."""

    name = "bfs"

    Settings = BFSSettings

    def search(self, root: str, initial_set: ConvexSet, pruned: PrunedDFA, verifier: EdgeVerifier) -> SearchOutcome:
        tree = UnfoldedTree(pruned, root, self.config.max_depth)
        notes = SearchNotes(details={"max_depth": self.config.max_depth})
        if pruned.is_accepting(root):
            return SearchOutcome(True, [], notes)
        queue: deque[tuple] = deque([(tree.root, initial_set, 0, [])])
        while queue:
            node, x0, t0, strategy = queue.popleft()
            children = tree.children(node)
            if not children and node.depth >= self.config.max_depth:
                notes.hit("max_depth")
            for child in children:
                if not verifier.candidates(node.state, child.state):
                    notes.skipped_edges.append(SkippedEdge(node.state, child.state, "no controller configured"))
                    continue
                attempt = verifier.verify_edge(node.state, child.state, x0, t0)
                if attempt is None:
                    continue
                path: list[Attempt] = [*strategy, attempt]
                if pruned.is_accepting(child.state):
                    return SearchOutcome(True, path, notes)
                queue.append((child, attempt.final_set, t0 + attempt.horizon, path))
        return SearchOutcome(False, [], notes)
