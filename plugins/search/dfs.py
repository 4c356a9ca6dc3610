"""Reach_DFS (Alg. 2 of the paper): depth-first search over D' with a seeded random choice of the next state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nnltl.compose.search import SearchStrategy
from nnltl.compose.verdict import Attempt, SearchNotes, SearchOutcome, SkippedEdge
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA, TreeNode, UnfoldedTree
from nnltl.sets import ConvexSet
from nnltl_plugins.search.settings import DFSSettings


@dataclass
class _Frame:
    node: TreeNode
    initial_set: ConvexSet
    t0: int
    remaining: list[TreeNode]


class ReachDFS(SearchStrategy):
    """Keeps the first controller that verifies an edge and never dwells before leaving a state."""

    name = "dfs"

    Settings = DFSSettings

    def search(self, root: str, initial_set: ConvexSet, pruned: PrunedDFA, verifier: EdgeVerifier) -> SearchOutcome:
        rng = np.random.default_rng(self.config.seed)
        tree = UnfoldedTree(pruned, root, self.config.max_depth)
        notes = SearchNotes(details={"max_depth": self.config.max_depth})
        if pruned.is_accepting(root):
            return SearchOutcome(True, [], notes)
        frames = [_Frame(tree.root, initial_set, 0, tree.children(tree.root))]
        strategy: list[Attempt] = []
        while frames:
            frame = frames[-1]
            if not frame.remaining:  # lines 13-16: backtrack
                frames.pop()
                if strategy:
                    strategy.pop()
                continue
            nxt = frame.remaining.pop(int(rng.integers(len(frame.remaining))))  # line 5
            src, dst = frame.node.state, nxt.state
            if not verifier.candidates(src, dst):
                notes.skipped_edges.append(SkippedEdge(src, dst, "no controller configured"))
                continue
            attempt = verifier.verify_edge(src, dst, frame.initial_set, frame.t0)  # lines 6-7
            if attempt is None:
                continue  # line 12: drop q_next
            strategy.append(attempt)  # line 8
            if pruned.is_accepting(dst):  # lines 10-11
                return SearchOutcome(True, strategy, notes)
            children = tree.children(nxt)
            if not children and nxt.depth >= self.config.max_depth:
                notes.hit("max_depth")
            frames.append(_Frame(nxt, attempt.final_set, frame.t0 + attempt.horizon, children))
        return SearchOutcome(False, [], notes)
