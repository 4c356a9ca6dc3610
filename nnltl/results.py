"""result.json, the printed summary, and the versions record."""

from __future__ import annotations

import json
import platform
import shutil
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any


@lru_cache(maxsize=1)
def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("nnltl", "numpy", "torch", "hydra-core", "omegaconf", "ltlf2dfa", "cvxpy", "clarabel", "osqp"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    mona = shutil.which("mona")
    if mona:
        try:
            head = subprocess.run([mona, "-v"], capture_output=True, text=True, timeout=5).stdout.strip().splitlines()
            out["mona"] = head[0] if head else "unknown"
        except (OSError, subprocess.TimeoutExpired):
            out["mona"] = "unknown"
    return out


def write_result(run_dir: Path, summary: dict[str, Any]) -> Path:
    path = Path(run_dir) / "result.json"
    path.write_text(json.dumps(summary, indent=2, default=str) + "\n", encoding="utf-8")
    return path


def no_counterexample_reason(attempt: dict[str, Any]) -> str:
    """Why a failed attempt without a counterexample failed: a limit of the rule, the solver or loose sets."""
    cex = attempt["counterexample"]
    if cex.get("one_switching_time_possible") is False:
        steps = cex["goal_steps"]
        return (f"all satisfy the sub-task, but they reach the goal at steps {steps['first']}..{steps['last']}: no single switching "
                "time H fits them, so not even the exact reach sets can verify this edge (DESIGN.md §1: one switching time per edge)")
    return "the backend could not decide" if attempt["outcome"] == "solver_failed" else "the reach sets may be too loose"


def format_summary(summary: dict[str, Any]) -> str:
    """A few readable lines: verdict, strategy, failed attempts, validation, time."""
    lines = [f"verdict: {summary['verdict'].upper()}  ({summary.get('formula', '')})"]
    if summary.get("error"):
        lines.append(f"error: {summary['error']}")
    if summary.get("strategy"):
        steps = ", ".join(f"{s['controller']} x{s['horizon']} ({s['from']}->{s['to']})" for s in summary["strategy"])
        lines.append(f"strategy: {steps}; total horizon {summary['total_horizon']}")
    for a in summary.get("attempts", []):
        if a["outcome"] != "verified":
            lines.append(f"  {a['from']}->{a['to']} with {a['controller']}: {a['outcome']} at step {a['step']}: {a['detail']}")
            cex = a.get("counterexample")
            if cex and cex["found"]:
                lines.append(f"    real failure: {cex['enters_forbidden'] + cex['goal_not_reached']} of {cex['samples']} simulated "
                             f"trajectories break it, e.g. from x0 = {[round(v, 3) for v in cex['x0']]} ({cex['kind']} at step {cex['step']}"
                             + (", outside the workspace)" if cex.get("outside_workspace") else ")"))
            elif cex:
                lines.append(f"    no counterexample among {cex['samples']} simulated trajectories: {no_counterexample_reason(a)}")
    v = summary.get("validation")
    if v:
        lines.append(f"validation: {v['samples']} samples, {v['rejected_words']} rejected words, "
                     f"{v['outside_reach_sets']} states outside reach sets, {v['left_workspace']} outside the workspace")
    t = summary.get("timings", {})
    if t:
        lines.append("time: " + ", ".join(f"{k} {v:.3f}s" for k, v in t.items()))
    return "\n".join(lines)
