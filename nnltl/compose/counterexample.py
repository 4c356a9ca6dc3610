"""Tell conservatism from real failure: simulate true trajectories of a failed sub-task.

For a failed attempt on edge q -> q' with controller xi, initial states are drawn from X0 and
simulated through the verified prefix of edges that led to q (so they are true reachable
states), then under xi for up to the horizon cap. Each trajectory is judged by the same edge rule
as the reach sets (nnltl.compose.edge_rule.WindowTracker): the switching steps H at which it
satisfies the sub-task. Three answers:

- a real failure: some trajectory admits no H (it leaves {q, q'} or the workspace before it
  arrives, or never arrives within the cap); it is the counterexample;
- no common switching time: every trajectory admits some H, but no H suits them all, so not even
  the exact reachable sets can verify this edge under this rule;
- loose sets: a common H exists, so the failure is the backend's over-approximation; the verifier
  then retries the attempt with a tighter backend setting (ReachBackend.refined()).

Trajectories with non-finite states (a numerical blow-up) are counted, never reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from nnltl.compose.edge_rule import EdgeRule, Windows, WindowTracker, excluded
from nnltl.compose.validation import WordRunner, strategy_states
from nnltl.compose.verdict import Attempt, Counterexample
from nnltl.problem.automaton import DFA
from nnltl.problem.problem import Problem
from nnltl.problem.regions import Symbol
from nnltl.sets import ConvexSet

REAL_FAILURE = "real_failure"
NO_COMMON_SWITCHING_TIME = "no_common_switching_time"
LOOSE_SETS = "loose_sets"


def verified_prefix(attempt: Attempt, attempts: Sequence[Attempt], initial_set: ConvexSet) -> list[Attempt] | None:
    """The chain of verified attempts (or stays cut short, as the exhaustive search keeps them)
    whose last reach set is `attempt`'s initial set, from X0; None when there is none."""
    where = {id(R): (a, t) for a in attempts if a.verified for t, R in a.sets.items()}
    chain, current = [], attempt.initial_set
    while current is not initial_set:
        found = where.get(id(current))
        if found is None:
            return None
        previous, t = found
        chain.append(previous if t == len(previous.sets) else replace(previous, step=t, sets=previous.sets.prefix(t)))
        current = previous.initial_set
    return chain[::-1]


class SubtaskSimulator:
    """Simulates sampled true trajectories of failed sub-tasks and judges them by the edge rule."""

    def __init__(self, problem: Problem, dfa: DFA, samples: int, rng: np.random.Generator, rule: EdgeRule):
        self.problem, self.dfa, self.samples, self.rng, self.rule = problem, dfa, int(samples), rng, rule
        self.runner = WordRunner(dfa, problem.labeller.names)

    def check(
        self,
        failed: Attempt,
        prefix: Sequence[Attempt],
        cap: int,
        arrivals_only: bool = False,
        goal: frozenset[Symbol] | None = None,
        spread: list[np.ndarray] | None = None,
    ) -> Counterexample:
        """The simulation's answer for `failed` (reached through `prefix`), as recorded in result.json.

        Trajectories are simulated step by step up to `cap` (or until every one is decided), so memory
        does not grow with the cap. arrivals_only: stop once every trajectory has arrived in the target or broken
        the rule (no later step can break it); whether a counterexample is `found` is then final, the windows
        (for the explanation of no counterexample) are not. goal: the edge's goal symbols when its source has no
        self-loop; a trajectory that leaves the source on a symbol some goal symbol contains then only missed the
        goal (goal_not_reached), as the edge rule's reach sets are judged (nnltl.compose.edge_rule.excluded).
        spread: a list that gets, per simulated step k = 1, 2, ..., the box of the finite sampled states, (2, n) rows
        lo and hi (what nnltl.reach.repartition measures a loose reach set against)."""
        lab, system = self.problem.labeller, self.problem.system
        controller = self.problem.controllers[failed.controller]
        x0, x, states = self._start(prefix, failed.src)
        tracker = WindowTracker(self.rule, failed.src, failed.dst, len(x0))
        finite = np.ones(len(x0), dtype=bool)
        broken_x = np.zeros_like(x)  # each trajectory's state at the step it broke the rule
        for k in range(1, cap + 1):
            x = system.step(x, controller(x), failed.t0 + k - 1)
            finite &= np.isfinite(x).all(axis=1)
            if spread is not None and len(spread) == k - 1 and finite.any():  # up to the first step with none
                spread.append(np.stack([x[finite].min(axis=0), x[finite].max(axis=0)]))
            states = self.runner.step(states, lab.label_matrix(x))
            broke = tracker.update(states, lab.in_workspace(x) & finite)
            broken_x[broke] = x[broke]
            if not tracker.open.any() or (arrivals_only and np.all((tracker.first > 0) | tracker.broken)):
                break
        w = tracker.windows()
        keep = finite
        x0, x, broken_x = x0[keep], x[keep], broken_x[keep]
        w = Windows(
            w.first[keep],
            w.last[keep],
            w.broken[keep],
            w.broken_at[keep],
            [q for q, ok in zip(w.broken_state, keep, strict=True) if ok],
            w.outside[keep],
        )
        moved = np.array([q is not None for q in w.broken_state], dtype=bool)  # broke by a forbidden move, not a miss
        if goal is not None:
            moved &= w.outside | np.array([bool(excluded({s}, goal)) for s in lab.labels(broken_x)], dtype=bool)
        forbidden, never = np.flatnonzero(w.broken & moved), np.flatnonzero(w.broken & ~moved)
        out: dict[str, Any] = {
            "found": bool(len(forbidden) or len(never)),
            "samples": len(x0),
            "non_finite": int((~keep).sum()),
            "enters_forbidden": len(forbidden),
            "left_workspace": int(w.outside.sum()),
            "goal_not_reached": len(never),
            "cap": cap,
            "rule": self.rule.value,
        }
        if len(forbidden):
            i = int(forbidden[np.argmin(w.broken_at[forbidden])])
            k, state = int(w.broken_at[i]), broken_x[i]
            out.update(
                explanation=REAL_FAILURE,
                kind="enters_forbidden",
                x0=x0[i].tolist(),
                step=k,
                state=state.tolist(),
                symbol=sorted(lab.labels(state)[0]),
                dfa_state=w.broken_state[i],
                outside_workspace=bool(w.outside[i]),
            )
        elif len(never):
            i = int(never[0])
            state = x[i] if w.broken_state[i] is None else broken_x[i]
            out.update(
                explanation=REAL_FAILURE,
                kind="goal_not_reached",
                x0=x0[i].tolist(),
                step=int(w.broken_at[i]),
                state=state.tolist(),
            )
        elif len(x0):
            common = w.common()
            out.update(
                goal_steps={"first": int(w.first.min()), "last": int(w.first.max())},
                one_switching_time_possible=common is not None,
            )
            if common is not None:
                out.update(explanation=LOOSE_SETS, switching_steps={"first": common[0], "last": common[1]})
            else:
                late, early = int(np.argmax(w.first)), int(np.argmin(w.last))
                out.update(
                    explanation=NO_COMMON_SWITCHING_TIME,
                    latest_arrival={"x0": x0[late].tolist(), "arrives": int(w.first[late])},
                    earliest_departure={
                        "x0": x0[early].tolist(),
                        "arrives": int(w.first[early]),
                        "stays_until": int(w.last[early]),
                    },
                )
        return Counterexample(**out)

    def _start(self, prefix: Sequence[Attempt], src: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Sampled X0 points that reach `src` through the prefix: (x0, state at the prefix's end, DFA states)."""
        lab = self.problem.labeller
        x0 = self.problem.initial_set.sample(self.samples, self.rng)
        states = self.runner.step([self.dfa.initial] * len(x0), lab.label_matrix(x0))
        x = x0
        for _, _, x in strategy_states(self.problem.system, self.problem.controllers, prefix, x0):
            states = self.runner.step(states, lab.label_matrix(x))
        at_src = np.array([q == src for q in states], dtype=bool)
        return x0[at_src], x[at_src], [q for q in states if q == src]
