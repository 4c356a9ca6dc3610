"""One verification run: config -> stages -> DFA -> search -> validation -> result."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from nnltl.checks import fits_in_memory, flag, integer, number
from nnltl.compose.composition import (
    Composition,
    CompositionOutcome,
    Interrupted,
    Report,
    RunContext,
    Strategy,
    random_stream,
)
from nnltl.compose.record import DFAInfo, RunRecord, Verdict
from nnltl.compose.verify import describe
from nnltl.config.nodes import plain_dict
from nnltl.config.stages import instantiate_stage, load_controllers, resolve_path
from nnltl.errors import ConfigError, SpecError
from nnltl.problem.automaton import DFABuilder, PrunedDFA, TaskAutomaton, build_dfa, state_text, symbol_name
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem, check_compatible
from nnltl.problem.problem import Problem
from nnltl.problem.regions import spec_labeller
from nnltl.reach.backend import ReachBackend
from nnltl.reach.cache import CachedReach
from nnltl.reach.fixed_point import FixedPointSettings
from nnltl.run.results import versions
from nnltl.sets import make_set

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    """A finished run's live objects (sets included), for the record and the figures."""

    problem: Problem
    automaton: TaskAutomaton
    composition: Composition
    outcome: CompositionOutcome
    validation: Report | None = None
    timings: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    versions: dict[str, str] = field(default_factory=dict)  # Python, the core's packages and those the stages declare

    @property
    def verified(self) -> bool:
        return self.outcome.verified

    @property
    def strategy(self) -> Strategy | None:
        return self.outcome.strategy

    @property
    def attempts(self) -> list[Any]:
        return self.outcome.attempts

    @property
    def verdict(self) -> Verdict:
        if self.verified and self.validation is not None and not self.validation.clean:
            return Verdict.ERROR
        return Verdict.VERIFIED if self.verified else Verdict.NOT_VERIFIED


def build_problem(cfg: DictConfig) -> Problem:
    system = instantiate_stage(cfg.system, "system")
    if not isinstance(system, LinearSystem):
        raise ConfigError("the system config must build an nnltl.problem.plant.LinearSystem")
    controllers = load_controllers(cfg.controllers)
    check_compatible(system, [(n, c.in_dim, c.out_dim) for n, c in controllers.items()])
    spec = cfg.spec
    if "formula" not in spec or spec.formula is None:
        raise SpecError("spec.formula is missing")
    labeller = spec_labeller(plain_dict(spec, "spec", SpecError), system.n_states)
    if spec.get("initial_set") is None:
        raise SpecError("spec.initial_set is missing")
    initial_spec = plain_dict(spec.initial_set, "spec.initial_set", SpecError)
    try:
        initial_set = make_set(initial_spec)
    except SpecError as exc:
        hint = "; to write a set in another form, replace it whole: '~spec.initial_set' '+spec.initial_set={...}'"
        raise SpecError(f"spec.initial_set: {exc}" + (hint if "has no key" in str(exc) else "")) from None
    if initial_set.dim != system.n_states:
        raise SpecError(f"spec.initial_set has dimension {initial_set.dim}, the system has {system.n_states} states")
    controller_of = (
        {r: str(c) for r, c in plain_dict(spec.controller_of, "spec.controller_of", SpecError).items()}
        if spec.get("controller_of")
        else {}
    )
    unknown = [r for r in controller_of if r not in labeller.names]
    if unknown:
        raise SpecError(f"spec.controller_of names unknown region(s) {unknown}")
    missing = {r: c for r, c in controller_of.items() if c not in controllers}
    if missing:
        raise SpecError(
            "spec.controller_of maps "
            + ", ".join(f"{r} to {c}" for r, c in missing.items())
            + f", but no such controller is configured (controllers: {', '.join(controllers)})"
        )
    return Problem(system, controllers, labeller, initial_set, str(spec.formula), dict(controller_of))


# Largest horizon_cap: memory per attempt is bounded by verify.keep_sets whatever the cap, but the time is not:
# an attempt that never decides (and that no invariant box stops, nnltl.reach.fixed_point) runs to the cap.
HORIZON_CAP_LIMIT = 10_000

# Run-level settings: key -> its check (nnltl.checks), which names the key and what it must be.
_SETTINGS: dict[str, Callable[[str, Any], Any]] = {
    "seed": integer,
    "horizon_cap": partial(integer, least=1, most=HORIZON_CAP_LIMIT),
    "progress_s": partial(number, least=0.0),
    "validation.samples": integer,
    "counterexample.samples": integer,
    "counterexample.first": integer,
    "verify.keep_sets": partial(integer, least=1),
    "verify.fixed_point.every": integer,
    "verify.fixed_point.margin": partial(number, least=0.0),
    "verify.fixed_point.floor": partial(number, least=0.0),
    "cache.enabled": flag,
    "plots.enabled": flag,
    "plots.max_edges": integer,
    "plots.trajectories": integer,
}

# The counts of simulated initial states, each held in memory at once (nnltl.compose.validation, nnltl.compose.counterexample).
SAMPLE_COUNTS = ("validation.samples", "counterexample.samples", "counterexample.first")


def check_numbers(cfg: DictConfig) -> None:
    """Every run-level setting has its type and range, else a one-line ConfigError."""
    for key, check in _SETTINGS.items():
        check(key, OmegaConf.select(cfg, key))


def sample_bytes(problem: Problem) -> int:
    """Bytes that one simulated initial state needs at least while a batch is simulated: its state five times
    (start, current, next, where it broke the rule, the workspace test), the widest layer's activations twice
    (the product and its bias sum), its label row and a DFA state reference and window counters (8 bytes each)."""
    widest = max(int(layer.W.shape[0]) for c in problem.controllers.values() for layer in c.layers())
    return 8 * (5 * problem.system.n_states + 2 * widest + 6) + len(problem.labeller.names)


def check_sample_counts(cfg: DictConfig, problem: Problem) -> None:
    """Every count of simulated initial states fits in memory (nnltl.checks.fits_in_memory), else a ConfigError."""
    each = sample_bytes(problem)
    for key in SAMPLE_COUNTS:
        fits_in_memory(key, int(OmegaConf.select(cfg, key)), each, "sampled state")


class RunInterrupted(Exception):
    """Ctrl-C or SIGTERM during a run: carries what was done so far (attempts, timings, warnings)."""

    def __init__(self, attempts: list[Any], timings: dict[str, float], warnings: list[str] | None = None):
        super().__init__("interrupted")
        self.attempts, self.timings, self.warnings = attempts, timings, warnings or []


class WarningRecorder(logging.Handler):
    """Keeps the warnings that nnltl and its plugins log while it is attached (a run's result records them)."""

    LOGGERS = ("nnltl", "nnltl_plugins")

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())

    def __enter__(self) -> WarningRecorder:
        for name in self.LOGGERS:
            logging.getLogger(name).addHandler(self)
        return self

    def __exit__(self, *exc: object) -> None:
        for name in self.LOGGERS:
            logging.getLogger(name).removeHandler(self)


# Called with the run's result once the search has ended, before Monte-Carlo validation (validation is None then).
SearchDone = Callable[["RunResult"], None]


def run(cfg: DictConfig, on_search_done: SearchDone | None = None) -> RunResult:
    """Carry out one verification run (no files written here); its warnings are kept in the result.

    `on_search_done` lets a caller start work that needs only the search's outcome (the figures)
    while validation runs."""
    with WarningRecorder() as recorder:
        try:
            result = _run(cfg, on_search_done or (lambda result: None))
        except RunInterrupted as exc:
            exc.warnings = recorder.messages
            raise
    result.warnings = recorder.messages
    result.versions = versions(cfg)
    return result


def _run(cfg: DictConfig, on_search_done: SearchDone) -> RunResult:
    check_numbers(cfg)
    timings: dict[str, float] = {}
    tick = time.perf_counter()
    problem = build_problem(cfg)
    check_sample_counts(cfg, problem)
    builder: DFABuilder = instantiate_stage(cfg.dfa, "dfa")
    backend: ReachBackend = instantiate_stage(cfg.reach, "reach")
    composition: Composition = instantiate_stage(cfg.get("composition"), "composition")
    backend.check_input(problem.initial_set)
    for controller in problem.controllers.values():
        backend.check_controller(controller)
    if cfg.cache.enabled:
        backend = CachedReach(
            backend, resolve_path(str(cfg.cache.dir)) if cfg.cache.dir else None, max_sets=int(cfg.verify.keep_sets)
        )
    timings["setup"] = time.perf_counter() - tick

    tick = time.perf_counter()
    automaton = task_automaton(builder, problem, composition)
    timings["dfa"] = time.perf_counter() - tick

    tick = time.perf_counter()
    try:
        outcome = composition.run(problem, automaton, backend, run_context(cfg))
    except KeyboardInterrupt as exc:
        timings["search"] = time.perf_counter() - tick
        if isinstance(exc, Interrupted):
            timings["reach"] = exc.reach_seconds
        raise RunInterrupted(list(getattr(exc, "attempts", [])), timings) from None
    timings["search"] = time.perf_counter() - tick
    timings["reach"] = outcome.reach_seconds
    if outcome.root is not None:  # a composition of several: the deciding one's start
        automaton = TaskAutomaton(automaton.dfa, automaton.pruned, outcome.root)
    if not outcome.compositions:
        outcome.compositions = [
            {
                "kind": composition.kind,
                "verdict": "verified" if outcome.verified else "not_verified",
                "root": automaton.root,
                "reach_calls": int(outcome.notes.get("reach_calls", 0)),
                "seconds": round(timings["search"], 6),
                "attempts": len(outcome.attempts),
                "deciding": True,
            }
        ]
    if isinstance(backend, CachedReach):
        outcome.notes["cache"] = backend.stats
    result = RunResult(problem, automaton, composition, outcome, None, timings)
    on_search_done(result)
    if not outcome.verified:
        return result
    tick = time.perf_counter()
    try:
        report = composition.validate(
            problem,
            automaton,
            outcome.strategy,
            int(cfg.validation.samples),
            random_stream(int(cfg.seed), "validation"),
        )
    except KeyboardInterrupt:
        raise RunInterrupted(list(result.attempts), result.timings) from None
    result.timings["validation"] = time.perf_counter() - tick
    if not report.clean:
        log.error("VALIDATION FAILED: %s contradicts the verified verdict; this is a soundness bug", report.to_dict())
    result.validation = report
    return result


def run_context(cfg: DictConfig) -> RunContext:
    """The run-level settings a composition may use (already checked by check_numbers)."""
    return RunContext(
        int(cfg.seed),
        int(cfg.horizon_cap),
        float(cfg.progress_s),
        int(cfg.verify.keep_sets),
        fixed_point_settings(cfg),
        int(cfg.counterexample.samples),
        int(cfg.counterexample.first),
    )


def task_automaton(builder: DFABuilder, problem: Problem, composition: Composition) -> TaskAutomaton:
    """The problem's DFA, pruned to its feasible symbols, and the state the composition starts in: the DFA's
    initial state after the composition's first symbol (X0's), or the initial state itself when it has none."""
    dfa = build_dfa(builder, problem.formula, problem.labeller.names, problem.labeller.label_alphabet)
    pruned = PrunedDFA(dfa, problem.labeller.feasible)
    first_symbol = composition.first_symbol(problem)
    root = dfa.initial if first_symbol is None else dfa.step(dfa.initial, first_symbol)
    reads = (
        "several symbols"
        if first_symbol is None
        else f"{symbol_name(first_symbol)} (symbol {describe([first_symbol])})"
    )
    log.info(
        "DFA: %d states, %d feasible edges, %d pruned; X0 reads %s, the %s composition starts in state %s",
        len(dfa.states),
        len(pruned.edges),
        len(pruned.pruned_edges),
        reads,
        composition.kind,
        state_text(root, pruned.state_names),
    )
    return TaskAutomaton(dfa, pruned, root)


def fixed_point_settings(cfg: DictConfig) -> FixedPointSettings:
    """verify.fixed_point as settings (numbers already checked by check_numbers)."""
    node = cfg.verify.fixed_point
    return FixedPointSettings(int(node.every), float(node.margin), float(node.floor))


def controller_record(controller: NNController) -> dict[str, str | None]:
    """result.json's entry of a verified network: its file, the SHA-256 of the bytes read and of its weights."""
    source = controller.source
    return {
        "file": str(Path(source.path).resolve()) if source else None,
        "sha256": source.sha256 if source else None,
        "weights_sha256": controller.weights_sha256(),
    }


def run_record(
    result: RunResult, name: str | None = None, seed: int | None = None, plots: list[str] | None = None
) -> RunRecord:
    """The typed record of a finished run (result.json is its to_dict())."""
    pruned, dfa = result.automaton.pruned, result.automaton.dfa
    info = DFAInfo(
        states=list(dfa.states),
        initial=dfa.initial,
        search_root=result.automaton.root,
        accepting=sorted(dfa.accepting),
        rejecting_sinks=[q for q in dfa.states if pruned.is_rejecting_sink(q)],
        edges=[[s, d, sorted(sorted(sym) for sym in e.symbols)] for (s, d), e in sorted(pruned.edges.items())],
        pruned_edges=[list(e) for e in pruned.pruned_edges],
        feasible_alphabet=sorted(sorted(s) for s in result.problem.labeller.feasible),
        state_names=dict(pruned.state_names),
    )
    verdict = result.verdict
    return RunRecord(
        verdict,
        name=name,
        seed=seed,
        formula=result.problem.formula,
        edge_rule=result.outcome.edge_rule,
        strategy=result.strategy,
        root=result.automaton.root,
        attempts=list(result.attempts),
        validation=result.validation,
        dfa=info,
        search=dict(result.outcome.notes),
        warnings=list(result.warnings),
        timings=dict(result.timings),
        versions=dict(result.versions),
        controllers={n: controller_record(c) for n, c in result.problem.controllers.items()},
        plots=list(plots or []),
        composition=next(c["kind"] for c in result.outcome.compositions if c.get("deciding")),
        compositions=[dict(c) for c in result.outcome.compositions],
        error="Monte-Carlo validation contradicts the verified verdict (soundness bug)"
        if verdict is Verdict.ERROR
        else None,
    )
