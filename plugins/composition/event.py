"""Depth-first search over mode maps DFA state -> controller, verified by the tube (nnltl.compose.tube).

States get a controller as the tube reaches them (in DFA state order when several appear at one
step). Candidates for q: every configured controller, those of the regions that q's outgoing edges
worth verifying need first (region lN -> xiN unless spec.controller_of says otherwise), each group
in config order. On failure the search backtracks chronologically to the latest choice. Resuming
from the tube's snapshot at the choice and memoising one-step reach per (controller, set object,
step) shares every computation the alternatives have in common (so an in-memory reach cache is
bypassed: within a run it only repeats the memo, at the price of fingerprinting every set; a cache
with a directory is kept, for later runs). `max_reach_calls` caps the backend calls; an attempt
cut short by it is recorded as undecided. A tube whose pieces of a DFA state lie in an invariant box
reading no symbol that moves the DFA on fails at once (`verify.fixed_point`, nnltl.compose.tube). Of a
choice's alternatives that all fail, the most informative failure (TubeFailure.informativeness: a
concrete violation before a proof of never finishing, before a backend failure, before pieces left at
the horizon cap; then the furthest step) stands for the choice. A search that fails is run again with
the backend's tighter copy (`refined()`), up to `refinements` times, each first continuing the first failed run
that simulation shows is only loose from a re-cut layer (nnltl.compose.tube_repartition); `notes["rounds"]` says what each
round used and how it failed, `notes["failure"]` the last round's failure.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nnltl.compose.candidates import candidate_controllers
from nnltl.compose.composition import Composition, CompositionOutcome, ModeAttempt, RunContext
from nnltl.compose.event_validation import EventValidationReport, validate_strategy
from nnltl.compose.tube import EventStrategy, NeedsMode, TubeFailure, TubeVerifier, most_informative
from nnltl.compose.tube_repartition import Restart, find_restart
from nnltl.compose.verdict import Outcome
from nnltl.errors import SpecError
from nnltl.problem.automaton import PrunedDFA, Symbol, TaskAutomaton, state_text
from nnltl.problem.problem import Problem
from nnltl.reach.backend import ReachBackend
from nnltl.reach.cache import CachedReach
from nnltl.reach.fixed_point import FixedPointSettings
from nnltl_plugins.composition.settings import EventSettings


@dataclass
class EventSearchOutcome:
    """What an event search returns: the verified strategy (or None), every attempt, and its notes."""

    verified: bool
    strategy: EventStrategy | None
    attempts: list[ModeAttempt]
    notes: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0


class EventTriggered(Composition):
    """Event-triggered composition: depth-first search over mode maps, backtracking on tube failures."""

    kind = "event"
    Settings = EventSettings

    def first_symbol(self, problem: Problem) -> Symbol | None:
        """X0's symbol, or None when X0 straddles label cells: the tube then starts in the DFA's initial state and
        reads each piece's own first symbol."""
        try:
            return problem.labeller.symbol_of_set(problem.initial_set)
        except SpecError:
            return None

    def run(
        self, problem: Problem, automaton: TaskAutomaton, backend: ReachBackend, context: RunContext
    ) -> CompositionOutcome:
        outcome = self.search(
            problem,
            automaton.pruned,
            backend,
            context.fixed_point,
            context.shared_cache,
            context.counterexample_samples,
            context.random("counterexample"),
        )
        return CompositionOutcome(
            outcome.verified,
            outcome.strategy,
            list(outcome.attempts),
            dict(outcome.notes),
            float(outcome.notes.get("reach_seconds", 0.0)),
        )

    def validate(
        self,
        problem: Problem,
        automaton: TaskAutomaton,
        strategy: EventStrategy,
        samples: int,
        rng: np.random.Generator,
    ) -> EventValidationReport:
        return validate_strategy(problem, automaton.dfa, strategy, samples, rng)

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
        """The tube of a verified strategy, then the DFA with its mode map."""
        from nnltl.figures.plots import plot_dfa, plot_tube

        names = []
        if outcome.strategy is not None:
            plot_tube(out_dir / "tube.png", outcome.strategy, problem, automaton.pruned, rng, trajectories, style)
            names.append("plots/tube.png")
        plot_dfa(
            out_dir / "dfa.png",
            automaton.pruned,
            automaton.root,
            set(),
            outcome.strategy.mode if outcome.strategy else None,
            style,
        )
        return [*names, "plots/dfa.png"]

    def search(
        self,
        problem: Problem,
        pruned: PrunedDFA,
        backend: ReachBackend,
        fixed_point: FixedPointSettings = FixedPointSettings(),
        shared_cache: bool = False,
        samples: int = 0,
        rng: np.random.Generator | None = None,
    ) -> EventSearchOutcome:
        """The search with the backend, then, while not verified (and not cut short by the cap), with the backend's
        tighter copy (`refined()`, e.g. lp with refine_factor times the pieces), at most `refinements` more times.
        `fixed_point` (the run's `verify.fixed_point`; default: never) looks for invariant boxes that stop a tube.
        An in-memory cache is bypassed unless it is shared with another composition (`shared_cache`).
        With `samples` initial states (drawn by `rng`), each refinement first continues the first failed run that
        simulation shows is only loose from its re-cut layer (nnltl.compose.tube_repartition); the search starts
        over from X0 with that backend only if the continuation fails too."""
        start = time.perf_counter()
        if isinstance(backend, CachedReach) and backend.directory is None and not shared_cache:
            backend = (
                backend.inner
            )  # the tube's own memo covers a run; fingerprinting every piece costs more than it saves
        attempts: list[ModeAttempt] = []
        rounds: list[dict[str, Any]] = []
        calls = hits = seconds = checks = 0.0
        x0 = problem.initial_set.sample(samples, rng) if samples > 0 and rng is not None else np.empty((0, 0))
        restart: Restart | None = None
        level = 0
        while True:
            verifier = TubeVerifier(
                problem,
                pruned,
                backend,
                self.config.horizon_cap,
                self.config.max_pieces,
                self.config.max_union_pieces,
                self.config.max_reach_calls,
                fixed_point,
            )
            if restart is None:
                result = self._explore(problem, pruned, verifier, {}, None, attempts)
            else:
                snapshot = verifier.resume_at(restart.run.layers, restart.step)
                result = self._explore(problem, pruned, verifier, dict(restart.run.mode), snapshot, attempts)
            calls, hits, seconds, checks = (
                calls + verifier.reach_calls,
                hits + verifier.memo_hits,
                seconds + verifier.reach_seconds,
                checks + verifier.fixed_point_checks,
            )
            rounds.append(
                {
                    "backend": backend.settings(),
                    "verified": isinstance(result, EventStrategy),
                    "reach_calls": verifier.reach_calls,
                    "attempts": len(attempts),
                    **({"failure": result.to_dict()} if isinstance(result, TubeFailure) else {}),
                    **({} if restart is None else {"continued": restart.to_dict()}),
                }
            )
            if isinstance(result, EventStrategy) or verifier.cap_hit:
                break
            if restart is not None:  # the continuation failed: the search starts over from X0 with this backend
                restart = None
                continue
            tighter = None if level >= self.config.refinements else backend.refined()
            if tighter is None:
                break
            backend, level = tighter, level + 1
            restart = (
                find_restart(
                    problem, pruned, verifier.failed, self.config.horizon_cap, x0, backend.repartition_looseness()
                )
                if len(x0)
                else None
            )
        notes = {
            "reach_calls": int(calls),
            "memo_hits": int(hits),
            "fixed_point_checks": int(checks),
            "reach_seconds": round(seconds, 6),
            "caps_hit": ["max_reach_calls"] if verifier.cap_hit else [],
            "rounds": rounds,
            **self.settings(),
        }
        if isinstance(result, TubeFailure):
            notes["failure"] = result.to_dict()
        strategy = result if isinstance(result, EventStrategy) else None
        return EventSearchOutcome(strategy is not None, strategy, attempts, notes, time.perf_counter() - start)

    def _explore(
        self,
        problem: Problem,
        pruned: PrunedDFA,
        verifier: TubeVerifier,
        mode: dict[str, str],
        snapshot,
        attempts: list[ModeAttempt],
    ) -> EventStrategy | TubeFailure:
        result = verifier.run(mode, snapshot)
        if not isinstance(result, NeedsMode):
            return result
        q, snap = result.state, result.snapshot
        failures: list[TubeFailure] = []
        for controller in candidates(problem, pruned, q):
            tick = time.perf_counter()
            below = self._explore(problem, pruned, verifier, {**mode, q: controller}, snap, attempts)
            if isinstance(below, EventStrategy):
                attempts.append(
                    ModeAttempt(
                        q,
                        controller,
                        snap.step,
                        Outcome.VERIFIED,
                        below.horizon,
                        f"every piece reaches a good prefix by step {below.horizon}",
                        time.perf_counter() - tick,
                    )
                )
                return below
            attempts.append(
                ModeAttempt(
                    q,
                    controller,
                    snap.step,
                    below.outcome,
                    below.step,
                    below.detail,
                    time.perf_counter() - tick,
                    below.undecided,
                    below.invariant,
                )
            )
            if below.undecided:
                return below  # cut short: this choice is neither verified nor refuted
            failures.append(below)
        if not failures:
            named = state_text(q, pruned.state_names)
            return TubeFailure(
                Outcome.GOAL_NOT_REACHED,
                snap.step,
                q,
                None,
                None,
                f"step {snap.step}: pieces reach DFA state {named} and no controller is configured",
            )
        return most_informative(failures)


def candidates(problem: Problem, pruned: PrunedDFA, state: str) -> list[str]:
    """Every configured controller; first those of the regions in the guards of state's edges worth verifying."""
    regions = {atom for dst in pruned.target_states(state) for sym in pruned.guard(state, dst) for atom in sym}
    return candidate_controllers(problem, regions, every=True)
