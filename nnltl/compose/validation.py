"""Monte-Carlo validation of a verified strategy: simulate, read the words, check every reach set."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from nnltl.compose.verdict import Attempt
from nnltl.problem.automaton import DFA
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.problem.problem import Problem


@dataclass
class ValidationReport:
    samples: int
    rejected_words: int
    outside_reach_sets: int
    left_workspace: int
    off_path: int  # DFA state after an edge differs from the edge's target (informative)
    unchecked_steps: int = 0  # steps whose reach set a long trace did not keep (nnltl.reach.trace): words still checked

    @property
    def clean(self) -> bool:
        return self.rejected_words == 0 and self.outside_reach_sets == 0 and self.left_workspace == 0

    def to_dict(self) -> dict[str, int]:
        return {
            "samples": self.samples,
            "rejected_words": self.rejected_words,
            "outside_reach_sets": self.outside_reach_sets,
            "left_workspace": self.left_workspace,
            "off_path": self.off_path,
            "unchecked_steps": self.unchecked_steps,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ValidationReport:
        return cls(**{k: int(v) for k, v in data.items()})

    def summary(self) -> str:
        """Its line of the printed summary."""
        return (
            f"validation: {self.samples} samples, {self.rejected_words} rejected words, "
            f"{self.outside_reach_sets} states outside reach sets, {self.left_workspace} outside the workspace"
        )


class WordRunner:
    """Runs the DFA over batches of label rows, caching (state, symbol) -> state."""

    def __init__(self, dfa: DFA, names: Sequence[str]):
        self.dfa = dfa
        self.names = tuple(names)
        self._cache: dict[tuple[str, bytes], str] = {}

    def step(self, states: list[str], label_rows: np.ndarray) -> list[str]:
        out = []
        for q, row in zip(states, label_rows, strict=True):
            key = (q, row.tobytes())
            nxt = self._cache.get(key)
            if nxt is None:
                nxt = self.dfa.step(q, frozenset(n for n, hit in zip(self.names, row, strict=True) if hit))
                self._cache[key] = nxt
            out.append(nxt)
        return out


def strategy_states(
    system: LinearSystem, controllers: Mapping[str, NNController], strategy: Sequence[Attempt], x0: np.ndarray
) -> Iterator[tuple[Attempt, int, np.ndarray]]:
    """(attempt, k, the batch's states after its k-th step) for k = 1..H of each attempt in turn,
    chained end to start; one step of states in memory at a time."""
    x, t = x0, 0
    for step in strategy:
        controller = controllers[step.controller]
        for k in range(1, step.horizon + 1):
            x = system.step(x, controller(x), t)
            t += 1
            yield step, k, x


def validate(
    problem: Problem, dfa: DFA, strategy: Sequence[Attempt], samples: int, rng: np.random.Generator
) -> ValidationReport:
    """Simulate `samples` initial states (boundary points included) through the strategy: every word
    accepted, every state inside its kept reach set and the workspace."""
    labeller = problem.labeller
    x0 = problem.initial_set.sample(samples, rng)
    runner = WordRunner(dfa, labeller.names)
    states = runner.step([dfa.initial] * len(x0), labeller.label_matrix(x0))
    outside = left = off_path = unchecked = 0
    for step, k, x in strategy_states(problem.system, problem.controllers, strategy, x0):
        R = step.sets.at(k)
        if R is None:
            unchecked += 1
        else:
            outside += int(np.count_nonzero(~R.contains_points(x)))
        left += int(np.count_nonzero(~labeller.in_workspace(x)))
        states = runner.step(states, labeller.label_matrix(x))
        if k == step.horizon:
            off_path += sum(q != step.dst for q in states)
    rejected = sum(q not in dfa.accepting for q in states)
    return ValidationReport(len(x0), rejected, outside, left, off_path, unchecked)
