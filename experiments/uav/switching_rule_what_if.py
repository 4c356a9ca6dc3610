"""What-if for issue 4: would cases I-III get the paper's verdicts under a relaxed edge rule?

NOT part of the engine and NOT a verdict. The engine's edge rule (DESIGN.md §1) has one switching
time H: R_t inside the stay set S for 1 <= t < H and R_H inside the goal G. Every trajectory from
the case I/II initial sets then has to enter the goal at the same step, which they do not
(experiments/uav/arrival_spread.py). This script checks, with the engine's own reach backend,
labeller and DFA, the sufficient rule suggested in the note on issue 4, for a decision on the
semantics:

    R_t inside the workspace with its symbols in S u G for 1 <= t < H, R_H's symbols in G, and,
    from the first step at which R_t may touch G on, every symbol also a self-loop of q'

(a trajectory that entered G early is in q' and must stay there until H; one that has not must
stay in S or enter G). Each strategy found is checked by Monte-Carlo simulation of the
time-triggered strategy: every word must be accepted and every state inside its reach set.

Run: python experiments/uav/switching_rule_what_if.py [--samples K] [HYDRA_OVERRIDE ...]
(each case's own config, default backend lp; e.g. `reach.budget=64` for more pieces of X0)
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np
from hydra import compose, initialize_config_dir

from nnltl.app import CONF_DIR
from nnltl.errors import run_command
from nnltl.automaton import DFA, PrunedDFA, build_dfa
from nnltl.orchestrator import Problem, build_problem
from nnltl.sets import ConvexSet
from nnltl.stages import instantiate_stage
from nnltl.validation import validate

# the strategy the issue expects for each case: (region the edge's goal symbol names, controller)
EXPECTED = {"case1": [("l2", "xi2"), ("l1", "xi1")], "case2": [("l2", "xi2")], "case3": [("l1", "xi1")]}


@dataclass
class Step:
    """One step of a what-if strategy, in the shape nnltl.validation.validate reads."""

    src: str
    dst: str
    controller: str
    horizon: int
    sets: list[ConvexSet]


def relaxed_edge(problem: Problem, pruned: PrunedDFA, backend, src: str, dst: str, controller: str,
                 initial: ConvexSet, t0: int, cap: int) -> tuple[Step | None, str]:
    """The relaxed rule on edge src -> dst: the step (H and R_1..R_H), or None and why not."""
    lab = problem.labeller
    stay, goal, loop = pruned.guard(src, src), pruned.guard(src, dst), pruned.guard(dst, dst)
    sets: list[ConvexSet] = []
    may_have_entered = False
    stream = backend.reach(problem.system, problem.controllers[controller], initial, t0)
    for t in range(1, cap + 1):
        R = next(stream)
        sets.append(R)
        symbols = lab.possible_symbols(R)
        if not lab.inside_workspace(R) or not symbols:
            return None, f"R_{t} leaves the workspace"
        allowed = (stay | goal) & loop if may_have_entered else stay | goal
        if symbols <= goal and (not may_have_entered or symbols <= loop):
            return Step(src, dst, controller, t, sets), f"H = {t}"
        if not symbols <= allowed:
            bad = sorted(sorted(s) for s in symbols - allowed)
            where = "q or, after an early entry, q'" if may_have_entered else "q"
            return None, f"R_{t} may read {bad}, which moves the DFA from {where} to another state"
        may_have_entered = may_have_entered or bool(symbols & goal)
    return None, f"no R_t inside the goal within {cap} steps"


def what_if(name: str, samples: int, overrides: list[str]) -> None:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"+experiment={name}", "tracking=none", *overrides])
    problem = build_problem(cfg)
    backend = instantiate_stage(cfg.reach, "reach")
    dfa: DFA = build_dfa(instantiate_stage(cfg.dfa, "dfa"), problem.formula, problem.labeller.names, problem.labeller.label_alphabet)
    pruned = PrunedDFA(dfa, problem.labeller.feasible)
    q = dfa.step(dfa.initial, problem.labeller.symbol_of_set(problem.initial_set))
    initial, t0, steps, parts = problem.initial_set, 0, [], []
    start = time.perf_counter()
    for region, controller in EXPECTED[name]:
        dst = dfa.step(q, frozenset({region}))
        step, why = relaxed_edge(problem, pruned, backend, q, dst, controller, initial, t0, int(cfg.horizon_cap))
        parts.append(f"{q}->{dst} {controller}: {why}")
        if step is None:
            break
        steps.append(step)
        q, initial, t0 = dst, step.sets[-1], t0 + step.horizon
    seconds = time.perf_counter() - start
    print(f"{name}: " + "; ".join(parts) + f" ({seconds:.1f} s)", flush=True)
    holds = len(steps) == len(EXPECTED[name]) and q in dfa.accepting
    check, check_seconds = "-", 0.0
    if holds:
        tick = time.perf_counter()
        report = validate(problem.system, problem.controllers, problem.labeller, dfa, problem.initial_set, steps, samples,
                          np.random.default_rng(int(cfg.seed)))
        check = (f"{report.samples} samples: {report.rejected_words} rejected words, {report.off_path} off the DFA path, "
                 f"{report.outside_reach_sets} states outside reach sets, {report.left_workspace} outside the workspace")
        check_seconds = time.perf_counter() - tick
    strategy = ", ".join(f"{s.controller} x{s.horizon}" for s in steps) if holds else "-"
    print(f"| {name} {' '.join(overrides)} | {'holds' if holds else 'fails'} | {strategy} | {'; '.join(parts)} | {check} | {seconds:.2f} | {check_seconds:.1f} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2000, help="Monte-Carlo samples per strategy found")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides for every case, e.g. reach.budget=64")
    args = parser.parse_args()
    print("| case | relaxed rule | strategy | edges | Monte-Carlo check | edge checks s (reach included) | Monte-Carlo s |\n|---|---|---|---|---|---|---|")
    for name in EXPECTED:
        what_if(name, args.samples, args.overrides)


if __name__ == "__main__":
    run_command(main)
