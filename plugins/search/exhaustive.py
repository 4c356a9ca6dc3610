"""Exhaustive-horizon search: every controller on every edge, and dwelling in a state before leaving it.

Removes both sources of incompleteness the paper's remark names: Reach_DFS keeps the first
controller that verifies an edge, and never lets the system stay in q for a while (under any
controller whose closed loop stays inside X_{q->q}) before leaving. Bounded by caps; result.json
lists the caps that were hit when the answer is not_verified.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import replace

from nnltl.compose.search import SearchStrategy
from nnltl.compose.verdict import Attempt, SearchNotes, SearchOutcome
from nnltl.compose.verify import EdgeVerifier
from nnltl.problem.automaton import PrunedDFA
from nnltl.sets import ConvexSet
from nnltl_plugins.search.settings import ExhaustiveSettings


class Exhaustive(SearchStrategy):
    """Best-first over (DFA state, initial set) nodes: depth-first for objective=first, by total horizon for shortest."""

    name = "exhaustive"

    Settings = ExhaustiveSettings

    def search(self, root: str, initial_set: ConvexSet, pruned: PrunedDFA, verifier: EdgeVerifier) -> SearchOutcome:
        caps_hit: set[str] = set()
        notes = SearchNotes(details={"objective": self.config.objective, "nodes_expanded": 0})
        order = itertools.count()
        heap: list[tuple] = []

        def push(state: str, x0: ConvexSet, t0: int, strategy: list[Attempt], depth: int, mode: str) -> None:
            """mode: 'leave' (try the edges out of state), 'dwell' (expand the stays in state), 'arrived' (no more dwelling)."""
            key = t0 if self.config.objective == "shortest" else -next(order)  # LIFO: depth-first for "first"
            heapq.heappush(heap, (key, next(order), state, x0, t0, strategy, depth, mode))

        push(root, initial_set, 0, [], 0, "leave")
        while heap:
            _, _, q, x0, t0, strategy, depth, mode = heapq.heappop(heap)
            if pruned.is_accepting(q):
                return self._done(True, strategy, notes, caps_hit)
            if depth >= self.config.max_depth:
                caps_hit.add("max_depth")
                continue
            notes.details["nodes_expanded"] += 1
            if mode == "dwell":
                if not self._expand_dwell(q, x0, t0, strategy, depth, verifier, push, caps_hit):
                    return self._done(False, [], notes, caps_hit)
                continue
            if mode == "leave" and pruned.has_self_loop(q) and self.config.max_dwell > 0:
                push(q, x0, t0, strategy, depth, "dwell")  # expanded after the edges out of q (LIFO)
            children = []
            for q2 in pruned.target_states(q):
                for name in verifier.candidates(q, q2):
                    if verifier.reach_calls >= self.config.max_reach_calls:
                        caps_hit.add("max_reach_calls")
                        return self._done(False, [], notes, caps_hit)
                    attempt = verifier.attempt(q, q2, name, x0, t0)
                    if not attempt.verified:
                        continue
                    if t0 + attempt.horizon > self.config.max_total_horizon:
                        caps_hit.add("max_total_horizon")
                        continue
                    if pruned.is_accepting(q2) and self.config.objective == "first":
                        return self._done(True, [*strategy, attempt], notes, caps_hit)
                    children.append(
                        (q2, attempt.final_set, t0 + attempt.horizon, [*strategy, attempt], depth + 1, "leave")
                    )
            for child in reversed(children):  # LIFO: the first-listed controller and target are explored first
                push(*child)
        return self._done(False, [], notes, caps_hit)

    def _expand_dwell(self, q, x0, t0, strategy, depth, verifier: EdgeVerifier, push, caps_hit: set[str]) -> bool:
        """Push a node per stay of 1..max_dwell steps in q under each controller; False when out of reach calls."""
        steps = min(self.config.max_dwell, self.config.max_total_horizon - t0 - 1)
        children = []
        for name in verifier.controllers:
            if steps <= 0:
                break
            if verifier.reach_calls >= self.config.max_reach_calls:
                caps_hit.add("max_reach_calls")
                return False
            stay = verifier.dwell(q, name, x0, t0, steps)
            if len(stay.sets) == self.config.max_dwell:
                caps_hit.add("max_dwell")  # the closed loop stayed in q up to the cap: longer dwells untried
            for d, R in stay.sets.items():  # every kept stay (all of them unless the dwell outgrew verify.keep_sets)
                if d % self.config.dwell_stride == 0:
                    part = replace(stay, step=d, sets=stay.sets.prefix(d), detail=f"dwell in {q} for {d} steps")
                    children.append((q, R, t0 + d, [*strategy, part], depth, "arrived"))
        for child in reversed(children):  # LIFO: shorter stays under first-listed controllers first
            push(*child)
        return True

    @staticmethod
    def _done(verified: bool, strategy: list[Attempt], notes: SearchNotes, caps_hit: set[str]) -> SearchOutcome:
        notes.caps_hit = sorted(caps_hit)
        return SearchOutcome(verified, strategy, notes)
