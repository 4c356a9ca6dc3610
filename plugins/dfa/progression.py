"""DFA builder in pure Python: LTLf formula progression over the feasible alphabet, then minimisation.

A state is a formula about the rest of the word, kept canonical as a BDD whose variables are the
atoms, the X- and U-subformulas of the (desugared) formula, and one extra variable NE, "the rest
is not empty". Reading symbol s from state psi goes to prog(psi, s), with

    prog(a) = [a in s]      prog(NE) = true      prog(X f) = NE & f
    prog(f U g) = prog(g) | (prog(f) & (f U g))  (and prog commutes with !, &, |)

and the state accepts when the empty rest satisfies it: every variable false (an atom, NE, X and
U all fail on the empty word; negation is classical). Derived operators are rewritten into these:
F f = true U f, G f = !F !f, f R g = !(!f U !g), WX f = !X !f, last = !X true, and the chains
`->`, `<->`, `U`, `R` as ltlf2dfa reads them. This is the semantics of ltlf2dfa's MONA encoding,
empty word included: the initial state accepts iff the empty word satisfies the formula as MONA
reads it (atoms, X, F, U false; WX, G, R true; `last` true, except inside `->`/`<->`, see
`desugar`). The pipeline never reads the empty word; it decides only whether the initial state
may merge with another one, so it matters for the state count.

Only the symbols of `alphabet` (projected onto the formula's atoms) are explored, so the DFA is
specified on those symbols only: `step` on any other symbol raises (no guard matches).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable

from nnltl.config.settings import Configured
from nnltl.errors import NNLTLError
from nnltl.problem.automaton import DFA, DFABuilder
from nnltl.problem.minimise import minimal_dfa, symbol_order
from nnltl.problem.regions import Symbol
from nnltl_plugins.dfa.bdd import BDD, FALSE, TRUE
from nnltl_plugins.dfa.formula import checked_formula, ltlf_module
from nnltl_plugins.dfa.formula import preload as import_formula_parser
from nnltl_plugins.dfa.settings import ProgressionSettings

Formula = tuple  # ("true",) ("false",) ("ap", name) ("not", f) ("and", f, g) ("or", f, g) ("X", f) ("U", f, g)
_TRUE: Formula = ("true",)
_FALSE: Formula = ("false",)
MAX_FULL_ALPHABET_ATOMS = 16


def _not(f: Formula) -> Formula:
    if f[0] == "not":
        return f[1]
    return {"true": _FALSE, "false": _TRUE}.get(f[0], ("not", f))


def _fold(op: str, parts: list[Formula]) -> Formula:
    """parts joined by the associative op as a balanced tree: a long & or | chain nests log2(len) deep, not len."""
    while len(parts) > 1:
        parts = [(op, *parts[k : k + 2]) if k + 1 < len(parts) else parts[k] for k in range(0, len(parts), 2)]
    return parts[0]


def desugar(node, nnf: bool = False) -> Formula:
    """ltlf2dfa's parse tree -> the core operators (true, false, atoms, !, &, |, X, U).

    `nnf`: inside an operand of `->` or `<->`, where ltlf2dfa encodes the negation normal form,
    which reads `last` as `WX false & F true` (false on the empty word) instead of `WX false`.
    """
    ltlf = ltlf_module()
    if isinstance(node, ltlf.LTLfTrue):
        return _TRUE
    if isinstance(node, ltlf.LTLfFalse):
        return _FALSE
    if isinstance(node, ltlf.LTLfAtomic):
        return ("ap", node.s)
    if isinstance(node, ltlf.LTLfLast):
        last = _not(("X", _TRUE))
        return ("and", last, ("U", _TRUE, _TRUE)) if nnf else last
    if isinstance(node, ltlf.LTLfNot):
        return _not(desugar(node.f, nnf))
    if isinstance(node, ltlf.LTLfNext):
        return ("X", desugar(node.f, nnf))
    if isinstance(node, ltlf.LTLfWeakNext):
        return _not(("X", _not(desugar(node.f, nnf))))
    if isinstance(node, ltlf.LTLfEventually):
        return ("U", _TRUE, desugar(node.f, nnf))
    if isinstance(node, ltlf.LTLfAlways):
        return _not(("U", _TRUE, _not(desugar(node.f, nnf))))
    nnf = nnf or isinstance(node, (ltlf.LTLfImplies, ltlf.LTLfEquivalence))
    kids = [desugar(k, nnf) for k in getattr(node, "formulas", ())]
    if isinstance(node, ltlf.LTLfAnd):
        return _fold("and", kids)
    if isinstance(node, ltlf.LTLfOr):
        return _fold("or", kids)
    if isinstance(node, ltlf.LTLfImplies):  # ltlf2dfa: a -> b -> c is (a -> b) -> c
        out = kids[0]
        for k in kids[1:]:
            out = ("or", _not(out), k)
        return out
    if isinstance(node, ltlf.LTLfEquivalence):  # ltlf2dfa: all operands equal
        return ("or", _fold("and", kids), _fold("and", [_not(k) for k in kids]))
    if isinstance(node, ltlf.LTLfUntil):  # right-associative
        out = kids[-1]
        for k in reversed(kids[:-1]):
            out = ("U", k, out)
        return out
    if isinstance(node, ltlf.LTLfRelease):  # f R g = !(!f U !g), right-associative
        out = kids[-1]
        for k in reversed(kids[:-1]):
            out = _not(("U", _not(k), _not(out)))
        return out
    raise NNLTLError(f"dfa=progression cannot translate the LTLf operator {type(node).__name__}")


class Progression:
    """The progression automaton of one formula: BDD states, successors on explicit symbols."""

    NE = 0  # the variable "the rest of the word is not empty"

    def __init__(self, formula: Formula):
        self.bdd = BDD()
        self._vars: dict[Formula, int] = {}
        self._kind: list[Formula] = [("NE",)]
        self._enc: dict[Formula, int] = {}
        self.initial = self.encode(formula)
        self._prog: dict[tuple[int, Symbol], int] = {}
        self._prog_var: dict[tuple[int, Symbol], int] = {}

    def _var(self, f: Formula) -> int:
        v = self._vars.get(f)
        if v is None:
            v = self._vars[f] = len(self._kind)
            self._kind.append(f)
        return self.bdd.var(v)

    def encode(self, f: Formula) -> int:
        """The BDD of f over its atoms and X/U subformulas (their operands are encoded too)."""
        r = self._enc.get(f)
        if r is not None:
            return r
        b, op = self.bdd, f[0]
        if op in ("true", "false"):
            r = TRUE if op == "true" else FALSE
        elif op == "not":
            r = b.neg(self.encode(f[1]))
        elif op in ("and", "or"):
            r = (b.conj if op == "and" else b.disj)(self.encode(f[1]), self.encode(f[2]))
        else:  # ap, X, U: a variable of its own, parents before their operands
            r = self._var(f)
            for sub in f[1:] if op != "ap" else ():
                self.encode(sub)
        self._enc[f] = r
        return r

    def step(self, state: int, symbol: Symbol) -> int:
        """prog(state, symbol)."""
        if state <= TRUE:
            return state
        key = (state, symbol)
        r = self._prog.get(key)
        if r is None:
            v, low, high = self.bdd.node(state)
            r = self._prog[key] = self.bdd.ite(
                self._step_var(v, symbol), self.step(high, symbol), self.step(low, symbol)
            )
        return r

    def _step_var(self, v: int, symbol: Symbol) -> int:
        key = (v, symbol)
        r = self._prog_var.get(key)
        if r is None:
            f, b = self._kind[v], self.bdd
            if f[0] == "NE":
                r = TRUE
            elif f[0] == "ap":
                r = TRUE if f[1] in symbol else FALSE
            elif f[0] == "X":
                r = b.conj(b.var(self.NE), self._enc[f[1]])
            else:  # U
                r = b.disj(self.step(self._enc[f[2]], symbol), b.conj(self.step(self._enc[f[1]], symbol), b.var(v)))
            self._prog_var[key] = r
        return r

    def accepts_empty(self, state: int) -> bool:
        """Whether the empty rest of the word satisfies the state (every variable false)."""
        return self.bdd.all_false(state)


def explore(
    step: Callable[[int, Symbol], int], initial: int, symbols: list[Symbol], max_states: int
) -> tuple[list[int], list[list[int]]]:
    """Breadth-first: the states reachable from `initial` on `symbols` and their successor rows."""
    index = {initial: 0}
    order, succ = [initial], []
    for state in order:  # grows while iterating
        row = []
        for sym in symbols:
            nxt = step(state, sym)
            if nxt not in index:
                if len(order) >= max_states:
                    raise NNLTLError(f"dfa=progression: more than {max_states} states (raise dfa.max_states)")
                index[nxt] = len(order)
                order.append(nxt)
            row.append(index[nxt])
        succ.append(row)
    return order, succ


class ProgressionDFABuilder(Configured, DFABuilder):
    """LTLf -> minimal DFA over the feasible alphabet by formula progression; no external tool."""

    name = "progression"
    Settings = ProgressionSettings
    requires = ("ltlf2dfa", "lark")  # the LTLf parser (plugins/dfa/formula.py)
    preload = staticmethod(import_formula_parser)  # built before the run's clock starts

    def build(self, formula: str, atoms: Iterable[str], alphabet: Iterable[Symbol] | None = None) -> DFA:
        """Without `alphabet`, every symbol over the formula's atoms (at most 2^16 of them) is explored."""
        parsed, used = checked_formula(formula, atoms)
        if alphabet is None:
            if len(used) > MAX_FULL_ALPHABET_ATOMS:
                raise NNLTLError(
                    f"dfa=progression needs the feasible alphabet for a formula over {len(used)} atoms "
                    f"(2^{len(used)} symbols otherwise)"
                )
            alphabet = [frozenset(c) for r in range(len(used) + 1) for c in itertools.combinations(used, r)]
        symbols = symbol_order(alphabet, tuple(dict.fromkeys(parsed.find_labels())))  # MONA's numbering order
        if not symbols:
            raise NNLTLError("dfa=progression: the alphabet is empty")
        prog = Progression(desugar(parsed))
        try:
            states, succ = explore(prog.step, prog.initial, symbols, self.config.max_states)
        except RecursionError:
            raise NNLTLError(
                f"dfa=progression: formula {formula!r} is too large (it exceeds Python's recursion limit)"
            ) from None
        accepting = [prog.accepts_empty(q) for q in states]
        return minimal_dfa(used, symbols, 0, succ, accepting)
