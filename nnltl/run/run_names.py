"""How a tracked run is named and described, so that a tracking UI's runs table (which shows a run's name and
little else by default) tells runs apart and shows their verdict and formula.

A run's name puts what differs between runs first: at its end its verdict (`✓`, `✗` and why not,
`! error`), then its command-line overrides (a sweep job's swept values), its formula, the composition and reach
backend, and last the experiment name: `✓ · horizon_cap=20 · F l2 & (!l2 U l1) · time · lp · paper_example`.
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, OmegaConf

from nnltl.compose.counterexample import LOOSE_SETS, NO_COMMON_SWITCHING_TIME, REAL_FAILURE
from nnltl.compose.record import RunRecord, Verdict
from nnltl.run.results import format_summary

SEP = " \u00b7 "  # " · "
# Overrides that say how a run runs, not which problem it solves: left out of its name (they are in its params).
NOT_IN_RUN_NAME = (
    "experiment",
    "sweep",
    "hydra",
    "tracking",
    "plots",
    "validation",
    "counterexample",
    "cache",
    "blas_threads",
    "progress_s",
    "debug",
    "paths",
)
CHOICES = ("composition", "reach")  # the config groups a name always shows (their value: "time", "lp")
MAX_NAME = 250  # characters of a run name that MLflow's database stores (runs.name: String(250))


def run_name(cfg: DictConfig) -> str:
    """The name a run is opened with: its overrides (a key by its last part, a config group by its option), its
    formula, its composition and reach backend, its experiment name."""
    choices = _choices()
    overrides = _overrides()
    keys = [key for key, _ in overrides]
    lasts = [key.rpartition(".")[2] for key in keys]
    parts = []
    for key, value in overrides:
        last = key.rpartition(".")[2]
        parts.append(value if key in choices else f"{last if lasts.count(last) == 1 else key}={value}")
    formula = OmegaConf.select(cfg, "spec.formula", default=None)
    if formula is not None and "spec.formula" not in keys:
        parts.append(str(formula))
    parts += [str(choices[group]) for group in CHOICES if group in choices and group not in keys]
    return _fit(SEP.join([*parts, str(cfg.get("name", "run"))]))


def sweep_name(config: DictConfig) -> str:
    """A sweep's parent run: `sweep` with its +sweep= config, its overrides, the experiment name
    (`sweep case1_grid · case1`, `sweep · center=[0,0],[0.4,0.2] · horizon_cap=2,20 · paper_example`)."""
    chosen = OmegaConf.select(config, "hydra.runtime.choices.sweep", default=None)
    parts = [f"{key.rpartition('.')[2]}={value}" for key, value in _named(config.hydra.overrides.task)]
    return _fit(SEP.join(["sweep" + (f" {chosen}" if chosen else ""), *parts, str(config.get("name", "run"))]))


def swept_name(name: str, verified: int, jobs: int) -> str:
    """A sweep's name at its end, with how many of its jobs were verified: `sweep case1_grid: 12/16 verified · case1`."""
    head, _, rest = name.partition(SEP)
    return _fit(SEP.join([f"{head}: {verified}/{jobs} verified", rest]))


def closing_tags(name: str, record: RunRecord) -> dict[str, str]:
    """Tags set at a run's end: the verdict, the name with the verdict first, and the run's description (the
    printed summary, shown on the run's page)."""
    lead = verdict_label(record)
    return {
        "verdict": record.verdict.value,
        "mlflow.runName": _fit(SEP.join([lead, name])),
        "mlflow.note.content": f"**{lead}** ({record.verdict.value})\n\n```\n{format_summary(record)}\n```\n",
    }


def verdict_label(record: RunRecord) -> str:
    """`✓` (verified), `✗ <why not>` (`✗ real failure`, `✗ conservatism`, ...: outcome) or `! error`: short, since
    a runs table shows only a name's first 25 or so characters."""
    return {Verdict.VERIFIED: "\u2713", Verdict.ERROR: "! error"}.get(record.verdict, f"\u2717 {outcome(record)}")


def closing_params(record: RunRecord) -> dict[str, str]:
    """Params logged at a run's end: `verdict`, `why` (outcome) and, once decided, `decided_by` (the kind of the
    composition that decided: under composition=auto, time or event), columns to show, sort and filter by."""
    decided = {"decided_by": record.composition} if record.composition else {}
    return {"verdict": record.verdict.value, "why": outcome(record), **decided}


def outcome(record: RunRecord) -> str:
    """verified; for not_verified the weakest reason among the failed edges: conservatism (some edge
    failed only by the reach sets' looseness, even after refinement), no common H (every simulated
    trajectory satisfied an edge, but at no common switching step), real failure (every failed edge has a
    violating trajectory), undecided (no simulation answered: an event-triggered search simulates no
    counterexample); else the verdict (error)."""
    if record.verdict is not Verdict.NOT_VERIFIED:
        return record.verdict.value
    explanations = {
        a.counterexample.explanation
        for a in record.attempts
        if not a.verified and not a.dwell and a.counterexample is not None
    }
    for explanation, name in (
        (LOOSE_SETS, "conservatism"),
        (NO_COMMON_SWITCHING_TIME, "no common H"),
        (REAL_FAILURE, "real failure"),
    ):
        if explanation in explanations:
            return name
    return "undecided"


def _overrides() -> list[tuple[str, str]]:
    """This run's command-line overrides (key, value), NOT_IN_RUN_NAME aside; none outside a Hydra run."""
    from hydra.core.hydra_config import HydraConfig

    return _named(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []


def _named(lines: Any) -> list[tuple[str, str]]:
    """Override lines as (key, value), NOT_IN_RUN_NAME aside."""
    out = []
    for line in lines:
        key, _, value = str(line).partition("=")
        key = key.lstrip("+~")
        if key.split(".")[0].split("/")[0] not in NOT_IN_RUN_NAME:
            out.append((key, _unquote(value)))
    return out


def _choices() -> dict[str, Any]:
    """The option each config group was given ({"composition": "time", ...}); none outside a Hydra run."""
    from hydra.core.hydra_config import HydraConfig

    return dict(HydraConfig.get().runtime.choices) if HydraConfig.initialized() else {}


def _fit(name: str) -> str:
    """The name, cut to MAX_NAME characters (its end replaced by "…") when longer."""
    return name if len(name) <= MAX_NAME else name[: MAX_NAME - 1] + "\u2026"


def _unquote(value: str) -> str:
    """An override value without the quotes the command line needed ('F l1' -> F l1)."""
    return value[1:-1] if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"" else value
