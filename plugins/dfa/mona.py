"""DFA builder: ltlf2dfa's LTLf parser and MONA encoding, with MONA run on a private file.

ltlf2dfa itself writes its MONA program to one fixed file inside its installed package (so
concurrent builds race and read-only installs fail) and simplifies guards with sympy (minutes
once a formula has 8 or more atoms). Here the program goes to a private temporary file, MONA's
raw output is parsed directly, and MONA's dummy start state 0 is dropped: its only transition
(on any symbol) leads to state 1, which is the automaton's real initial state and reads L(x_0).
"""

from __future__ import annotations

import importlib
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterable
from functools import cache

from nnltl.config.settings import Configured
from nnltl.errors import NNLTLError, ToolMissingError
from nnltl.problem.automaton import DFA, DFABuilder, Guard
from nnltl.problem.regions import Symbol
from nnltl_plugins.dfa.formula import checked_formula
from nnltl_plugins.dfa.formula import preload as import_formula_parser
from nnltl_plugins.dfa.settings import MonaSettings

_TRANSITION = re.compile(r"^State (\d+): ([01X]*) -> state (\d+)$")


def parse_mona_output(text: str, atoms: tuple[str, ...]) -> DFA:
    """Build the DFA from MONA's raw `-u -w -q` output, dropping the dummy state 0.

    When MONA merged the dummy state with every other state (an unsatisfiable formula, or one
    whose every word has the same verdict), its only state loops on itself: that state becomes
    the single state "1", accepting as MONA says.
    """
    free = re.search(r"DFA for formula with free variables:[ \t]*(.*)", text)
    acc = re.search(r"Accepting states:[ \t]*(.*)", text)
    if "Formula is unsatisfiable" in text and "Transitions:" not in text:
        return DFA(atoms, ("1",), "1", frozenset(), {"1": [(Guard("X" * len(atoms)), "1")]})
    if free is None or acc is None or "Transitions:" not in text:
        raise NNLTLError(f"cannot read MONA's output: {text.strip().splitlines()[:1]}")
    variables = [v.lower() for v in free.group(1).split()]
    order = [variables.index(a) if a in variables else None for a in atoms]
    transitions: dict[str, list[tuple[Guard, str]]] = {}
    states: set[str] = set()
    starts: set[str] = set()
    for line in text.splitlines():
        m = _TRANSITION.match(line.strip())
        if not m:
            continue
        src, bits, dst = m.groups()
        if src == "0":
            starts.add(dst)  # MONA's dummy start state
            continue
        bits = bits or "X" * len(variables)
        pattern = "".join("X" if k is None else bits[k] for k in order)
        transitions.setdefault(src, []).append((Guard(pattern), dst))
        states |= {src, dst}
    accepting = frozenset(acc.group(1).split())
    if starts == {"0"}:
        return DFA(
            atoms,
            ("1",),
            "1",
            frozenset({"1"}) if "0" in accepting else frozenset(),
            {"1": [(Guard("X" * len(atoms)), "1")]},
        )
    if len(starts) != 1 or "0" in states:
        raise NNLTLError(f"cannot read MONA's output: its start state 0 leads to {sorted(starts)}")
    ordered = tuple(sorted(states, key=int))
    return DFA(atoms, ordered, starts.pop(), accepting & states, transitions)


@cache
def _mona_version(binary: str) -> dict[str, str]:
    path = shutil.which(binary)
    if path is None:
        return {}
    try:
        head = subprocess.run([path, "-v"], capture_output=True, text=True, timeout=5).stdout.strip().splitlines()
    except (OSError, subprocess.TimeoutExpired):
        return {"mona": "unknown"}
    return {"mona": head[0] if head else "unknown"}


class MonaDFABuilder(Configured, DFABuilder):
    """LTLf -> DFA with MONA (Debian package `mona`)."""

    name = "mona"
    Settings = MonaSettings
    requires = ("ltlf2dfa", "lark")  # the LTLf parser and its MONA encoding

    @classmethod
    def tool_versions(cls) -> dict[str, str]:
        """The first line of `mona -v` for the `mona` on PATH (absent when there is none)."""
        return _mona_version("mona")

    @staticmethod
    def preload() -> None:
        """The LTLf parser and ltlf2dfa's MONA encoder, imported and built before the run's clock starts."""
        import_formula_parser()
        importlib.import_module("ltlf2dfa.base")

    def build(self, formula: str, atoms: Iterable[str], alphabet: Iterable[Symbol] | None = None) -> DFA:
        """The DFA over every symbol of the formula's atoms (`alphabet` is not needed and ignored)."""
        from ltlf2dfa.base import MonaProgram

        parsed, used = checked_formula(formula, atoms)
        binary = shutil.which(self.config.mona_binary)
        if binary is None:
            raise ToolMissingError(
                f"MONA binary {self.config.mona_binary!r} not found: install it (Debian/Ubuntu: apt-get install -y mona) "
                "or point dfa.mona_binary at it, or use the pure-Python builder: dfa=progression"
            )
        program = MonaProgram(parsed).mona_program()
        with tempfile.TemporaryDirectory(prefix="nnltl-mona-") as tmp:
            path = os.path.join(tmp, "formula.mona")
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(program)
            try:
                proc = subprocess.run(
                    [binary, "-q", "-u", "-w", path], capture_output=True, text=True, timeout=self.config.timeout_s
                )
            except subprocess.TimeoutExpired:
                raise NNLTLError(
                    f"MONA did not finish within {self.config.timeout_s:g} s on {formula!r} (raise dfa.timeout_s)"
                ) from None
        if proc.returncode != 0 and "Transitions:" not in proc.stdout:
            raise NNLTLError(f"MONA failed on {formula!r}: {(proc.stderr or proc.stdout).strip().splitlines()[:1]}")
        return parse_mona_output(proc.stdout, used)
