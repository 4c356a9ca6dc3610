"""Tell conservatism from real failure: search a concrete trajectory that breaks a failed sub-task.

For a failed attempt on edge q -> q' with controller xi, initial states are drawn from X0 and
simulated through the verified prefix of edges that led to q (so they are true reachable
states), then under xi for up to the horizon cap. A trajectory breaks the sub-task when, before
the DFA reading its labels from q reaches q', the DFA moves to a state other than q and q' or the
state leaves the workspace (enters_forbidden: the stay set is intersected with the workspace), or
when it never reaches q' within the cap (goal_not_reached).

When no trajectory breaks it, the steps at which the trajectories reach q' still say something:
the edge rule of DESIGN.md §1 has ONE switching time H, so if the sampled (true) trajectories
reach q' at different steps, not even the exact reachable sets can verify the edge with this
controller. The failure is then a limit of the one-switching-time rule, not loose reach sets.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from nnltl.automaton import DFA
from nnltl.controllers import NNController
from nnltl.regions import Labeller
from nnltl.sets import ConvexSet
from nnltl.systems import LinearSystem
from nnltl.validation import WordRunner, simulate_strategy
from nnltl.verdict import Attempt


def verified_prefix(attempt: Attempt, attempts: Sequence[Attempt], initial_set: ConvexSet) -> list[Attempt] | None:
    """The chain of verified attempts whose last reach set is `attempt`'s initial set, from X0."""
    by_final = {id(a.final_set): a for a in attempts if a.verified and a.sets}
    chain, current = [], attempt.initial_set
    while current is not initial_set:
        previous = by_final.get(id(current))
        if previous is None:
            return None
        chain.append(previous)
        current = previous.initial_set
    return chain[::-1]


def find_counterexample(system: LinearSystem, controllers: Mapping[str, NNController], labeller: Labeller,
                        dfa: DFA, initial_set: ConvexSet, prefix: Sequence[Attempt], failed: Attempt,
                        cap: int, samples: int, rng: np.random.Generator) -> dict:
    x0 = initial_set.sample(samples, rng)
    runner = WordRunner(dfa, labeller.names)
    states = runner.step([dfa.initial] * len(x0), labeller.label_matrix(x0))
    x = x0
    for step, traj in zip(prefix, simulate_strategy(system, controllers, prefix, x0)):
        for k in range(1, step.horizon + 1):
            states = runner.step(states, labeller.label_matrix(traj[k]))
        x = traj[-1]
    at_src = np.array([q == failed.src for q in states])
    x0, x, states = x0[at_src], x[at_src], [q for q in states if q == failed.src]
    traj = system.simulate(controllers[failed.controller], x, cap, failed.t0)
    reached = np.zeros(len(x), dtype=bool)
    reached_at = np.zeros(len(x), dtype=int)
    broke_at = np.zeros(len(x), dtype=int)  # 0: not broken
    broke_state: list[str | None] = [None] * len(x)
    for k in range(1, cap + 1):
        states = runner.step(states, labeller.label_matrix(traj[k]))
        in_workspace = labeller.in_workspace(traj[k])
        for i, q in enumerate(states):
            if reached[i] or broke_at[i]:
                continue
            if q == failed.dst:
                reached[i], reached_at[i] = True, k
            elif q != failed.src or not in_workspace[i]:  # the stay set is intersected with the workspace
                broke_at[i], broke_state[i] = k, q
    forbidden = np.flatnonzero(broke_at)
    never = np.flatnonzero(~reached & (broke_at == 0))
    left = [i for i in forbidden if broke_state[i] == failed.src]
    out: dict = {"found": bool(len(forbidden) or len(never)), "samples": int(len(x)),
                 "enters_forbidden": int(len(forbidden)), "left_workspace": len(left),
                 "goal_not_reached": int(len(never)), "cap": cap}
    if len(forbidden):
        i = int(forbidden[np.argmin(broke_at[forbidden])])
        k = int(broke_at[i])
        out.update(kind="enters_forbidden", x0=x0[i].tolist(), step=k, state=traj[k, i].tolist(),
                   symbol=sorted(labeller.labels(traj[k, i])[0]), dfa_state=broke_state[i],
                   outside_workspace=broke_state[i] == failed.src)
    elif len(never):
        i = int(never[0])
        out.update(kind="goal_not_reached", x0=x0[i].tolist(), step=cap, state=traj[cap, i].tolist())
    elif len(x):
        first, last = int(reached_at.min()), int(reached_at.max())
        out.update(goal_steps={"first": first, "last": last}, one_switching_time_possible=first == last)
    return out
