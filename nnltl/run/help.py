"""`python -m nnltl --help`: what the tool does, the experiments and stage choices in conf/, the common keys."""

from __future__ import annotations

from pathlib import Path

STAGES = ("reach", "search", "composition", "dfa", "tracking")
KEYS = [
    ("spec.formula", "the task: an LTLf formula over the region names, e.g. 'spec.formula=\"F l1 & (!l2 U l1)\"'"),
    (
        "spec.initial_set",
        "X0; replace it whole with '~spec.initial_set' '+spec.initial_set={type: box, lo: [..], hi: [..]}'",
    ),
    ("spec.regions.NAME", "{lo: [..], hi: [..]} boxes over spec.region_dims"),
    ("controllers.xiN", "a controller's ONNX or .pt file (region lN uses xiN)"),
    ("verify.rule", "edge rule: settle (default) or strict (the paper's)"),
    ("horizon_cap", "largest horizon of one edge (at most 10000)"),
    ("seed", "seeds the search and the simulations"),
    ("validation.samples", "Monte-Carlo samples after a verified verdict (default 10000)"),
    ("counterexample.samples", "simulated trajectories per failed edge (0: off; refinement needs them)"),
    (
        "counterexample.first",
        "trajectories simulated per edge before its reach sets: one that breaks the edge fails it (0: off)",
    ),
    ("plots.enabled", "figures under <run dir>/plots"),
    (
        "plots.axis_names",
        "the figures' names of the state dimensions, e.g. 'plots.axis_names=[x,y]' (also colour_map, dpi, panel_size)",
    ),
    (
        "tracking.service_idle_s",
        "seconds the background MLflow tracking service that later runs share stays up idle (0: none)",
    ),
]


def _summary(path: Path) -> str:
    """The first comment line of a YAML file that is not a Hydra directive."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#") and not line.startswith("# @"):
            return line.lstrip("# ").strip()
    return ""


def help_text(conf_dir: Path) -> str:
    lines = [
        "nnltl: verified compositions of neural-network controllers for temporal-logic tasks.",
        "",
        "Given a linear system, trained ReLU controllers (one per region), a set of initial states X0 and an",
        "LTLf task over the regions, nnltl searches for a composition of the controllers that satisfies the",
        "task for EVERY state of X0, proves it with reachable sets and checks it by Monte-Carlo simulation;",
        "or says which sub-task failed and why (a real counterexample, or only loose sets).",
        "",
        "usage: python -m nnltl +experiment=NAME [key=value ...]      one run (note the + before experiment)",
        "       python -m nnltl -m +experiment=NAME key=a,b,c ...     a sweep (Hydra multirun)",
        "",
        "experiments (+experiment=NAME; without one, the paper example runs):",
    ]
    for path in sorted((conf_dir / "experiment").glob("*.yaml")):
        lines.append(f"  {path.stem:<22} {_summary(path)}")
    lines += ["", "stages (NAME=choice):"]
    for stage in STAGES:
        for path in sorted((conf_dir / stage).glob("*.yaml")):
            lines.append(f"  {stage + '=' + path.stem:<22} {_summary(path).rstrip(',')}")
    lines += ["", "common keys:"] + [f"  {key:<24} {text}" for key, text in KEYS]
    lines += [
        "",
        "example:",
        "  python -m nnltl +experiment=case1 reach=lp search=exhaustive tracking=none",
        "",
        "Results: <run dir>/result.json (docs/results.md); semantics: docs/semantics.md;",
        "Hydra's own help: --hydra-help; the whole composed config: --cfg job.",
    ]
    return "\n".join(lines)
