"""result.json, the printed summary, and the versions record."""

from __future__ import annotations

import contextlib
import json
import os
import platform
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from nnltl.compose.composition import ModeAttempt
from nnltl.compose.counterexample import NO_COMMON_SWITCHING_TIME
from nnltl.compose.record import RunRecord, Verdict
from nnltl.compose.verdict import Attempt, Outcome
from nnltl.config.environment import distribution_version
from nnltl.problem.automaton import edge_text, state_label, state_text, symbol_name
from nnltl.stage import stage_class

CORE_REQUIRES = ("nnltl", "numpy", "scipy", "highspy", "cvxpy", "clarabel", "torch", "hydra-core", "omegaconf")
STAGE_GROUPS = ("system", "dfa", "reach", "search", "composition", "tracking")  # config groups that name a _target_


def stage_versions(stage: Any) -> dict[str, str]:
    """What one stage class declares (nnltl.stage.Stage): each distribution in its `requires`, then its
    `tool_versions()` (external programs, e.g. MONA); nothing for a target that is no stage class (a system factory)."""
    declared = stage_class(stage)
    if declared is None:
        return {}
    return {**{name: distribution_version(name) for name in declared.requires}, **declared.tool_versions()}


def versions(cfg: DictConfig | None = None) -> dict[str, str]:
    """result.json's `versions`: Python, the core's packages, and those the stages of `cfg` declare.

    A stage is the object a group's `_target_` names (STAGE_GROUPS); what it declares is read from
    the class, so nothing is instantiated here.
    """
    out = {"python": platform.python_version(), **{name: distribution_version(name) for name in CORE_REQUIRES}}
    if cfg is not None:
        from hydra.utils import get_object

        for group in STAGE_GROUPS:
            target = OmegaConf.select(cfg, f"{group}._target_")
            if target:
                out.update(stage_versions(get_object(str(target))))
    return out


def write_result(run_dir: Path, summary: dict[str, Any]) -> Path:
    """result.json, whole or not at all: written to a temporary file in run_dir, then renamed over the old one.

    An OSError (a full disk, a folder that cannot be written) leaves no partial file, and no result.json
    of an earlier run in the same folder either: whatever result.json is there is this run's."""
    path = Path(run_dir) / "result.json"
    tmp = path.with_name(f".result.json.{os.getpid()}.tmp")
    data = (json.dumps(summary, indent=2, default=str) + "\n").encode("utf-8")
    try:
        with open(tmp, "wb") as fh:  # mode 0666 less the umask, as a plain write gives
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError:
        for stale in (tmp, path):
            with contextlib.suppress(OSError):
                stale.unlink(missing_ok=True)
        raise
    return path


def no_counterexample_reason(attempt: Attempt | ModeAttempt) -> str:
    """Why a failed attempt without a real counterexample failed: no common switching time, the solver or loose sets."""
    cex = attempt.counterexample
    if cex is None:
        raise ValueError(f"attempt {attempt.where({})} has no simulation to explain it")
    if cex.explanation == NO_COMMON_SWITCHING_TIME:
        late, early = cex.latest_arrival, cex.earliest_departure
        assert late is not None and early is not None  # recorded with this explanation
        return (
            f"every one satisfies the sub-task at some step, but no single switching time H suits them all (rule "
            f"{cex.rule}): x0 = {_rounded(late['x0'])} arrives only at step {late['arrives']}, while x0 = "
            f"{_rounded(early['x0'])} arrives at step {early['arrives']} and stays only until step {early['stays_until']}; "
            "not even the exact reach sets can verify this edge"
        )
    if attempt.outcome is Outcome.SOLVER_FAILED:
        return "the backend could not decide"
    steps = cex.switching_steps
    where = f" (every one satisfies it with H in {steps['first']}..{steps['last']})" if steps else ""
    return f"the reach sets are too loose{where}" + (f"; {cex.refinement}" if cex.refinement else "")


def _distinct_failures(
    attempts: list[Attempt | ModeAttempt], names: Mapping[str, str]
) -> list[tuple[Attempt | ModeAttempt, list[int]]]:
    """Failed attempts, each distinct failure once (same edge, controller, outcome, step and detail),
    with the start steps of its repetitions (an exhaustive search retries an edge after each dwell)."""
    groups: dict[tuple[object, ...], tuple[Attempt | ModeAttempt, list[int]]] = {}
    for a in attempts:
        if not a.verified:
            key = (a.where(names), a.controller, a.outcome, a.step, a.detail, a.refinement is not None)
            groups.setdefault(key, (a, []))[1].append(a.start_step)
    return list(groups.values())


def state_names(record: RunRecord) -> dict[str, str]:
    """result.json's dfa.state_names: what each DFA state means (empty for a record without a DFA)."""
    return dict(record.dfa.state_names) if record.dfa is not None else {}


def strategy_brief(record: RunRecord) -> str:
    """A record's strategy in a few words ("xi1 x3, xi2 x2", "mode 1: xi1, 2: xi2"); "" when there is none."""
    return record.strategy.brief() if record.strategy is not None else ""


def _steps(starts: list[int]) -> str:
    shown = sorted(set(starts))
    return ", ".join(map(str, shown[:8])) + (", ..." if len(shown) > 8 else "")


def _rounded(x: list[float]) -> list[float]:
    return [round(v, 3) for v in x]


def not_verified_reasons(record: RunRecord) -> list[str]:
    """Why a not-verified search found no strategy beyond its failed attempts: the edges it skipped, each with its
    reason, its most informative failure (an event search's `failure`), the caps it hit, and when it attempted no
    edge at all, that it did not."""
    search, names = record.search, state_names(record)
    lines = [f"{edge_text(e['from'], e['to'], names)}: skipped: {e['reason']}" for e in search.get("skipped_edges", [])]
    failure = search.get("failure")
    if failure:  # an event search's most informative failure (docs/event.md)
        lines.append(f"failure: {failure['detail']}")
    caps = [f"{cap} cap" + (f" {search[cap]}" if cap in search else "") for cap in search.get("caps_hit", [])]
    if caps:
        lines.append(f"the search stopped at its {', '.join(caps)}")
    if not record.attempts and record.dfa is not None:  # (a record without a verdict has no DFA, nor this reason)
        root = record.dfa.search_root
        lines.append(
            "no edge was attempted"
            + ("" if lines else f": the search found no DFA edge from state {state_text(root, names)} worth verifying")
        )
    return lines


def composition_line(entry: dict[str, Any]) -> str:
    """One composition tried by composition=auto: `composition time: not verified (12 reach calls, 3.1s): why`."""
    costs = [f"{entry['reach_calls']} reach calls"] if "reach_calls" in entry else []
    costs += [f"{entry['seconds']:.1f}s"] if "seconds" in entry else []
    head = f"composition {entry['kind']}: {str(entry['verdict']).replace('_', ' ')}"
    head += f" ({', '.join(costs)})" if costs else ""
    head += " [decides]" if entry.get("deciding") else ""
    return f"  {head}" + (f": {entry['reason']}" if entry.get("reason") else "")


def format_summary(record: RunRecord) -> str:
    """A few readable lines: verdict, strategy, failed attempts, validation, time; DFA states with their meanings."""
    names = state_names(record)
    rule = f", edge rule {record.edge_rule}" if record.edge_rule else ""
    several = len(record.compositions) > 1 or "reach_calls_all" in record.search  # composition=auto's own key
    by = f", {record.composition} composition" if several else ""
    lines = [f"verdict: {record.verdict.value.upper()}  ({record.formula or ''}{rule}{by})"]
    if record.error:
        lines.append(f"error: {record.error}")
    if several:
        lines += [composition_line(c) for c in record.compositions]
    if record.strategy is not None:
        lines.append(record.strategy.summary(names))
    for a, starts in _distinct_failures(record.attempts, names):
        retry = f" (refined: {a.refinement.text()})" if a.refinement else ""
        times = f" [{len(starts)} times, from steps {_steps(starts)}]" if len(starts) > 1 else ""
        lines.append(
            f"  {a.where(names)} with {a.controller}{retry}: {a.outcome.value} at step {a.step}{times}: {a.detail}"
        )
        cex = a.counterexample
        if cex and cex.found:
            lines.append(
                f"    real failure: {cex.enters_forbidden + cex.goal_not_reached} of {cex.samples} simulated "
                f"trajectories break it, e.g. from x0 = {_rounded(cex.x0 or [])} ({cex.kind} at step {cex.step}"
                + (
                    f", reading {symbol_name(frozenset(cex.symbol or ()))} -> {state_label(cex.dfa_state, names)}"
                    if cex.dfa_state is not None
                    else ""
                )
                + (", outside the workspace)" if cex.outside_workspace else ")")
            )
        elif cex:
            lines.append(
                f"    no counterexample among {cex.samples} simulated trajectories: {no_counterexample_reason(a)}"
            )
    if record.verdict is Verdict.NOT_VERIFIED:
        lines += [f"  {line}" for line in not_verified_reasons(record)]
    if record.validation is not None:
        lines.append(record.validation.summary())
    if record.timings:
        lines.append("time: " + ", ".join(f"{k} {v:.3f}s" for k, v in record.timings.items()))
    return "\n".join(lines)
