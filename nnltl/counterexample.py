"""Tell conservatism from real failure: simulate true trajectories of a failed sub-task.

For a failed attempt on edge q -> q' with controller xi, initial states are drawn from X0 and
simulated through the verified prefix of edges that led to q (so they are true reachable
states), then under xi for up to the horizon cap. Each trajectory is judged by the same edge rule
as the reach sets (nnltl.edge_rule.trajectory_windows): the switching steps H at which it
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

import numpy as np

from nnltl.automaton import DFA
from nnltl.edge_rule import EdgeRule, trajectory_windows
from nnltl.problem import Problem
from nnltl.sets import ConvexSet
from nnltl.validation import WordRunner, simulate_strategy
from nnltl.verdict import Attempt

REAL_FAILURE = "real_failure"
NO_COMMON_SWITCHING_TIME = "no_common_switching_time"
LOOSE_SETS = "loose_sets"


def verified_prefix(attempt: Attempt, attempts: Sequence[Attempt], initial_set: ConvexSet) -> list[Attempt] | None:
    """The chain of verified attempts (or stays cut short, as the exhaustive search keeps them)
    whose last reach set is `attempt`'s initial set, from X0; None when there is none."""
    where = {id(R): (a, k) for a in attempts if a.verified for k, R in enumerate(a.sets)}
    chain, current = [], attempt.initial_set
    while current is not initial_set:
        found = where.get(id(current))
        if found is None:
            return None
        previous, k = found
        chain.append(previous if k == len(previous.sets) - 1 else replace(previous, step=k + 1, sets=previous.sets[: k + 1]))
        current = previous.initial_set
    return chain[::-1]


class SubtaskSimulator:
    """Simulates sampled true trajectories of failed sub-tasks and judges them by the edge rule."""

    def __init__(self, problem: Problem, dfa: DFA, samples: int, rng: np.random.Generator, rule: EdgeRule):
        self.problem, self.dfa, self.samples, self.rng, self.rule = problem, dfa, int(samples), rng, rule
        self.runner = WordRunner(dfa, problem.labeller.names)

    def check(self, failed: Attempt, prefix: Sequence[Attempt], cap: int) -> dict:
        """The simulation's answer for `failed` (reached through `prefix`), as recorded in result.json."""
        lab, system = self.problem.labeller, self.problem.system
        x0, x, states = self._start(prefix, failed.src)
        traj = system.simulate(self.problem.controllers[failed.controller], x, cap, failed.t0)
        finite = np.isfinite(traj).all(axis=(0, 2))
        x0, traj, states = x0[finite], traj[:, finite], [q for q, ok in zip(states, finite) if ok]
        dfa_states, inside = [], np.zeros((cap, len(x0)), dtype=bool)
        for k in range(1, cap + 1):
            states = self.runner.step(states, lab.label_matrix(traj[k]))
            dfa_states.append(states)
            inside[k - 1] = lab.in_workspace(traj[k])
        w = trajectory_windows(self.rule, failed.src, failed.dst, dfa_states, inside)
        moved = np.array([q is not None for q in w.broken_state], dtype=bool)
        forbidden, never = np.flatnonzero(w.broken & moved), np.flatnonzero(w.broken & ~moved)
        out: dict = {"found": bool(len(forbidden) or len(never)), "samples": int(len(x0)), "non_finite": int((~finite).sum()),
                     "enters_forbidden": int(len(forbidden)), "left_workspace": int(w.outside.sum()),
                     "goal_not_reached": int(len(never)), "cap": cap, "rule": self.rule.value}
        if len(forbidden):
            i = int(forbidden[np.argmin(w.broken_at[forbidden])])
            k = int(w.broken_at[i])
            out.update(explanation=REAL_FAILURE, kind="enters_forbidden", x0=x0[i].tolist(), step=k, state=traj[k, i].tolist(),
                       symbol=sorted(lab.labels(traj[k, i])[0]), dfa_state=w.broken_state[i], outside_workspace=bool(w.outside[i]))
        elif len(never):
            i = int(never[0])
            out.update(explanation=REAL_FAILURE, kind="goal_not_reached", x0=x0[i].tolist(), step=cap, state=traj[cap, i].tolist())
        elif len(x0):
            common = w.common()
            out.update(goal_steps={"first": int(w.first.min()), "last": int(w.first.max())},
                       one_switching_time_possible=common is not None)
            if common is not None:
                out.update(explanation=LOOSE_SETS, switching_steps={"first": common[0], "last": common[1]})
            else:
                late, early = int(np.argmax(w.first)), int(np.argmin(w.last))
                out.update(explanation=NO_COMMON_SWITCHING_TIME,
                           latest_arrival={"x0": x0[late].tolist(), "arrives": int(w.first[late])},
                           earliest_departure={"x0": x0[early].tolist(), "arrives": int(w.first[early]), "stays_until": int(w.last[early])})
        return out

    def _start(self, prefix: Sequence[Attempt], src: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Sampled X0 points that reach `src` through the prefix: (x0, state at the prefix's end, DFA states)."""
        lab = self.problem.labeller
        x0 = self.problem.initial_set.sample(self.samples, self.rng)
        states = self.runner.step([self.dfa.initial] * len(x0), lab.label_matrix(x0))
        x = x0
        for step, traj in zip(prefix, simulate_strategy(self.problem.system, self.problem.controllers, prefix, x0)):
            for k in range(1, step.horizon + 1):
                states = self.runner.step(states, lab.label_matrix(traj[k]))
            x = traj[-1]
        at_src = np.array([q == src for q in states], dtype=bool)
        return x0[at_src], x[at_src], [q for q in states if q == src]
