"""The tube: splitting over symbols (sound per set type), merging, failures on record, shared one-step reach."""

import numpy as np

from nnltl.compose.tube import (
    NeedsMode,
    Piece,
    Tube,
    TubeFailure,
    TubeVerifier,
    box_reduce,
    good_prefix_states,
    merge_sets,
    split,
)
from nnltl.compose.verdict import Outcome
from nnltl.problem.automaton import PrunedDFA, build_dfa
from nnltl.problem.plant import single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.sets import Box, Ellipsoid, Zonotope, ZonotopeUnion
from nnltl_plugins.dfa.progression import ProgressionDFABuilder
from tests.helpers import affine_controller

REGIONS = {
    "l1": {"lo": [2.0, 0.0], "hi": [3.0, 1.0]},
    "l2": {"lo": [5.0, 0.0], "hi": [6.0, 1.0]},
    "l3": {"lo": [2.0, 2.0], "hi": [3.0, 3.0]},
}
FORMULA = "F l2 & (!l2 U l1) & (!l3 U l2)"


def setup(formula=FORMULA):
    lab = make_labeller(REGIONS, {"lo": [-1, -1], "hi": [7, 4]}, [0, 1], 2)
    dfa = build_dfa(ProgressionDFABuilder(), formula, lab.names, lab.label_alphabet)
    return lab, PrunedDFA(dfa, lab.feasible)


def check_sound(lab, pruned, q, R, branches, rng):
    """Every sampled point of R lies in the branch of the successor its label leads to."""
    pts = R.sample(4000, rng)
    for p, sym in zip(pts, lab.labels(pts), strict=True):
        dst = pruned.dfa.step(q, sym)
        assert dst in branches and sym in branches[dst].symbols
        assert branches[dst].set.contains_points(p[None])[0], (p, dst)


def test_a_zonotope_union_straddling_a_boundary_splits_per_piece(rng):
    lab, pruned = setup()
    q = pruned.dfa.step(pruned.dfa.initial, frozenset())
    G = np.tile(np.diag([0.2, 0.2])[None], (3, 1, 1))
    R = ZonotopeUnion([[2.5, 0.5], [1.0, 0.5], [2.0, 0.5]], G)  # inside l1, disjoint from all, straddling l1's edge
    branches = split(lab, pruned, q, R)
    into_l1 = pruned.dfa.step(q, frozenset({"l1"}))
    assert set(branches) == {q, into_l1}
    # the inside piece exactly; the straddler (x in [1.8, 2.2]) cut at l1's edge x = 2 into its two halves
    assert np.allclose(branches[into_l1].set.centers, [[2.5, 0.5], [2.1, 0.5]])
    assert np.allclose(branches[q].set.centers, [[1.0, 0.5], [1.9, 0.5]])
    assert np.allclose(branches[q].set.piece_bounds([0])[1][1], 2.0) and np.allclose(
        branches[into_l1].set.piece_bounds([0])[0][1], 2.0
    )
    assert branches[into_l1].symbols == {frozenset({"l1"})} and branches[q].symbols == {frozenset()}
    check_sound(lab, pruned, q, R, branches, rng)


def test_a_piece_surely_in_one_cell_keeps_its_zonotope_and_a_rotated_one_is_tested_exactly(rng):
    lab, pruned = setup()
    q = pruned.dfa.step(pruned.dfa.initial, frozenset())
    # a thin diagonal zonotope whose bounding box meets l1 while the zonotope itself does not
    z = Zonotope([1.55, 1.55], [[0.4], [-0.4]])
    assert not z.is_inside_box([2, 0], [3, 1]) and z.bounds()[1][0] > 1.9
    branches = split(lab, pruned, q, z)
    assert set(branches) == {q} and branches[q].set is z
    check_sound(lab, pruned, q, z, branches, rng)


def test_a_box_is_cut_by_the_region_its_symbol_requires(rng):
    lab, pruned = setup()
    q = pruned.dfa.step(pruned.dfa.initial, frozenset())
    R = Box([1.5, 0.2], [2.5, 0.8])
    branches = split(lab, pruned, q, R)
    into_l1 = pruned.dfa.step(q, frozenset({"l1"}))
    assert np.allclose(branches[into_l1].set.lo, [2.0, 0.2]) and np.allclose(branches[into_l1].set.hi, [2.5, 0.8])
    assert branches[q].set is R  # the part outside l1 is not convex: the whole box, soundly
    check_sound(lab, pruned, q, R, branches, rng)


def test_a_box_with_no_point_in_both_regions_drops_that_symbol():
    lab = make_labeller({"a": {"lo": [0, 0], "hi": [1, 1]}, "b": {"lo": [2, 2], "hi": [3, 3]}}, None, [0, 1], 2)
    dfa = build_dfa(ProgressionDFABuilder(), "F a", lab.names, lab.label_alphabet)
    pruned = PrunedDFA(dfa, lab.feasible)
    branches = split(lab, pruned, dfa.initial, Box([0.5, 0.5], [2.5, 2.5]))
    assert all(frozenset({"a", "b"}) not in b.symbols for b in branches.values())


def test_other_sets_go_whole_to_every_possible_successor(rng):
    lab, pruned = setup()
    q = pruned.dfa.step(pruned.dfa.initial, frozenset())
    E = Ellipsoid([2.0, 0.5], np.diag([0.04, 0.04]))
    branches = split(lab, pruned, q, E)
    assert len(branches) == 2 and all(b.set is E for b in branches.values())
    check_sound(lab, pruned, q, E, branches, rng)


def test_merging_zonotopes_is_exact_and_box_reduction_is_sound(rng):
    a = ZonotopeUnion([[0.0, 0.0], [1.0, 0.0]], np.tile(np.eye(2)[None] * 0.3, (2, 1, 1)))
    b = Zonotope([0.0, 2.0], [[0.2, 0.1, 0.0], [0.0, 0.1, 0.3]])
    merged = merge_sets([a, b], max_union_pieces=10)
    assert isinstance(merged, ZonotopeUnion) and len(merged) == 3
    for s in (a, b):
        assert merged.contains_points(s.sample(500, rng)).all()
    between = np.array([[0.5, 1.0]])  # in the hull, not in the union: merging kept the union
    assert not merged.contains_points(between)[0]
    many = ZonotopeUnion(rng.uniform(0, 5, size=(40, 2)), rng.normal(0, 0.1, size=(40, 2, 3)))
    reduced = box_reduce(many, 7)
    assert len(reduced) <= 7 and reduced.contains_points(many.sample(4000, rng)).all()
    assert len(merge_sets([many, many], max_union_pieces=16)) <= 16
    boxes = merge_sets([Box([0, 0], [1, 1]), Ellipsoid([3.0, 3.0], np.eye(2))], max_union_pieces=10)
    assert isinstance(boxes, Box) and np.all(boxes.lo <= [0, 0]) and np.all(boxes.hi >= [4, 4])


def test_good_prefix_states_are_accepting_and_closed():
    lab, pruned = setup("F l1")
    good = good_prefix_states(pruned)
    assert good and good <= pruned.dfa.accepting
    assert all(pruned.dfa.step(q, s) in good for q in good for s in lab.feasible)
    lab, pruned = setup("F l1 & G !l3")  # accepting states, but l3 may still be read from each: no good prefix
    assert pruned.dfa.accepting and not good_prefix_states(pruned)


class Scripted:
    """Backend stub: controller name -> the set every one-step call returns (counts its calls)."""

    name = "scripted"

    def __init__(self, sets):
        self.sets, self.calls = sets, 0

    def reach(self, system, controller, initial_set, t0=0):
        self.calls += 1
        yield self.sets[controller.name]


def problem_with(lab, x0=None):
    x0 = Box([0.0, 0.0], [0.2, 0.2]) if x0 is None else x0
    ctrls = {n: affine_controller(np.eye(2), [0.0, 0.0], name=n) for n in ("xi1", "xi2", "xi3")}
    return Problem(single_integrator(2, 1.0, 1.0), ctrls, lab, x0, FORMULA, {})


def test_a_rejecting_symbol_is_a_failure_with_step_state_and_symbol_on_record():
    lab, pruned = setup()
    backend = Scripted({"xi3": Box([2.5, 2.5], [2.8, 2.8])})  # inside l3 before l2, which !l3 U l2 forbids
    result = TubeVerifier(problem_with(lab), pruned, backend, 10).run({"1": "xi3", "2": "xi3"})
    q0 = pruned.dfa.step(pruned.dfa.initial, frozenset())
    assert isinstance(result, TubeFailure) and result.outcome is Outcome.ENTERS_FORBIDDEN
    assert (result.step, result.state, result.controller, result.symbol) == (1, q0, "xi3", frozenset({"l3"}))
    sink = pruned.dfa.step(q0, frozenset({"l3"}))
    assert f"may read {{l3}}, which moves the DFA to {sink} (rejecting sink)" in result.detail
    assert f"a piece in DFA state {q0} (start) under xi3" in result.detail


def test_leaving_the_workspace_and_the_cap_are_failures():
    lab, pruned = setup()
    q0 = pruned.dfa.step(pruned.dfa.initial, frozenset())
    out = TubeVerifier(problem_with(lab), pruned, Scripted({"xi1": Box([6.5, 0], [7.5, 1])}), 10).run({q0: "xi1"})
    assert out.outcome is Outcome.ENTERS_FORBIDDEN and "leaves the workspace" in out.detail and out.step == 1
    out = TubeVerifier(problem_with(lab), pruned, Scripted({"xi1": Box([0, 0], [0.5, 0.5])}), 5).run({q0: "xi1"})
    assert out.outcome is Outcome.GOAL_NOT_REACHED and out.step == 5 and "horizon cap" in out.detail
    out = TubeVerifier(problem_with(lab, Box([6.5, 0], [7.5, 1])), pruned, Scripted({}), 5).run({})
    assert out.step == 0 and "leaves the workspace" in out.detail


def test_a_mode_map_verifies_through_two_states_and_one_step_reach_is_shared():
    lab, pruned = setup()
    backend = Scripted({"xi1": Box([2.2, 0.2], [2.8, 0.8]), "xi2": Box([5.2, 0.2], [5.8, 0.8])})
    verifier = TubeVerifier(problem_with(lab), pruned, backend, 10)
    first = verifier.run({})
    assert isinstance(first, NeedsMode) and first.snapshot.step == 0
    q0 = first.state
    second = verifier.run({q0: "xi1"}, first.snapshot)
    assert isinstance(second, NeedsMode) and second.snapshot.step == 1
    q1 = second.state
    result = verifier.run({q0: "xi1", q1: "xi2"}, second.snapshot)
    assert result.mode == {q0: "xi1", q1: "xi2"} and result.horizon == 2
    assert result.steps == {q0: (0, 0), q1: (1, 1)}
    assert result.tube.sets_at(2, result.tube.layers[2][0].state)
    calls = backend.calls
    again = verifier.run({q0: "xi1", q1: "xi2"}, second.snapshot)  # same snapshot, same sets: memo hits only
    assert backend.calls == calls and verifier.memo_hits >= 1 and again.horizon == 2


def test_pieces_above_max_pieces_are_merged_per_state():
    lab, pruned = setup()
    q = pruned.dfa.step(pruned.dfa.initial, frozenset())
    v = TubeVerifier(problem_with(lab), pruned, Scripted({}), 10, max_pieces=2)
    from nnltl.compose.tube import Piece

    pieces = [
        Piece(q, Zonotope([0, 0], np.eye(2) * 0.1)),
        Piece(q, Zonotope([1, 0], np.eye(2) * 0.1)),
        Piece("x", Box([0, 0], [1, 1])),
    ]
    merged = v._merge(pieces)
    assert [p.state for p in merged] == [q, "x"] and len(merged[0].set) == 2
    assert v._merge(pieces[:2]) == pieces[:2]


def test_lp_one_step_reach_from_its_own_union_matches_the_stream():
    """The premise of the tube: lp's one-step reach from R_t (a union) is as tight as its multi-step stream."""
    from nnltl_plugins.reach.lp import LPReach

    system = single_integrator(2, 0.5, 1.0)
    ctrl = affine_controller(np.eye(2), [3.0, 1.0], name="xi1", noise=0.2, rng=np.random.default_rng(0), hidden=4)
    backend = LPReach(budget=8)
    stream = backend.reach(system, ctrl, Box([0, 0], [0.5, 0.5]))
    R = next(stream)
    for t in range(1, 6):
        R_stream, R = next(stream), next(iter(backend.reach(system, ctrl, R, t)))
        lo_s, hi_s = R_stream.bounds()
        lo, hi = R.bounds()
        assert np.all(lo >= lo_s - 1e-6 - 1e-3 * (hi_s - lo_s)) and np.all(hi <= hi_s + 1e-6 + 1e-3 * (hi_s - lo_s))


def test_a_witness_point_is_found_only_in_a_zonotope_that_meets_the_box():
    """meets_box is checked against an exact LP (is there xi in [-1, 1]^q with c + G xi in the box?)."""
    from scipy.optimize import linprog

    from nnltl.compose.tube import meets_box

    rng = np.random.default_rng(7)
    found = meeting = 0
    for _ in range(300):
        n, q = int(rng.integers(2, 4)), int(rng.integers(1, 8))
        c, G = rng.normal(0, 1.5, n), rng.normal(0, 0.5, (n, q))
        lo = rng.normal(0, 1.0, n)
        hi = lo + rng.uniform(0.1, 1.0, n)
        res = linprog(np.zeros(q), A_ub=np.r_[G, -G], b_ub=np.r_[hi - c, c - lo], bounds=[(-1, 1)] * q, method="highs")
        meeting += res.status == 0
        if meets_box(c, G, lo, hi):
            found += 1
            assert res.status == 0  # feasible: the witness is a true common point
        if Zonotope(c, G).is_disjoint_from_box(lo, hi):
            assert not meets_box(c, G, lo, hi)
    assert found > 0.4 * meeting  # 32 of 71 here (random shapes); all 1727 straddling pieces of case I's tube


def test_tube_boxes_contain_every_piece_of_their_step_and_state(rng):
    zono = Zonotope([1.0, 2.0], [[0.5, 0.1], [0.0, 0.3]])  # bounds [0.4, 1.6] x [1.7, 2.3]
    tube = Tube(
        [
            [Piece("1", Box([0.0, 0.0], [1.0, 1.0])), Piece("1", zono), Piece("2", Box([-3.0, 5.0], [-2.0, 6.0]))],
            [Piece("2", ZonotopeUnion([[1.0, 2.0], [4.0, 4.0]], [zono.generators, zono.generators]))],
        ]
    )
    boxes = tube.boxes
    assert [sorted(layer) for layer in boxes] == [["1", "2"], ["2"]]
    for t, layer in enumerate(tube.layers):
        for p in layer:
            lo, hi = np.array(boxes[t][p.state]["lo"]), np.array(boxes[t][p.state]["hi"])
            points = p.set.sample(500, rng)
            assert np.all((lo <= points) & (points <= hi))
            plo, phi = p.set.bounds()
            assert np.all(lo < plo) and np.all(phi < hi)  # grown outward
    for state, (lo, hi) in {"1": ([0.0, 0.0], [1.6, 2.3]), "2": ([-3.0, 5.0], [-2.0, 6.0])}.items():
        assert np.allclose(boxes[0][state]["lo"], lo, rtol=0, atol=1e-8) and np.allclose(
            boxes[0][state]["hi"], hi, rtol=0, atol=1e-8
        )
