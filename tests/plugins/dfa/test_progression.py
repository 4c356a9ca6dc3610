"""dfa=progression against MONA: minimal, in the canonical form of MONA's DFA minimised, the same runs (their languages
agree, and agree with the reference evaluator: tests/contract/test_dfa.py)."""

import itertools
import logging

import pytest
from hypothesis import HealthCheck, given, settings

from nnltl.errors import NNLTLError
from nnltl.problem.minimise import distinguishing_word, minimise
from nnltl_plugins.dfa.formula import parse_formula
from nnltl_plugins.dfa.mona import MonaDFABuilder
from nnltl_plugins.dfa.progression import ProgressionDFABuilder
from tests.ltlf_reference import DISJOINT, FULL, REGIONS, accepts, alphabets, formulas, holds

PAPER = {
    "paper_example": "F l2 & (!l2 U l1)",
    "case1": "F l1 & F l2 & (!(l3 | l4) U l1) & (!(l3 | l4) U l2)",
    "case2": "F (l1 | l2) & (!(l3 | l4) U (l1 | l2))",
    "search_gap": "F l2 & (!l2 U (l1 | l3)) & (!l4 U l2)",
    "search_dwell": "F l2 & (!l4 U l2)",
}

SETTINGS = dict(deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(autouse=True)
def _quiet(caplog):
    caplog.set_level(logging.ERROR, logger="nnltl_plugins.dfa.formula")  # co-safe warnings of random formulas


def mona_order(formula: str) -> list[str]:
    """ltlf2dfa's variable order (first appearance), the order MONA numbers its states in."""
    return list(dict.fromkeys(parse_formula(formula).find_labels()))


def assert_minimal_as_mona(formula: str, alphabet) -> None:
    mona = MonaDFABuilder().build(formula, REGIONS)
    prog = ProgressionDFABuilder().build(formula, REGIONS, alphabet=alphabet)
    assert prog.atoms == mona.atoms
    for q in prog.states:  # total and deterministic on the alphabet (step raises otherwise)
        for sym in alphabet:
            prog.step(q, sym)
    reduced = minimise(mona, alphabet, mona_order(formula))
    assert len(reduced.states) == len(prog.states), formula
    assert minimise(prog, alphabet, mona_order(formula)) == prog  # progression's DFA is already minimal
    assert reduced == prog  # and in the same canonical form as MONA's, minimised
    if alphabet is FULL:  # MONA's DFA is minimal over 2^AP: the same states, numbered alike
        assert mona.states == prog.states and mona.accepting == prog.accepting
        assert all(mona.step(q, sym) == prog.step(q, sym) for q in prog.states for sym in FULL)


@pytest.mark.slow  # > 10 s: the full suite (make test) runs it
@settings(max_examples=500, **SETTINGS)
@given(formulas, alphabets)
def test_random_formulas_minimal_and_in_the_canonical_form_of_monas_minimised(formula, alphabet):
    """(The builders' languages agree: tests/contract/test_dfa.py.)"""
    assert_minimal_as_mona(formula, alphabet)


@pytest.mark.parametrize("name", sorted(PAPER))
@pytest.mark.parametrize("alphabet", ["disjoint", "full"])
def test_paper_formulas_same_as_mona(name, alphabet):
    regions = ("l1", "l2", "l3", "l4")
    alph = (
        [frozenset()] + [frozenset({r}) for r in regions]
        if alphabet == "disjoint"
        else [frozenset(c) for k in range(5) for c in itertools.combinations(regions, k)]
    )
    mona = MonaDFABuilder().build(PAPER[name], regions)
    prog = ProgressionDFABuilder().build(PAPER[name], regions, alphabet=alph)
    assert distinguishing_word(mona, prog, alph) is None
    assert prog == minimise(mona, alph, mona_order(PAPER[name]))
    if alphabet == "full":
        assert len(prog.states) == len(mona.states)  # MONA's DFA is minimal over 2^AP


@pytest.mark.parametrize(
    "formula, initial_accepts",
    [
        ("a", False),
        ("!a", True),
        ("X a", False),
        ("WX a", True),
        ("F a", False),
        ("G a", True),
        ("a U b", False),
        ("a R b", True),
        ("last", True),
        ("!last", False),
        ("true", True),
        ("false", False),
        ("last -> false", True),
        ("last <-> true", False),  # inside -> and <->, ltlf2dfa reads last as WX false & F true
    ],
)
def test_the_empty_word_as_mona_reads_it(formula, initial_accepts):
    prog = ProgressionDFABuilder().build(formula, REGIONS)
    mona = MonaDFABuilder().build(formula, REGIONS)
    assert (prog.initial in prog.accepting) == (mona.initial in mona.accepting) == initial_accepts


def test_x_is_strong_and_wx_weak_at_the_end_of_the_word():
    a = frozenset({"a"})
    strong = ProgressionDFABuilder().build("X a", REGIONS)
    weak = ProgressionDFABuilder().build("WX a", REGIONS)
    assert not accepts(strong, [a]) and accepts(strong, [a, a]) and not accepts(strong, [a, frozenset()])
    assert accepts(weak, [frozenset()]) and accepts(weak, [a, a]) and not accepts(weak, [a, frozenset()])


def test_chains_read_as_ltlf2dfa_reads_them():
    e = frozenset()
    imp = ProgressionDFABuilder().build("a -> b -> c", REGIONS)
    assert not accepts(imp, [e])  # (a -> b) -> c; a -> (b -> c) would accept
    eq = ProgressionDFABuilder().build("a <-> b <-> c", REGIONS)
    assert accepts(eq, [e]) and not accepts(eq, [frozenset({"a", "b"})])  # all equal, not parity


def test_unsatisfiable_and_valid_formulas_have_one_state():
    for formula, accepting in [
        ("a & !a", False),
        ("F a & G !a", False),
        ("false", False),
        ("a | !a", True),
        ("true", True),
    ]:
        for dfa in (ProgressionDFABuilder().build(formula, REGIONS), MonaDFABuilder().build(formula, REGIONS)):
            assert dfa.states == ("1",) and (dfa.accepting == {"1"}) == accepting, formula
            assert dfa.step("1", frozenset({"a"})) == "1"


def test_symbols_outside_the_alphabet_are_unspecified():
    dfa = ProgressionDFABuilder().build(
        "F l2 & (!l2 U l1)", ["l1", "l2"], alphabet=[frozenset(), frozenset({"l1"}), frozenset({"l2"})]
    )
    assert dfa.step("1", frozenset({"l1"})) == "2"
    with pytest.raises(ValueError, match="0 successors"):
        dfa.step("1", frozenset({"l1", "l2"}))


def test_regions_outside_the_formula_are_projected_away():
    many = [f"l{k}" for k in range(1, 13)]
    alphabet = [frozenset()] + [frozenset({r}) for r in many]
    dfa = ProgressionDFABuilder().build("F l2 & (!l2 U l1)", many, alphabet=alphabet)
    assert dfa.atoms == ("l1", "l2") and len(dfa.states) == 4
    assert dfa.step("1", frozenset({"l7"})) == "1"


def test_many_regions_stay_cheap():
    regions = [f"l{k}" for k in range(1, 13)]
    alphabet = [frozenset()] + [frozenset({r}) for r in regions]
    sequential = "F(" + " & F(".join(regions) + ")" * len(regions)
    avoid = " & ".join(f"(!l{k + 6} U l{k})" for k in range(1, 7))
    # the sizes, not a clock, are what is tested (tests pass at any machine load); the build time is the bench's
    seq = ProgressionDFABuilder().build(sequential, regions, alphabet=alphabet)
    av = ProgressionDFABuilder().build(avoid, regions, alphabet=alphabet)
    assert len(seq.states) == len(regions) + 1
    assert len(av.states) == 2**6 + 1  # which l1..l6 are still to visit, and the sink


def test_without_an_alphabet_every_symbol_is_explored_up_to_a_limit():
    dfa = ProgressionDFABuilder().build("F l2 & (!l2 U l1)", ["l1", "l2"])
    assert dfa.step("1", frozenset({"l1", "l2"})) in dfa.accepting
    many = [f"l{k}" for k in range(20)]
    with pytest.raises(NNLTLError, match="needs the feasible alphabet"):
        ProgressionDFABuilder().build(" & ".join(f"F {r}" for r in many), many)


def test_state_limit_is_an_error():
    with pytest.raises(NNLTLError, match="more than 8 states"):
        ProgressionDFABuilder(max_states=8).build("F a & F b & F c & F d", REGIONS, alphabet=DISJOINT)


def test_an_empty_alphabet_is_an_error():
    with pytest.raises(NNLTLError, match="alphabet is empty"):
        ProgressionDFABuilder().build("F l1", ["l1"], alphabet=[])


def test_words_over_a_random_alphabet_match_mona(rng):
    # a cross-check by sampling too, on longer words than the equivalence search needs
    formula = PAPER["search_gap"]
    regions = ["l1", "l2", "l3", "l4"]
    alphabet = [
        frozenset(),
        frozenset({"l1"}),
        frozenset({"l2"}),
        frozenset({"l3"}),
        frozenset({"l4"}),
        frozenset({"l1", "l3"}),
    ]
    prog = ProgressionDFABuilder().build(formula, regions, alphabet=alphabet)
    mona = MonaDFABuilder().build(formula, regions)
    for _ in range(300):
        w = [alphabet[k] for k in rng.integers(0, len(alphabet), size=int(rng.integers(1, 12)))]
        assert accepts(prog, w) == accepts(mona, w) == holds(parse_formula(formula), tuple(w))


# ---- the whole pipeline: either builder gives the same verdicts, strategies and attempts ----------


def run_app(tmp_path, experiment: str, dfa: str, *overrides: str) -> tuple[int, dict]:
    from nnltl.run.app import execute
    from tests.helpers import cfg_for

    out = tmp_path / f"{experiment}-{dfa}-{len(overrides)}"
    out.mkdir()
    return execute(
        cfg_for(f"+experiment={experiment}", "tracking=none", "plots.enabled=false", f"dfa={dfa}", *overrides), out
    )


def comparable(summary: dict) -> dict:
    """result.json without times and versions; MONA's DFA alone lists edges pruned by the alphabet."""
    keep = {k: v for k, v in summary.items() if k not in ("timings", "versions")}
    keep["attempts"] = [
        {k: v for k, v in a.items() if k not in ("seconds", "reach_seconds")} for a in summary["attempts"]
    ]
    keep["dfa"] = {k: v for k, v in summary["dfa"].items() if k != "pruned_edges"}
    keep["compositions"] = [{k: v for k, v in c.items() if k != "seconds"} for c in summary["compositions"]]
    return keep


def assert_same_run(tmp_path, experiment: str, *overrides: str) -> dict:
    code_m, mona = run_app(tmp_path, experiment, "mona", *overrides)
    code_p, prog = run_app(tmp_path, experiment, "progression", *overrides)
    assert code_m == code_p == 0
    assert comparable(prog) == comparable(mona)
    assert prog["dfa"]["pruned_edges"] == []  # progression never builds what the alphabet cannot reach
    return prog


@pytest.mark.parametrize(
    "experiment, search, verdict",
    [
        ("paper_example", "dfs", "verified"),
        ("search_gap", "dfs", "not_verified"),
        ("search_gap", "exhaustive", "verified"),
        ("search_dwell", "exhaustive", "verified"),
    ],
)
def test_planar_experiments_same_with_either_builder(tmp_path, experiment, search, verdict):
    # the verdicts of the time composition's searches (composition=auto would go on to event)
    prog = assert_same_run(tmp_path, experiment, "composition=time", f"search={search}", "counterexample.samples=200")
    assert prog["verdict"] == verdict


@pytest.mark.slow
@pytest.mark.parametrize("experiment", ["case1", "case2", "case3"])
@pytest.mark.parametrize("search", ["dfs", "exhaustive"])
def test_uav_case_studies_same_with_either_builder(tmp_path, experiment, search):
    expected = {"case1": "verified", "case2": "verified", "case3": "not_verified"}  # the paper's verdicts
    assert assert_same_run(tmp_path, experiment, f"search={search}")["verdict"] == expected[experiment]


def test_without_mona_on_path_progression_runs_and_mona_says_what_to_use(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    code, summary = run_app(tmp_path, "paper_example", "progression")
    assert code == 0 and summary["verdict"] == "verified"
    assert [(s["controller"], s["horizon"]) for s in summary["strategy"]] == [("xi1", 3), ("xi2", 2)]
    code, summary = run_app(tmp_path, "paper_example", "mona")
    assert code == 2 and "dfa=progression" in summary["error"] and "\n" not in summary["error"]
