"""Automatic composition: the compositions of `order` (time, then event) in turn, until one verifies.

Each sub-composition is built from its own node (`composition.time`, `composition.event`) and keeps its
settings; the deciding one (the first that verifies, else the last that ran) gives the run its strategy,
attempts, validation and figures, and `notes["compositions"]` says what each one found. With
`share_reach` they share the run's reach cache (the event search then keeps it instead of bypassing it).
`max_reach_calls` is one budget for all of them; `horizon_cap` bounds every sub-composition's cap.
A time-composition failure that rules out every mode map (`ruled_out_in_root`, the argument in
docs/semantics.md) skips the event composition.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from nnltl.compose.composition import Composition, CompositionOutcome, Interrupted, Report, RunContext
from nnltl.compose.verdict import Attempt
from nnltl.config.stages import instantiate_stage
from nnltl.errors import SpecError
from nnltl.problem.automaton import TaskAutomaton, edge_text, state_text
from nnltl.problem.problem import Problem
from nnltl.reach.backend import ReachBackend
from nnltl.reach.cache import CachedReach
from nnltl_plugins.composition.settings import AutoSettings

log = logging.getLogger("nnltl.composition")

NOT_STARTED, SKIPPED = "not_started", "skipped"  # a tried entry's verdict beside verified / not_verified


class Auto(Composition):
    """The compositions of `order` until one verifies; validation and figures are the deciding one's."""

    kind = "auto"
    Settings = AutoSettings

    def __init__(self, *args: Any, **values: Any) -> None:
        super().__init__(*args, **values)
        self.compositions: dict[str, Composition] = {
            name: instantiate_stage(getattr(self.config, name), "composition") for name in self.config.order
        }
        self.deciding: Composition | None = None

    def settings(self) -> dict[str, Any]:
        """Its own fields, each sub-composition's as that composition's settings()."""
        own = {
            k: v for k, v in self.config.as_dict().items() if k not in self.compositions and k not in ("time", "event")
        }
        return {**own, **{name: sub.settings() for name, sub in self.compositions.items()}}

    def first_symbol(self, problem: Problem) -> Any:
        """That of the first composition in order that can start (X0 straddling label cells stops time, not event)."""
        errors = []
        for sub in self.compositions.values():
            try:
                return sub.first_symbol(problem)
            except SpecError as exc:
                errors.append(exc)
        raise errors[0]

    def run(
        self, problem: Problem, automaton: TaskAutomaton, backend: ReachBackend, context: RunContext
    ) -> CompositionOutcome:
        tried: list[dict[str, Any]] = []
        attempts: list[Any] = []
        reach_seconds, spent = 0.0, 0
        outcome: CompositionOutcome | None = None
        deciding: dict[str, Any] = {}
        ruled_out: str | None = None
        context = replace(context, horizon_cap=min(context.horizon_cap, self.config.horizon_cap))
        for name, sub in self.compositions.items():
            entry: dict[str, Any] = {"kind": sub.kind}
            tried.append(entry)
            left = self.config.max_reach_calls - spent
            try:
                symbol = sub.first_symbol(problem)
            except SpecError as exc:
                entry.update(verdict=NOT_STARTED, reason=f"cannot start: {exc}")
                log.info("composition %s not started: %s", name, exc)
                continue
            if left <= 0:
                entry.update(
                    verdict=SKIPPED, reason=f"the overall budget of {self.config.max_reach_calls} reach calls is spent"
                )
                log.info("composition %s skipped: %s", name, entry["reason"])
                continue
            if name == "event" and ruled_out is not None:
                entry.update(verdict=SKIPPED, reason=ruled_out)
                log.info("composition event skipped: %s", ruled_out)
                continue
            root = automaton.dfa.initial if symbol is None else automaton.dfa.step(automaton.dfa.initial, symbol)
            own = TaskAutomaton(automaton.dfa, automaton.pruned, root)
            shared = self.config.share_reach and isinstance(backend, CachedReach)
            use = backend if shared or not isinstance(backend, CachedReach) else fresh_cache(backend)
            before = dict(use.stats) if isinstance(use, CachedReach) else None
            log.info(
                "composition %s: searching from DFA state %s", name, state_text(root, automaton.pruned.state_names)
            )
            tick = time.perf_counter()
            try:
                got = capped(sub, left, self.config.horizon_cap).run(
                    problem, own, use, replace(context, shared_cache=shared)
                )
            except Interrupted as exc:
                raise Interrupted(attempts + exc.attempts, reach_seconds + exc.reach_seconds) from None
            calls = int(got.notes.get("reach_calls", 0))
            spent += calls
            reach_seconds += got.reach_seconds
            attempts = list(got.attempts)
            entry.update(
                verdict="verified" if got.verified else "not_verified",
                root=root,
                reach_calls=calls,
                seconds=round(time.perf_counter() - tick, 6),
                attempts=len(got.attempts),
            )
            if before is not None and isinstance(use, CachedReach):
                entry["cache"] = {k: use.stats[k] - before.get(k, 0) for k in ("hits", "misses")}
            if not got.verified:
                entry["reason"] = failure_text(got, automaton)
            outcome, self.deciding, deciding = replace(got, root=root), sub, entry
            log.info("composition %s: %s", name, entry["verdict"].replace("_", " "))
            if got.verified:
                break
            if name == "time":
                samples = problem.initial_set.sample(context.counterexample_first, context.random("refutation"))
                ruled_out = ruled_out_in_root(problem, own, got.attempts, samples, context.horizon_cap)
        if outcome is None or self.deciding is None:
            raise SpecError("no composition could start: " + "; ".join(e.get("reason", "") for e in tried))
        deciding["deciding"] = True
        return replace(
            outcome,
            notes={**outcome.notes, "reach_calls_all": spent},
            reach_seconds=reach_seconds,
            compositions=tried,
        )

    def validate(
        self, problem: Problem, automaton: TaskAutomaton, strategy: Any, samples: int, rng: np.random.Generator
    ) -> Report:
        return self._decided().validate(problem, automaton, strategy, samples, rng)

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
        return self._decided().figures(problem, automaton, outcome, out_dir, rng, style, max_edges, trajectories)

    def _decided(self) -> Composition:
        if self.deciding is None:
            raise RuntimeError("composition=auto has not run")
        return self.deciding


def fresh_cache(backend: CachedReach) -> CachedReach:
    """A cache memory of its own over the same backend and directory (share_reach=false: as if the composition ran
    alone), counting into the run's cache statistics."""
    return CachedReach(backend.inner, backend.directory, ({}, backend.stats), backend.max_sets)


def capped(sub: Composition, calls: int, horizon: int) -> Composition:
    """sub with its caps lowered to the overall ones: its `max_reach_calls` (and its search stage's, time with
    search=exhaustive) to `calls`, what the budget has left, and its `horizon_cap` to `horizon`."""
    for holder in (sub, getattr(sub, "search", None)):
        config = getattr(holder, "config", None)
        lower = {
            key: cap
            for key, cap in (("max_reach_calls", calls), ("horizon_cap", horizon))
            if getattr(config, key, 0) > cap
        }
        if config is not None and lower:
            holder.config = replace(config, **lower)  # type: ignore[union-attr]
    return sub


def failure_text(outcome: CompositionOutcome, automaton: TaskAutomaton) -> str:
    """One line on why a composition did not verify: a real counterexample when it found one, else its failure."""
    names = automaton.pruned.state_names
    for a in outcome.attempts:
        cex = getattr(a, "counterexample", None)
        if isinstance(a, Attempt) and cex is not None and cex.found:
            return (
                f"real failure: on {edge_text(a.src, a.dst, names)} with {a.controller}, x0 = "
                f"{[round(v, 3) for v in cex.x0 or []]} {cex.kind} at step {cex.step}"
            )
    failure = outcome.notes.get("failure")
    if isinstance(failure, dict) and failure.get("detail"):
        return str(failure["detail"])
    caps = outcome.notes.get("caps_hit") or []
    if caps:
        return f"stopped at its {', '.join(caps)} cap"
    if outcome.attempts:
        last = outcome.attempts[-1]
        return f"{last.where(names)} with {last.controller}: {last.outcome.value}: {last.detail}"
    return "no edge was attempted"


def ruled_out_in_root(
    problem: Problem, automaton: TaskAutomaton, attempts: list[Any], samples: np.ndarray, cap: int
) -> str | None:
    """Why no mode map can verify, when simulation shows it (docs/semantics.md), else None.

    Every configured controller c needs a trajectory from X0 under c from step 0 that keeps the DFA in the root
    until it moves it straight into a rejecting sink: the x0 of a time-composition counterexample (a failed
    attempt from the root at step 0 with c), simulated again here, else one of `samples` (initial states
    drawn from X0) within `cap` steps. Any mode map runs mode[root] from that x0 unchanged until the DFA
    leaves the root, so the trajectory of x0 under a map with mode[root] = c is that very one: it breaks the task."""
    found: dict[str, str] = {}
    for c in problem.controllers:
        mine = [
            a
            for a in attempts
            if isinstance(a, Attempt) and a.controller == c and a.src == automaton.root and a.t0 == 0
            if a.counterexample is not None and a.counterexample.x0 is not None and a.counterexample.step is not None
        ]
        tries = [(np.asarray([a.counterexample.x0], dtype=float), int(a.counterexample.step)) for a in mine]  # type: ignore[union-attr]
        for x0, steps in [*tries, (samples, cap)]:
            hit = sink_trajectory(problem, automaton, c, x0, steps)
            if hit is not None:
                found[c] = f"{c} from x0 = {[round(float(v), 3) for v in hit[0]]} at step {hit[1]}"
                break
        if c not in found:
            return None
    return (
        "ruled out by simulation: under every controller a trajectory from X0 moves the DFA from its start state "
        f"{state_text(automaton.root, automaton.pruned.state_names)} straight into a rejecting sink "
        f"({'; '.join(found.values())}), so every mode map fails"
    )


def sink_trajectory(
    problem: Problem, automaton: TaskAutomaton, controller: str, x0: np.ndarray, steps: int
) -> tuple[np.ndarray, int] | None:
    """(x0, k) for the first of the initial states x0 (rows; those outside X0 or not read into the root are left
    out) whose trajectory under `controller` from step 0 keeps the DFA in the root until step k and then moves
    it into a rejecting sink, k <= steps; None when none does."""
    lab, dfa, pruned, root = problem.labeller, automaton.dfa, automaton.pruned, automaton.root
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    if not len(x0):
        return None
    starts = [dfa.step(dfa.initial, sym) for sym in lab.labels(x0)]
    alive = problem.initial_set.contains_points(x0) & np.array([q == root for q in starts], dtype=bool)
    x, net = x0.copy(), problem.controllers[controller]
    for k in range(1, steps + 1):
        if not alive.any():
            return None
        x = problem.system.step(x, net(x), k - 1)
        alive &= np.isfinite(x).all(axis=1)
        idx = np.flatnonzero(alive)
        for i, sym in zip(idx, lab.labels(x[idx]), strict=True):
            q = dfa.step(root, sym)
            if q != root:
                if pruned.is_rejecting_sink(q):
                    return x0[i], k
                alive[i] = False
    return None
