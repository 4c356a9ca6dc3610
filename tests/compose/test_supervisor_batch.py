"""The supervisor's batched simulation gives every run exactly the outcome it has alone (status, end step, DFA states):
on case I and on the planar gate task, under good and deliberately bad mode maps, a tube shrunk to be left, short
horizon caps, starts outside X0 and the workspace and non-finite starts, so every status occurs. The states agree to
round-off only: a network evaluated on a batch (a BLAS matrix product) rounds differently from one row, by about
1e-15 for case I's networks."""

import itertools

import numpy as np
import pytest

from nnltl.compose.supervisor import Status, Supervisor
from nnltl.config.stages import instantiate_stage
from nnltl.problem.automaton import PrunedDFA, build_dfa, good_prefix_states
from nnltl.run.orchestrator import build_problem
from tests.helpers import cfg_for, gate_problem


def case1():
    cfg = cfg_for("+experiment=case1", "composition=event", "tracking=none", "plots.enabled=false")
    problem = build_problem(cfg)
    lab = problem.labeller
    dfa = build_dfa(instantiate_stage(cfg.dfa, "dfa"), problem.formula, lab.names, lab.label_alphabet)
    return problem, dfa, 60


def gate():
    problem, dfa, _ = gate_problem(controller_of={"gate": "xi2"})
    return problem, dfa, 40


def starts(problem, rng, k):
    """Samples of X0 and, among them, starts outside X0 (inside the workspace), at each region's centre (case I's
    l3 and l4 are read by the rejecting sink), outside the workspace and NaN."""
    x0 = problem.initial_set.sample(k, rng)
    lo, hi = problem.initial_set.bounds()
    x0[: k // 8] = lo - 0.3 * (hi - lo) - 1e-3  # beyond X0's box
    for i, region in enumerate(problem.labeller.regions, start=k // 8):
        x0[i, list(region.dims)] = (region.lo + region.hi) / 2
    x0[-1] = np.full(x0.shape[1], 1e3)  # beyond the workspace
    x0[-2, 0] = np.nan
    return x0


def shrunk_tube(supervisor, x0):
    """Per step and DFA state, a box around the middle of the states a run of the same map visits: runs leave it."""
    run = supervisor.simulate(x0)
    tube = []
    for t in range(len(run.dfa_states)):
        layer = {}
        for q in {s for s in run.dfa_states[t] if s is not None}:
            pts = run.states[t, run.dfa_states[t] == q]
            pts = pts[np.isfinite(pts).all(axis=1)]
            if len(pts):
                layer[q] = {
                    "lo": np.percentile(pts, 10, axis=0).tolist(),
                    "hi": np.percentile(pts, 90, axis=0).tolist(),
                }
        tube.append(layer)
    return tube


def mode_maps(problem, dfa):
    """Every map of the configured controllers over the states that need one, and maps of the initial state alone."""
    pruned = PrunedDFA(dfa, problem.labeller.feasible)
    good = good_prefix_states(pruned)
    needed = [q for q in dfa.states if q not in good and not pruned.is_rejecting_sink(q)]
    full = [
        dict(zip(needed, combo, strict=True)) for combo in itertools.product(problem.controllers, repeat=len(needed))
    ]
    return full + [{dfa.initial: c} for c in problem.controllers]


def same_states(a, b):
    return a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=1e-12, equal_nan=True)


def alone(supervisor, x):
    """One run through the per-step API: its states, DFA states and status."""
    states, dfa_states, u = [], [], supervisor.reset(x)
    states.append(x), dfa_states.append(supervisor.state)
    while u is not None:
        x = supervisor.system.step(x[None], u[None], supervisor.t)[0]
        u = supervisor.step(x)
        states.append(x), dfa_states.append(supervisor.state)
    return np.array(states), dfa_states, supervisor.status


@pytest.mark.parametrize("task", [gate, case1])
def test_a_batch_gives_each_run_its_own_outcome(task, rng):
    problem, dfa, cap = task()
    x0 = starts(problem, rng, 48)
    seen = set()
    for mode in mode_maps(problem, dfa):
        plain = Supervisor(dfa, problem.labeller, problem.controllers, mode, problem.system, cap)
        tube = shrunk_tube(plain, problem.initial_set.sample(48, rng))
        for horizon_cap, with_x0, with_tube in ((cap, True, False), (cap, False, True), (4, True, False)):
            sup = Supervisor(
                dfa,
                problem.labeller,
                problem.controllers,
                mode,
                problem.system,
                horizon_cap,
                problem.initial_set if with_x0 else None,
                tube if with_tube else None,
            )
            batch = sup.simulate(x0)
            for i, x in enumerate(x0):
                one = sup.simulate(x[None])
                end = batch.end_step[i]
                assert one.status == [batch.status[i]] and one.end_step[0] == end
                assert same_states(one.states[:, 0], batch.states[: end + 1, i])
                assert list(one.dfa_states[:, 0]) == list(batch.dfa_states[: end + 1, i])
                if i % 6 == 0:  # and through reset/step, as deployed
                    states, dfa_states, status = alone(sup, x)
                    assert status is batch.status[i] and sup.t == end
                    assert same_states(states[: end + 1], batch.states[: end + 1, i])
                    assert dfa_states[: end + 1] == list(batch.dfa_states[: end + 1, i])
            seen |= set(batch.status)
    pruned = PrunedDFA(dfa, problem.labeller.feasible)
    possible = set(Status) - {Status.RUNNING}
    if not any(pruned.is_rejecting_sink(q) for q in dfa.states):
        possible.discard(Status.REJECTED)  # the gate's task has no rejecting sink
    assert seen == possible, sorted(possible - seen)
