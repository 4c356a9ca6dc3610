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


def no_counterexample_reason(attempt: dict[str, Any]) -> str:
    """Why a failed attempt without a real counterexample failed: no common switching time, the solver or loose sets."""
    cex = attempt["counterexample"]
    if cex.get("explanation") == "no_common_switching_time":
        late, early = cex["latest_arrival"], cex["earliest_departure"]
        return (f"every one satisfies the sub-task at some step, but no single switching time H suits them all (rule "
                f"{cex['rule']}): x0 = {_rounded(late['x0'])} arrives only at step {late['arrives']}, while x0 = "
                f"{_rounded(early['x0'])} arrives at step {early['arrives']} and stays only until step {early['stays_until']}; "
                "not even the exact reach sets can verify this edge")
    if attempt["outcome"] == "solver_failed":
        return "the backend could not decide"
    steps = cex.get("switching_steps")
    where = f" (every one satisfies it with H in {steps['first']}..{steps['last']})" if steps else ""
    return f"the reach sets are too loose{where}" + (f"; {cex['refinement']}" if cex.get("refinement") else "")


def _distinct_failures(attempts: list[dict[str, Any]]) -> list[tuple[dict[str, Any], list[int]]]:
    """Failed attempts, each distinct failure once (same edge, controller, outcome, step and detail),
    with the start steps t0 of its repetitions (an exhaustive search retries an edge after each dwell)."""
    groups: dict[tuple, tuple[dict[str, Any], list[int]]] = {}
    for a in attempts:
        if a["outcome"] != "verified":
            key = (where(a), a["controller"], a["outcome"], a["step"], a["detail"], bool(a.get("refinement")))
            groups.setdefault(key, (a, []))[1].append(a.get("t0", a.get("from_step", 0)))
    return list(groups.values())


def where(attempt: dict[str, Any], names: Mapping[str, str] | None = None) -> str:
    """The DFA edge of a time-triggered attempt ("1 start -> 2 after l1" with the states' `names`, else "1 -> 2"),
    or the DFA state of an event-triggered one."""
    names = names or {}
    if "from" in attempt:
        return edge_text(attempt["from"], attempt["to"], names)
    return f"in state {state_text(attempt['state'], names)}"


def state_names(summary: dict[str, Any]) -> dict[str, str]:
    """result.json's dfa.state_names: what each DFA state means (empty for a summary without them)."""
    return (summary.get("dfa") or {}).get("state_names") or {}


def is_dwell(attempt: dict[str, Any]) -> bool:
    """True for a time-triggered attempt that stays in its DFA state (an exhaustive search's dwell)."""
    return "from" in attempt and attempt["from"] == attempt["to"]


def strategy_brief(strategy: Any) -> str:
    """A strategy of result.json in a few words, for either composition: "xi1 x3, xi2 x2" (time) or
    "mode 1: xi1, 2: xi2" (event); "" when there is none."""
    if isinstance(strategy, dict):
        return "mode " + ", ".join(f"{q}: {c}" for q, c in strategy["mode"].items())
    return ", ".join(f"{s['controller']} x{s['horizon']}" for s in strategy or [])


def _steps(starts: list[int]) -> str:
    shown = sorted(set(starts))
    return ", ".join(map(str, shown[:8])) + (", ..." if len(shown) > 8 else "")


def _rounded(x: list[float]) -> list[float]:
    return [round(v, 3) for v in x]


def not_verified_reasons(summary: dict[str, Any]) -> list[str]:
    """Why a not-verified search found no strategy beyond its failed attempts: the edges it skipped, each with its
    reason, the caps it hit, and when it attempted no edge at all, that it did not."""
    search, names = summary.get("search") or {}, state_names(summary)
    lines = [f"{edge_text(e['from'], e['to'], names)}: skipped: {e['reason']}" for e in search.get("skipped_edges", [])]
    caps = (["depth cap " + str(search.get("tree_depth_cap"))] if search.get("depth_cap_hit") else []) + [
        f"{cap} cap" for cap in search.get("caps_hit", [])]
    if caps:
        lines.append(f"the search stopped at its {', '.join(caps)}")
    if not summary.get("attempts"):
        root = (summary.get("dfa") or {}).get("search_root")
        lines.append("no edge was attempted" + ("" if lines else f": the search found no DFA edge from state "
                                                               f"{state_text(root, names)} worth verifying"))
    return lines


def format_summary(summary: dict[str, Any]) -> str:
    """A few readable lines: verdict, strategy, failed attempts, validation, time; DFA states with their meanings."""
    names = state_names(summary)
    rule = f", edge rule {summary['edge_rule']}" if summary.get("edge_rule") else ""
    lines = [f"verdict: {summary['verdict'].upper()}  ({summary.get('formula', '')}{rule})"]
    if summary.get("error"):
        lines.append(f"error: {summary['error']}")
    if isinstance(summary.get("strategy"), dict):  # event-triggered: a controller per DFA state
        mode = ", ".join(f"{state_text(q, names)}: {c}" for q, c in summary["strategy"]["mode"].items())
        lines.append(f"strategy (event-triggered mode map): {mode}; every run done by step {summary['total_horizon']}")
    elif summary.get("strategy"):
        steps = ", ".join(f"{s['controller']} x{s['horizon']} ({edge_text(s['from'], s['to'], names)})" + (f" with {s['refinement']['settings']}" if s.get("refinement") else "")
                          for s in summary["strategy"])
        lines.append(f"strategy: {steps}; total horizon {summary['total_horizon']}")
    for a, starts in _distinct_failures(summary.get("attempts", [])):
        retry = f" (refined: {a['refinement']['settings']})" if a.get("refinement") else ""
        times = f" [{len(starts)} times, from steps {_steps(starts)}]" if len(starts) > 1 else ""
        lines.append(f"  {where(a, names)} with {a['controller']}{retry}: {a['outcome']} at step {a['step']}{times}: {a['detail']}")
        cex = a.get("counterexample")
        if cex and cex["found"]:
            lines.append(f"    real failure: {cex['enters_forbidden'] + cex['goal_not_reached']} of {cex['samples']} simulated "
                         f"trajectories break it, e.g. from x0 = {_rounded(cex['x0'])} ({cex['kind']} at step {cex['step']}"
                         + (f", reading {symbol_name(cex['symbol'])} -> {state_label(cex['dfa_state'], names)}"
                            if cex.get("dfa_state") is not None else "")
                         + (", outside the workspace)" if cex.get("outside_workspace") else ")"))
        elif cex:
            lines.append(f"    no counterexample among {cex['samples']} simulated trajectories: {no_counterexample_reason(a)}")
    if summary["verdict"] == "not_verified":
        lines += [f"  {line}" for line in not_verified_reasons(summary)]
    v = summary.get("validation")
    if v and "rejected_words" in v:
        lines.append(f"validation: {v['samples']} samples, {v['rejected_words']} rejected words, "
                     f"{v['outside_reach_sets']} states outside reach sets, {v['left_workspace']} outside the workspace")
    elif v:
        lines.append(f"validation (supervisor): {v['samples']} samples, {v['done']} reach a good prefix, {v['rejected']} rejected, "
                     f"{v['left_workspace']} outside the workspace, {v['horizon_cap']} at the cap, {v['outside_tube']} outside the tube")
    t = summary.get("timings", {})
    if t:
        lines.append("time: " + ", ".join(f"{k} {v:.3f}s" for k, v in t.items()))
    return "\n".join(lines)
