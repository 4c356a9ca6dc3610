"""Time-triggered composition (the paper's strategies): controller k runs H_k steps on DFA edge k.

Its own stage, the search strategy (config group `search`, built with the composition), walks the
unfolded DFA; the edge verifier (nnltl.compose.verify) checks each edge under the edge rule
(`verify.rule`), simulates failed edges (`counterexample.samples`) and refutes hopeless ones before any
reach set (`counterexample.first`). A verified strategy is validated by simulating it
(nnltl.compose.validation).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from nnltl.compose.composition import Composition, CompositionOutcome, Interrupted, RunContext
from nnltl.compose.counterexample import SubtaskSimulator
from nnltl.compose.edge_rule import EdgeRule
from nnltl.compose.search import SearchStrategy
from nnltl.compose.validation import ValidationReport, validate
from nnltl.compose.verdict import Attempt, TimeStrategy
from nnltl.compose.verify import EdgeVerifier
from nnltl.config.stages import instantiate_stage
from nnltl.problem.automaton import TaskAutomaton
from nnltl.problem.problem import Problem
from nnltl.reach.backend import ReachBackend
from nnltl_plugins.composition.settings import TimeSettings

log = logging.getLogger("nnltl.composition")  # under nnltl: shown and recorded as the core's run log


class TimeTriggered(Composition):
    """The `search` stage over DFA edges, each edge checked by the verifier under the edge rule `rule`."""

    kind = "time"
    Settings = TimeSettings

    def __init__(self, *args: Any, **values: Any) -> None:
        super().__init__(*args, **values)
        self.rule = EdgeRule(self.config.rule)
        search = self.config.search
        self.search = search if isinstance(search, SearchStrategy) else instantiate_stage(search, "search")

    def settings(self) -> dict[str, Any]:
        """Its fields, the search as the built stage's own settings (not its config node)."""
        return {"rule": self.rule.value, "search": self.search.settings()}

    def run(
        self, problem: Problem, automaton: TaskAutomaton, backend: ReachBackend, context: RunContext
    ) -> CompositionOutcome:
        verifier = self.verifier(problem, automaton, backend, context)
        for region, controller in uncontrolled_goals(verifier).items():
            log.warning(
                "goal region %s has no dedicated controller (%s is not configured; map it with spec.controller_of): "
                "edges whose goal needs %s try every configured controller",
                region,
                controller,
                region,
            )
        try:
            outcome = self.search.search(automaton.root, problem.initial_set, automaton.pruned, verifier)
        except KeyboardInterrupt:
            raise Interrupted(list(verifier.attempts), verifier.reach_seconds) from None
        for skipped in outcome.notes.skipped_edges:
            log.info("edge %s skipped: %s", automaton.pruned.describe_edge(skipped.src, skipped.dst), skipped.reason)
        if not outcome.verified and not verifier.attempts:
            log.info("not verified: no edge was attempted (search notes: %s)", outcome.notes.to_dict())
        return CompositionOutcome(
            outcome.verified,
            TimeStrategy(list(outcome.strategy)) if outcome.verified else None,
            list(verifier.attempts),
            {"reach_calls": verifier.reach_calls, **outcome.notes.to_dict()},
            verifier.reach_seconds,
            self.rule.value,
        )

    def verifier(
        self, problem: Problem, automaton: TaskAutomaton, backend: ReachBackend, context: RunContext
    ) -> EdgeVerifier:
        """The edge verifier of this run: the rule, the counterexample and refutation simulators, the caps."""
        samples, first = context.counterexample_samples, context.counterexample_first
        simulator = (
            SubtaskSimulator(problem, automaton.dfa, samples, context.random("counterexample"), self.rule)
            if samples > 0
            else None
        )
        refuter = (
            SubtaskSimulator(problem, automaton.dfa, first, context.random("refutation"), self.rule)
            if first > 0
            else None
        )
        return EdgeVerifier(
            problem,
            automaton.pruned,
            backend,
            context.horizon_cap,
            self.rule,
            simulator,
            context.progress_s,
            context.keep_sets,
            context.fixed_point,
            refuter,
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
        """One figure per attempted edge (up to max_edges), then the DFA with the strategy's edges marked."""
        from nnltl.figures.plots import plot_attempt, plot_dfa

        names = []
        for k, attempt in enumerate(outcome.attempts[:max_edges]):
            name = f"edge{k:02d}_{attempt.src}-{attempt.dst}_{attempt.controller}_{attempt.outcome.value}.png"
            plot_attempt(out_dir / name, attempt, problem, automaton.pruned, rng, trajectories, style)
            names.append(f"plots/{name}")
        steps: list[Attempt] = outcome.strategy.steps if outcome.strategy is not None else []
        plot_dfa(out_dir / "dfa.png", automaton.pruned, automaton.root, {(a.src, a.dst) for a in steps}, None, style)
        return [*names, "plots/dfa.png"]


def uncontrolled_goals(verifier: EdgeVerifier) -> dict[str, str]:
    """Regions in the goal of some edge worth verifying whose controller is not configured: region -> name."""
    pruned = verifier.pruned
    regions = {
        atom
        for (src, dst), edge in pruned.edges.items()
        if src != dst and not pruned.is_rejecting_sink(dst)
        for symbol in edge.symbols
        for atom in symbol
    }
    return {
        r: verifier.controller_of[r] for r in sorted(regions) if verifier.controller_of[r] not in verifier.controllers
    }
