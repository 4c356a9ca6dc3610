"""Build times of the two DFA builders: the paper's formulas and growing families.

Run: python experiments/dfa_bench.py [--k-max 10] [--runs 3] [--timeout 120]
Prints a markdown table. Alphabet: disjoint regions (the empty symbol and one per region), the
one the orchestrator passes for the paper's tasks. Times are the median of `runs` builds in this
process (the first, untimed build warms the parser); MONA's include writing its program, running
the binary and parsing its output. A MONA build that exceeds `timeout` seconds is reported as such.
Every row checks that the two DFAs accept the same words over the alphabet (product search) and
that MONA's DFA, restricted to the alphabet and minimised, has progression's number of states.
For comparison, progression over all 2^AP symbols (what it would cost without the alphabet) is
timed for formulas over at most `--full-atoms` atoms.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time
from collections.abc import Callable

from nnltl.errors import NNLTLError
from nnltl.problem.automaton import DFA
from nnltl.problem.minimise import distinguishing_word, minimise
from nnltl_plugins.dfa.formula import parse_formula
from nnltl_plugins.dfa.mona import MonaDFABuilder
from nnltl_plugins.dfa.progression import ProgressionDFABuilder

PAPER = [
    ("paper_example, case3", "F l2 & (!l2 U l1)"),
    ("case1", "F l1 & F l2 & (!(l3 | l4) U l1) & (!(l3 | l4) U l2)"),
    ("case2", "F (l1 | l2) & (!(l3 | l4) U (l1 | l2))"),
    ("search_gap", "F l2 & (!l2 U (l1 | l3)) & (!l4 U l2)"),
    ("search_dwell", "F l2 & (!l4 U l2)"),
]


def sequential(k: int) -> str:
    """Visit l1, then l2, ..., then lk."""
    return "F(" + " & F(".join(f"l{i}" for i in range(1, k + 1)) + ")" * k


def unordered(k: int) -> str:
    """Visit each of l1..lk, in any order."""
    return " & ".join(f"F l{i}" for i in range(1, k + 1))


def avoid_until(k: int) -> str:
    """Reach each of l1..lk without entering the obstacle o before it."""
    return " & ".join(f"(!o U l{i})" for i in range(1, k + 1))


FAMILIES: list[tuple[str, Callable[[int], str]]] = [
    ("sequential", sequential),
    ("unordered", unordered),
    ("avoid-until", avoid_until),
]


def timed(build: Callable[[], DFA], runs: int) -> tuple[DFA, float]:
    build()  # warm-up (parser, imports)
    times, dfa = [], None
    for _ in range(runs):
        tick = time.perf_counter()
        dfa = build()
        times.append(time.perf_counter() - tick)
    return dfa, statistics.median(times)


def row(label: str, formula: str, runs: int, timeout: float, full_atoms: int) -> str:
    regions = sorted(set(parse_formula(formula).find_labels()))
    alphabet = [frozenset()] + [frozenset({r}) for r in regions]
    prog, t_prog = timed(lambda: ProgressionDFABuilder().build(formula, regions, alphabet=alphabet), runs)
    t_full = "-"
    if len(regions) <= full_atoms:
        t_full = f"{timed(lambda: ProgressionDFABuilder().build(formula, regions), 1)[1]:.4f}"
    try:
        mona, t_mona = timed(lambda: MonaDFABuilder(timeout_s=timeout).build(formula, regions), runs)
    except NNLTLError as exc:
        return f"| {label} | {len(regions)} | timeout | - | {len(prog.states)} | > {timeout:g} | {t_prog:.4f} | {t_full} | {exc} |"
    order = list(dict.fromkeys(parse_formula(formula).find_labels()))
    reduced = len(minimise(mona, alphabet, order).states)
    same = distinguishing_word(mona, prog, alphabet) is None and reduced == len(prog.states)
    return (
        f"| {label} | {len(regions)} | {len(mona.states)} | {reduced} | {len(prog.states)} "
        f"| {t_mona:.4f} | {t_prog:.4f} | {t_full} | {'yes' if same else 'NO'} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--k-max", type=int, default=10, help="largest k of the families")
    parser.add_argument("--runs", type=int, default=3, help="timed builds per cell (median)")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds one MONA build may take")
    parser.add_argument("--full-atoms", type=int, default=8, help="time progression over 2^AP up to this many atoms")
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    print(
        "| formula | atoms | MONA states | MONA states, minimised over the alphabet | progression states "
        "| MONA s | progression s | progression over 2^AP s | same language and size |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for label, formula in PAPER:
        print(row(label, formula, args.runs, args.timeout, args.full_atoms), flush=True)
    for name, family in FAMILIES:
        for k in range(1, args.k_max + 1):
            print(row(f"{name} k={k}", family(k), args.runs, args.timeout, args.full_atoms), flush=True)


if __name__ == "__main__":
    main()
