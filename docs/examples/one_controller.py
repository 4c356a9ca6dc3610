"""docs/extending.md's example composition: one controller on every DFA edge, the first edge it verifies taken."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from nnltl.compose.composition import Composition, CompositionOutcome, RunContext
from nnltl.compose.validation import ValidationReport, validate
from nnltl.compose.verdict import TimeStrategy
from nnltl.compose.verify import EdgeVerifier
from nnltl.config.settings import StageSettings, setting
from nnltl.errors import ConfigError
from nnltl.problem.automaton import TaskAutomaton
from nnltl.problem.problem import Problem
from nnltl.reach.backend import ReachBackend


@dataclass(frozen=True)
class OneControllerSettings(StageSettings):
    group: ClassVar[str] = "composition"
    controller: str = setting(help="the controller run on every edge")
    max_edges: int = setting(10, help="the most DFA edges in a strategy")


class OneController(Composition):
    """Runs `controller` from the DFA's root, edge after edge, until an accepting state (or a dead end)."""

    kind = "one_controller"
    Settings = OneControllerSettings

    def run(
        self, problem: Problem, automaton: TaskAutomaton, backend: ReachBackend, context: RunContext
    ) -> CompositionOutcome:
        if self.config.controller not in problem.controllers:
            raise ConfigError(f"composition.controller: no controller {self.config.controller!r} is configured")
        pruned = automaton.pruned
        verifier = EdgeVerifier(
            problem, pruned, backend, context.horizon_cap, progress_s=context.progress_s, keep_sets=context.keep_sets
        )
        q, x, t0, steps = automaton.root, problem.initial_set, 0, []
        while not pruned.is_accepting(q) and len(steps) < self.config.max_edges:
            targets = [d for d in pruned.target_states(q) if d != q and not pruned.is_rejecting_sink(d)]
            verified = next(
                (a for a in (verifier.attempt(q, d, self.config.controller, x, t0) for d in targets) if a.verified),
                None,
            )
            if verified is None:
                break
            steps.append(verified)
            q, x, t0 = verified.dst, verified.final_set, t0 + verified.horizon
        done = pruned.is_accepting(q)
        return CompositionOutcome(
            done,
            TimeStrategy(steps) if done else None,
            list(verifier.attempts),
            {"reach_calls": verifier.reach_calls, "controller": self.config.controller},
            verifier.reach_seconds,
            verifier.rule.value,
        )

    def validate(
        self, problem: Problem, automaton: TaskAutomaton, strategy: TimeStrategy, samples: int, rng: np.random.Generator
    ) -> ValidationReport:
        return validate(problem, automaton.dfa, strategy.steps, samples, rng)

    def figures(
        self,
        problem: Problem,
        automaton: TaskAutomaton,
        outcome: CompositionOutcome,
        out_dir: Path,
        rng: np.random.Generator,
        style: Any,
        max_edges: int,
        trajectories: int,
    ) -> list[str]:
        from nnltl.figures.plots import plot_dfa

        steps = outcome.strategy.steps if outcome.strategy is not None else []
        plot_dfa(out_dir / "dfa.png", automaton.pruned, automaton.root, {(a.src, a.dst) for a in steps}, None, style)
        return ["plots/dfa.png"]
