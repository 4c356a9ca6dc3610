"""The edge verifier shared by every search strategy.

For a DFA edge q -> q' (q' != q) the verifier pulls R_1, R_2, ... of one controller from the
reach backend and applies the configured edge rule (nnltl.compose.edge_rule: `settle` by default, the
paper's `strict`) until the edge is verified with a horizon H or a step breaks the rule. R_0 = X^0_q
is not checked: its symbol was already consumed. A failed attempt is simulated (when a
SubtaskSimulator is given): a real failure gets its counterexample; when every sampled trajectory
satisfies the rule with a common switching step, the failure is the reach sets' looseness and the
attempt is retried with the backend's tighter setting (ReachBackend.refined()), each retry an
attempt on record. With a `refuter` (a SubtaskSimulator of a few samples), an edge is simulated
before its reach sets: a sampled trajectory that breaks the rule proves that no horizon can
verify the edge, and the attempt fails on it without any reachability.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from nnltl.compose.candidates import candidate_controllers, controller_map
from nnltl.compose.counterexample import LOOSE_SETS, SubtaskSimulator, verified_prefix
from nnltl.compose.edge_rule import EdgeRule, EdgeRuleCheck, EdgeSets, StepDecision, excluded
from nnltl.compose.verdict import Attempt, Outcome, Refinement
from nnltl.problem.automaton import PrunedDFA, state_text
from nnltl.problem.problem import Problem
from nnltl.problem.regions import Relation, Symbol
from nnltl.reach.backend import ReachBackend, ReachFailure
from nnltl.reach.cache import uncached
from nnltl.reach.fixed_point import FixedPointCheck, FixedPointSettings
from nnltl.reach.repartition import cut_step, pieces
from nnltl.reach.trace import SetTrace
from nnltl.sets import ConvexSet

log = logging.getLogger(__name__)


class EdgeVerifier:
    """Checks DFA edges with reach sets; records every attempt (retries included) in `attempts`."""

    def __init__(
        self,
        problem: Problem,
        pruned: PrunedDFA,
        backend: ReachBackend,
        horizon_cap: int,
        rule: EdgeRule = EdgeRule.SETTLE,
        simulator: SubtaskSimulator | None = None,
        progress_s: float = 10.0,
        keep_sets: int | None = None,
        fixed_point: FixedPointSettings = FixedPointSettings(),
        refuter: SubtaskSimulator | None = None,
    ):
        self.problem = problem
        self.controllers = problem.controllers
        self.labeller = problem.labeller
        self.pruned = pruned
        self.backend = backend
        self.horizon_cap = int(horizon_cap)
        self.rule = EdgeRule(rule)
        self.simulator = simulator
        self.controller_of = controller_map(problem)
        self.progress_s = float(progress_s)  # an attempt still running logs its step this often
        self.keep_sets = keep_sets  # reach sets kept per attempt (nnltl.reach.trace); None: all
        self.fixed_point = fixed_point
        self.refuter = refuter  # simulates an edge before its reach sets (counterexample.first)
        self.attempts: list[Attempt] = []
        self.reach_calls = 0
        self.reach_seconds = 0.0

    # ---- candidates -------------------------------------------------------------------------
    def candidates(self, src: str, dst: str) -> list[str]:
        """Xi_{src->dst}: the controllers of the regions in the goal, in config order; when a goal region has no
        configured controller of its own or the goal needs no region, then every other configured controller
        (nnltl.compose.candidates)."""
        return candidate_controllers(self.problem, {atom for sym in self.pruned.guard(src, dst) for atom in sym})

    def cap(self, src: str) -> int:
        """The largest horizon tried on an edge out of src: 1 without a self-loop (R_1 must be in the goal)."""
        return self.horizon_cap if self.pruned.has_self_loop(src) else 1

    def _goal_only(self, src: str, dst: str) -> frozenset[Symbol] | None:
        """The goal symbols of src -> dst when src has no self-loop (R_1 must be inside them), else None."""
        return None if self.pruned.has_self_loop(src) else self.pruned.guard(src, dst)

    # ---- one edge ---------------------------------------------------------------------------
    def verify_edge(self, src: str, dst: str, initial_set: ConvexSet, t0: int = 0) -> Attempt | None:
        """Try the candidate controllers in order; the first verified attempt, or None."""
        for name in self.candidates(src, dst):
            attempt = self.attempt(src, dst, name, initial_set, t0)
            if attempt.verified:
                return attempt
        return None

    def attempt(self, src: str, dst: str, controller: str, initial_set: ConvexSet, t0: int = 0) -> Attempt:
        """The edge with `controller` from `initial_set`, refined while simulation shows the sets are only loose.

        Returns the last attempt (verified, or the failure that stands)."""
        refuted = self._refute(src, dst, controller, initial_set, t0)
        if refuted is not None:
            return refuted
        backend, level, resume = self.backend, 0, None
        base: dict[str, Any] = {}  # the settings before the first refinement
        # the last loose continuation (its attempt, sampled boxes and cut step): the next level cuts it again, after
        # its own cut, while the retry from the initial set in between only guards against verifying less
        continued: tuple[Attempt, list[np.ndarray], int] | None = None
        while True:
            attempt = self._check(backend, src, dst, controller, initial_set, t0, resume)
            if level:
                attempt.refinement = Refinement(
                    level,
                    _changed(base, backend.settings()),
                    *(() if resume is None else (resume.step, _pieces_after(attempt.sets, resume.step))),
                )
            if attempt.verified or self.simulator is None:
                return attempt
            prefix = verified_prefix(attempt, self.attempts, self.problem.initial_set)
            if prefix is None:
                return attempt
            # an attempt stopped by an invariant box cannot verify after its step: simulate up to it
            cap = attempt.step if attempt.invariant else self.cap(src)
            spread: list[np.ndarray] = []
            attempt.counterexample = self.simulator.check(
                attempt, prefix, cap, goal=self._goal_only(src, dst), spread=spread
            )
            if attempt.counterexample.explanation != LOOSE_SETS:
                return attempt
            if resume is not None:
                # the continuation from R_k failed on loose sets too: the same backend from the initial set, as a
                # refinement did before re-partitioning (so a refinement never verifies less than that)
                continued, resume = (attempt, spread, resume.step), None
                log.info(
                    "edge %s -> %s with %s: the continuation is loose too: retrying with %s from the initial set",
                    src,
                    dst,
                    controller,
                    _changed(base, backend.settings()),
                )
                continue
            tighter = backend.refined()
            if tighter is None:
                attempt.counterexample.refinement = f"backend {backend.name} has nothing tighter"
                return attempt
            base = base or backend.settings()
            factor = tighter.repartition_looseness()
            loose, loose_spread, after = continued or (attempt, spread, 0)
            k = cut_step(loose.sets, loose_spread, factor, loose.step, after) if factor > 0 else None
            resume = None if k is None else Resume(k, loose.sets.prefix(k))
            continued = None
            backend, level = tighter, level + 1
            log.info(
                "edge %s -> %s with %s: every simulated trajectory satisfies it, so the sets are loose: retrying with "
                "%s%s",
                src,
                dst,
                controller,
                _changed(base, backend.settings()),
                "" if k is None else f" from R_{k} (the first set {factor} times wider than the simulated states)",
            )

    def _refute(self, src: str, dst: str, controller: str, initial_set: ConvexSet, t0: int) -> Attempt | None:
        """The edge failed by a simulated trajectory that breaks the rule (then no horizon can verify it: every reach
        set would contain its state), found before any reach set; None when the refuter's samples all keep the rule."""
        if self.refuter is None:
            return None
        start = time.perf_counter()
        attempt = Attempt(src, dst, controller, Outcome.ENTERS_FORBIDDEN, 1, "", 0.0, 0.0, initial_set, t0)
        prefix = verified_prefix(attempt, self.attempts, self.problem.initial_set)
        if prefix is None:
            return None
        found = self.refuter.check(attempt, prefix, self.cap(src), arrivals_only=True, goal=self._goal_only(src, dst))
        if not found.found:
            return None
        assert found.kind is not None and found.step is not None  # a trajectory found: its outcome and step are set
        broke = (
            "leaves the workspace"
            if found.outside_workspace
            else (
                f"reads {describe([frozenset(found.symbol or ())])}, which moves the DFA to {self._named(found.dfa_state or '')}"
                if found.kind == Outcome.ENTERS_FORBIDDEN.value
                else f"is not inside the goal {describe(self.pruned.guard(src, dst))} by the cap"
            )
        )
        attempt.outcome = Outcome(found.kind)
        attempt.step = int(found.step)
        attempt.detail = (
            f"refuted by simulation before any reach set: a sampled trajectory {broke} at step {found.step}, "
            "so no horizon can verify this edge"
        )
        found.before_reach = True
        attempt.counterexample = found
        attempt.seconds = time.perf_counter() - start
        return self._record(attempt)

    def _check(
        self,
        backend: ReachBackend,
        src: str,
        dst: str,
        controller: str,
        initial_set: ConvexSet,
        t0: int,
        resume: Resume | None = None,
    ) -> Attempt:
        """One reach computation checked by the edge rule (with `resume`: its first sets replayed, the rest computed
        from the last of them)."""
        start = time.perf_counter()
        sets_ = EdgeSets(self.pruned.guard(src, src), self.pruned.guard(src, dst), self.pruned.guard(dst, dst))
        rule = EdgeRuleCheck(self.rule, sets_)
        cap = self.cap(src)
        sets = SetTrace(limit=self.keep_sets)
        clock = [0.0]
        outcome, step, detail, invariant = Outcome.GOAL_NOT_REACHED, cap, "", None
        watch = FixedPointCheck(
            self.fixed_point,
            uncached(backend),
            self.problem.system,
            self.controllers[controller],
            self.labeller,
            sets_.goal,
            t0,
        )
        try:
            for t, R in self._stream(
                backend,
                controller,
                initial_set,
                t0,
                cap,
                clock,
                f"edge {self.pruned.describe_edge(src, dst)} with {controller}",
                resume,
            ):
                sets.append(R)
                relations = self.labeller.relations(R)
                symbols = self.labeller.possible_symbols(R, relations)
                in_ws = self.labeller.inside_workspace(R)
                decision = rule.step(t, symbols, in_ws)
                if decision.verified:
                    entered = rule.first_goal_step
                    outcome, step = Outcome.VERIFIED, t
                    detail = f"R_{t} inside the goal {describe(sets_.goal)}" + (
                        f" (R_{entered} first may enter it; settled by step {t})" if entered is not None else ""
                    )
                    break
                if not decision.forbidden:
                    tick = time.perf_counter()
                    proof = watch.offer(t, R) if t < cap else None
                    clock[0] += time.perf_counter() - tick
                    if proof is None:
                        continue
                    step, invariant = t, proof
                    detail = (
                        f"R_{t} lies in the box {proof.box!r}, which the closed loop maps into itself and which reads "
                        f"no goal symbol {describe(sets_.goal)}: no horizon after {t} can verify the edge (stopped "
                        f"early; horizon cap {cap})"
                    )
                    break
                step, outcome = t, Outcome.ENTERS_FORBIDDEN
                if sets_.stay:
                    detail = self._forbidden(t, decision, relations, in_ws, symbols, src, dst)
                    break
                # no self-loop: R_1 must lie inside the goal; a symbol some goal symbol contains only misses it
                bad = excluded(decision.leaves_source, sets_.goal)
                detail = f"no self-loop at {self._named(src)}: R_1 must lie inside the goal {describe(sets_.goal)}; "
                if in_ws and symbols and not bad:
                    outcome = Outcome.GOAL_NOT_REACHED
                    detail += (
                        f"R_1 may read {describe(decision.leaves_source)}, which lacks a region the goal needs "
                        "(it touches none the goal excludes)"
                    )
                else:
                    detail += self._forbidden(
                        t, replace(decision, leaves_source=bad), relations, in_ws, symbols, src, dst
                    )
                break
            else:
                detail = f"no R_t (t <= {cap}) inside the goal {describe(sets_.goal)}; R_{cap} = {sets.last!r}"
        except ReachFailure as exc:
            outcome, step, detail = (
                Outcome.SOLVER_FAILED,
                len(sets) + 1,
                f"backend {backend.name} failed at step {len(sets) + 1}: {exc}",
            )
        return self._record(
            Attempt(
                src,
                dst,
                controller,
                outcome,
                step,
                detail,
                time.perf_counter() - start,
                clock[0],
                initial_set,
                t0,
                sets,
                invariant=invariant,
            )
        )

    def dwell(self, state: str, controller: str, initial_set: ConvexSet, t0: int, max_steps: int) -> Attempt:
        """Stay in `state` under `controller`: R_1..R_k, the longest run (k <= max_steps) inside X_{q->q}.

        The attempt is verified (edge state -> state, horizon k) when k >= 1.
        """
        start = time.perf_counter()
        stay = self.pruned.guard(state, state)
        sets = SetTrace(limit=self.keep_sets)
        clock = [0.0]
        outcome, detail = Outcome.VERIFIED, ""
        try:
            for t, R in self._stream(
                self.backend,
                controller,
                initial_set,
                t0,
                max_steps if stay else 0,
                clock,
                f"dwell in {state} with {controller}",
            ):
                relations = self.labeller.relations(R)
                symbols = self.labeller.possible_symbols(R, relations)
                in_ws = self.labeller.inside_workspace(R)
                if in_ws and symbols and symbols <= stay:
                    sets.append(R)
                    continue
                detail = f"leaves the stay set at step {t}: " + self._touches(relations, in_ws, symbols - stay)
                break
        except ReachFailure as exc:
            outcome, detail = (
                Outcome.SOLVER_FAILED,
                f"backend {self.backend.name} failed at step {len(sets) + 1}: {exc}",
            )
        if outcome is Outcome.VERIFIED and not sets:
            outcome = Outcome.ENTERS_FORBIDDEN
        kept = (
            f"R_1..R_{len(sets)} inside the stay set {describe(stay)}"
            if sets
            else f"no R_t inside the stay set {describe(stay)}"
        )
        detail = kept + (f"; {detail}" if detail else "")
        return self._record(
            Attempt(
                state,
                state,
                controller,
                outcome,
                len(sets) if sets else 1,
                detail,
                time.perf_counter() - start,
                clock[0],
                initial_set,
                t0,
                sets,
            )
        )

    def _stream(
        self,
        backend: ReachBackend,
        controller: str,
        initial_set: ConvexSet,
        t0: int,
        cap: int,
        clock: list[float],
        what: str,
        resume: Resume | None = None,
    ) -> Iterator[tuple[int, ConvexSet]]:
        """(t, R_t) for t = 1..cap from the backend; reach time accumulates in clock[0]; slow runs log progress.
        With `resume`, R_1..R_k are its sets and R_{k+1}, ... the backend's from R_k at time t0 + k."""
        done = 0
        if resume is not None:
            for done, R in resume.sets.items():
                if done > cap:
                    return
                yield done, R
            initial_set, t0 = resume.sets.last, t0 + done
        self.reach_calls += 1
        iterator = backend.reach(self.problem.system, self.controllers[controller], initial_set, t0)
        start = last_report = time.perf_counter()
        try:
            for t in range(done + 1, cap + 1):
                tick = time.perf_counter()
                try:
                    R = next(iterator)
                except StopIteration:
                    raise ReachFailure(f"the backend stopped before step {t}") from None
                finally:
                    clock[0] += time.perf_counter() - tick
                now = time.perf_counter()
                if now - last_report >= self.progress_s:
                    log.info("%s: R_%d of at most %d after %.0f s (%s)", what, t, cap, now - start, backend.name)
                    last_report = now
                yield t, R
        finally:
            close = getattr(iterator, "close", None)
            if close:
                close()

    def _record(self, attempt: Attempt) -> Attempt:
        """Keep a finished attempt: its reach time joins the run's total, and the log says how it ended."""
        self.reach_seconds += attempt.reach_seconds
        self.attempts.append(attempt)
        log.info(
            "%s %s with %s: %s at step %d (%.2f s)",
            "dwell" if attempt.src == attempt.dst else "edge",
            self.pruned.describe_edge(attempt.src, attempt.dst),
            attempt.controller,
            attempt.outcome.value,
            attempt.step,
            attempt.seconds,
        )
        return attempt

    def _forbidden(
        self,
        t: int,
        decision: StepDecision,
        relations: Mapping[str, Relation],
        in_ws: bool,
        symbols: set[Symbol],
        src: str,
        dst: str,
    ) -> str:
        """Why R_t breaks the rule: the symbols it may read, the step and the DFA state each would leave."""
        parts = []
        if decision.leaves_source:
            parts.append(
                f"R_{t} may read {describe(decision.leaves_source)}, which moves the DFA out of {self._named(src)}"
                f"{self._into(src, decision.leaves_source)}: " + self._touches(relations, True, decision.leaves_source)
            )
        if decision.leaves_target:
            parts.append(
                f"R_{t} may read {describe(decision.leaves_target)} after an early entry into {self._named(dst)}, "
                f"which moves the DFA out of it{self._into(dst, decision.leaves_target)}"
            )
        if decision.partly_in_goal and self.rule is EdgeRule.STRICT:
            parts.append(f"R_{t} is only partly inside the goal")
        if not in_ws:
            parts.append(f"R_{t} leaves the workspace")
        if not symbols:
            parts.append(f"R_{t} has no feasible symbol")
        return "; ".join(parts)

    def _named(self, q: str) -> str:
        """State q in a reason: its number and meaning, "3 (rejecting sink)"."""
        return state_text(q, self.pruned.state_names)

    def _into(self, q: str, symbols: set[Symbol] | frozenset[Symbol]) -> str:
        """Where `symbols` move the DFA from q (" into 3 (rejecting sink)"); empty when no feasible edge reads them."""
        dsts = [d for d in self.pruned.dfa.states if d != q and self.pruned.guard(q, d) & symbols]
        return " into " + " or ".join(map(self._named, dsts)) if dsts else ""

    @staticmethod
    def _touches(relations: Mapping[str, Relation], in_ws: bool, bad: set[Symbol] | frozenset[Symbol]) -> str:
        """The regions of the bad symbols ('(inside)' when the set surely is), or what else is wrong."""
        touched = sorted({a for s in bad for a in s})
        parts = []
        if touched:
            parts.append(
                "touches " + ", ".join(f"{a} (inside)" if relations[a] is Relation.INSIDE else a for a in touched)
            )
        if frozenset() in bad:
            parts.append("may be outside every region, which this edge forbids")
        if not in_ws:
            parts.append("leaves the workspace")
        return "; ".join(parts) or "no feasible symbol"


@dataclass(frozen=True)
class Resume:
    """Where a refined attempt continues a loose one: R_1..R_step of it (a complete trace), the rest from R_step."""

    step: int
    sets: SetTrace


def _pieces_after(sets: SetTrace, k: int) -> int | None:
    """How many pieces the backend cut R_k into: those of R_{k+1}, when the attempt got that far and kept it."""
    R = sets.at(k + 1)
    return None if R is None else pieces(R)


def _changed(base: Mapping[str, object], now: Mapping[str, object]) -> dict[str, object]:
    """The settings of `now` that differ from `base`."""
    return {k: v for k, v in now.items() if base.get(k) != v}


def describe(symbols: Sequence[Symbol] | frozenset[Symbol]) -> str:
    """A guard set as the symbols that enable it, e.g. "{l1} | {}"; "nothing" when empty."""
    return " | ".join(sorted("{" + ",".join(sorted(s)) + "}" for s in symbols)) if symbols else "nothing"
