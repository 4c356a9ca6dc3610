"""The edge rules: when the reach sets R_1, R_2, ... of one controller verify a DFA edge q -> q'.

For the edge, S = X_{q->q} (symbols that keep q), G = X_{q->q'} (symbols that move q to q') and
K = X_{q'->q'} (symbols that keep q'); S and G are read within the workspace.

- `settle` (the default): t_G is the first step at which R_t may produce a symbol of G. For
  1 <= t <= t_G every symbol of R_t is in S or G; for t > t_G every symbol is in (S or G) and in
  K. The edge holds with H = the first step at which every symbol of R_H is in G (and in K when
  t_G < H). Sound: a trajectory reads S-symbols (DFA stays in q) until its first G-symbol (DFA
  moves to q'); from then on every symbol it reads is in K (DFA stays in q'); at step H every
  trajectory has read a G-symbol, so every trajectory is in q' after H steps.
- `strict` (the paper's rule): R_t inside S for 1 <= t < H and R_H inside G. It is settle's special
  case t_G = H: whatever strict verifies, settle verifies with the same H.

Without a self-loop at q (S empty) H is 1 and R_1 must lie inside G. A symbol of R_1 outside G
then fails the edge in one of two ways (`excluded`): contained in some goal symbol, it only lacks
regions the goal needs (the goal is not reached); contained in none, it is in a region, or a
combination of regions, that every goal symbol excludes (it enters a forbidden region).

`EdgeRuleCheck` decides the rule on the reach sets one step at a time; `WindowTracker` applies
the same rule to simulated trajectories (each one's admissible switching steps), which is how a
failed attempt is told apart as a real failure, a missing common switching time, or loose sets.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from nnltl.problem.regions import Symbol


class EdgeRule(StrEnum):
    SETTLE = "settle"
    STRICT = "strict"


@dataclass(frozen=True)
class EdgeSets:
    """The symbol sets of one edge q -> q': stay S, goal G and keep K."""

    stay: frozenset[Symbol]
    goal: frozenset[Symbol]
    keep: frozenset[Symbol]


@dataclass(frozen=True)
class StepDecision:
    """What one R_t says: the edge holds at this step, the check goes on, or a forbidden symbol.

    On a forbidden step, `leaves_source` are the symbols that would move a trajectory still in q
    out of {q, q'}, and `leaves_target` those that would move one already in q' out of q'."""

    verified: bool = False
    forbidden: bool = False
    leaves_source: frozenset[Symbol] = frozenset()
    leaves_target: frozenset[Symbol] = frozenset()
    partly_in_goal: bool = False


CONTINUE = StepDecision()


def excluded(symbols: set[Symbol] | frozenset[Symbol], goal: frozenset[Symbol]) -> frozenset[Symbol]:
    """The symbols no goal symbol contains: each has a region (or regions together) that every goal symbol excludes.

    A symbol outside the goal that some goal symbol contains only lacks regions the goal needs."""
    return frozenset(s for s in symbols if not any(s <= g for g in goal))


class EdgeRuleCheck:
    """Applies one rule to R_1, R_2, ... of one attempt, in order (`step` once per t)."""

    def __init__(self, rule: EdgeRule, sets: EdgeSets):
        self.rule, self.sets = rule, sets
        self.first_goal_step: int | None = None  # t_G

    def step(self, t: int, symbols: set[Symbol], inside_workspace: bool) -> StepDecision:
        stay, goal, keep = self.sets.stay, self.sets.goal, self.sets.keep
        if not inside_workspace or not symbols:
            return StepDecision(forbidden=True, partly_in_goal=bool(symbols & goal))
        entered = self.first_goal_step is not None  # some trajectory may already be in q'
        if self.rule is EdgeRule.STRICT:
            if symbols <= goal:
                return StepDecision(verified=True)
            if symbols <= stay:
                return CONTINUE
            return StepDecision(
                forbidden=True, leaves_source=frozenset(symbols - stay - goal), partly_in_goal=bool(symbols & goal)
            )
        allowed = stay | goal
        leaves_source = frozenset(symbols - allowed)
        leaves_target = frozenset(symbols - keep) if entered else frozenset()
        if leaves_source or leaves_target:
            return StepDecision(
                forbidden=True,
                leaves_source=leaves_source,
                leaves_target=leaves_target,
                partly_in_goal=bool(symbols & goal),
            )
        if symbols <= goal:
            return StepDecision(verified=True)
        if symbols & goal and not entered:
            self.first_goal_step = t
        return CONTINUE


@dataclass(frozen=True)
class Windows:
    """Per simulated trajectory, the switching steps H at which it satisfies the rule: [first, last].

    `broken[i]` marks a trajectory that satisfies it at no H within the cap (a real failure of the
    sub-task: it leaves {q, q'} or the workspace before arriving, or never arrives); `broken_at[i]`
    is then the step it broke (the cap when it never arrived), `broken_state[i]` the DFA state it
    moved to (None when it never arrived) and `outside[i]` whether it broke by leaving the workspace."""

    first: np.ndarray
    last: np.ndarray
    broken: np.ndarray
    broken_at: np.ndarray
    broken_state: list[str | None]
    outside: np.ndarray

    def common(self) -> tuple[int, int] | None:
        """The switching steps every trajectory admits, [lo, hi], or None (some broken, or no overlap)."""
        if self.broken.any() or not len(self.first):
            return None
        lo, hi = int(self.first.max()), int(self.last.min())
        return (lo, hi) if lo <= hi else None


class WindowTracker:
    """The rule on simulated trajectories, one step at a time (memory independent of the number of steps).

    `update(states, in_workspace)` takes each trajectory's DFA state after reading its next symbol
    (starting from src) and whether that state is in the workspace; `windows()` gives the result.
    settle: trajectory i arrives at e_i (first step in dst) and admits every H in [e_i, l_i], l_i the
    last step up to which it stays in dst and the workspace. strict: H = e_i only."""

    def __init__(self, rule: EdgeRule, src: str, dst: str, count: int):
        self.rule, self.src, self.dst, self.t = rule, src, dst, 0
        self.first = np.zeros(count, dtype=int)
        self.last = np.zeros(count, dtype=int)
        self.broken = np.zeros(count, dtype=bool)
        self.broken_at = np.zeros(count, dtype=int)
        self.broken_state: list[str | None] = [None] * count
        self.outside = np.zeros(count, dtype=bool)
        self.open = np.ones(count, dtype=bool)  # window still growing (or trajectory not arrived yet)

    def update(self, states: list[str], in_workspace: np.ndarray) -> np.ndarray:
        """One step; returns the indices of the trajectories that broke the rule at this step."""
        self.t += 1
        t, newly = self.t, []
        for i in np.flatnonzero(self.open):
            q, inside = states[i], bool(in_workspace[i])
            if self.first[i] == 0:
                if q == self.dst and inside:
                    self.first[i] = self.last[i] = t
                    if self.rule is EdgeRule.STRICT:
                        self.open[i] = False
                elif q != self.src or not inside:
                    self.broken[i], self.broken_at[i], self.broken_state[i] = True, t, q
                    self.outside[i], self.open[i] = not inside, False
                    newly.append(i)
            elif q == self.dst and inside:
                self.last[i] = t
            else:
                self.open[i] = False
        return np.array(newly, dtype=int)

    def windows(self) -> Windows:
        """The windows after the steps so far; a trajectory that never arrived is broken at the last step."""
        broken, broken_at = self.broken.copy(), self.broken_at.copy()
        never = (self.first == 0) & ~broken
        broken[never], broken_at[never] = True, self.t
        return Windows(
            self.first.copy(), self.last.copy(), broken, broken_at, list(self.broken_state), self.outside.copy()
        )
