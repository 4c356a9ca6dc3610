"""Re-partitioning the tube: the continuation from a re-cut layer contains every sampled trajectory (by DFA state), a
cover missing a piece and a continuation at the wrong time are caught, and the refinement is used on a loose failure
and not on a real one."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from nnltl.compose.supervisor import Supervisor
from nnltl.compose.tube import EventStrategy, Piece, TubeVerifier
from nnltl.compose.tube_repartition import find_restart
from nnltl.problem.plant import LinearSystem
from nnltl.sets import Zonotope, ZonotopeUnion
from nnltl_plugins.composition.event import EventTriggered
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import gate_problem

GOOD = {"1": "xi2", "2": "xi2"}  # the gate's verified mode map
CAP = 30


def varying_gate(seed: int):
    """The gate problem with a step length that changes from step to step (a time-varying B_t)."""
    problem, dfa, pruned = gate_problem()
    dt = np.random.default_rng(seed).uniform(0.2, 0.8, size=CAP + 1)
    system = LinearSystem.create(np.eye(2), dt[:, None, None] * np.eye(2), [-0.4, -0.4], [0.4, 0.4])
    return replace(problem, system=system), dfa, pruned


def tube_layers(verifier: TubeVerifier, result) -> list[list[Piece]]:
    """The layers of a run's tube: the strategy's, or the failed run's up to its failure."""
    if isinstance(result, EventStrategy):
        return result.tube.layers
    return [list(layer) for layer in verifier.failed[-1].layers]


def escapes(problem, pruned, mode, layers, samples: int = 3000, seed: int = 0) -> int:
    """Sampled states x_t (runs of the supervisor from X0) outside every piece of layer t tagged with their q_t."""
    x0 = problem.initial_set.sample(samples, np.random.default_rng(seed))
    sim = Supervisor(pruned.dfa, problem.labeller, problem.controllers, mode, problem.system, CAP).simulate(x0)
    out = 0
    for t in range(min(len(layers), len(sim.states))):
        for q in {s for s in sim.dfa_states[t] if s is not None}:
            x = sim.states[t][sim.dfa_states[t] == q]
            inside = np.zeros(len(x), dtype=bool)
            for p in layers[t]:
                if p.state == q:
                    inside |= p.set.contains_points(x)
            out += int((~inside).sum())
    return out


def continued(problem, pruned, k: int, cover=lambda live: live, backend=None):
    """The tube under GOOD at budget 4, continued from its layer k with budget 16 (the cover: of the live pieces)."""
    first = TubeVerifier(problem, pruned, LPReach(partition="uniform", budget=4), CAP)
    layers = tube_layers(first, first.run(GOOD))
    assert len(layers) > k + 3
    verifier = TubeVerifier(problem, pruned, backend or LPReach(partition="uniform", budget=16), CAP)
    snapshot = verifier.resume_at(layers, k)
    snapshot = replace(snapshot, live=tuple(cover(list(snapshot.live))))
    return tube_layers(verifier, verifier.run(GOOD, snapshot))


@pytest.mark.parametrize("k", [1, 4])
@pytest.mark.parametrize("seed", [None, 0, 1])  # None: the time-invariant gate; else a time-varying step length
def test_the_continued_tube_contains_every_sampled_trajectory(k, seed):
    problem, _, pruned = gate_problem() if seed is None else varying_gate(seed)
    layers = continued(problem, pruned, k)
    assert escapes(problem, pruned, GOOD, layers) == 0


def drop_piece(live: list[Piece]) -> list[Piece]:
    """The live pieces with the first zonotope of the first union left out: no longer a cover."""
    first = next(i for i, p in enumerate(live) if isinstance(p.set, ZonotopeUnion) and len(p.set) > 1)
    u = live[first].set
    return [
        *live[:first],
        Piece(live[first].state, ZonotopeUnion(u.centers[1:], u.generator_batch[1:])),
        *live[first + 1 :],
    ]


def test_a_cover_missing_a_piece_is_caught():
    problem, _, pruned = gate_problem()
    assert escapes(problem, pruned, GOOD, continued(problem, pruned, 4, cover=drop_piece)) > 0


class WrongTime(LPReach):
    """A backend with a bug: it computes every step with the dynamics of time 0 on."""

    def reach(self, system, controller, initial_set, t0=0):
        return super().reach(system, controller, initial_set, 0)


def test_a_continuation_at_the_wrong_time_is_caught():
    problem, _, pruned = varying_gate(0)
    layers = continued(problem, pruned, 4, backend=WrongTime(partition="uniform", budget=16))
    assert escapes(problem, pruned, GOOD, layers) > 0


class Inflated:
    """lp whose one-step sets are grown by `factor` about each piece's centre (sound, loose); refined: `tighter`."""

    name = "inflated"

    def __init__(self, factor: float, tighter, budget: int = 4):
        self.inner, self.factor, self.tighter = LPReach(partition="uniform", budget=budget), factor, tighter

    def reach(self, system, controller, initial_set, t0=0):
        for R in self.inner.reach(system, controller, initial_set, t0):
            if isinstance(R, Zonotope):
                R = ZonotopeUnion(R.center[None], R.generators[None])
            yield ZonotopeUnion(R.centers, R.generator_batch * self.factor)

    def refined(self):
        return self.tighter

    def repartition_looseness(self):
        return self.tighter.repartition_looseness()

    def settings(self):
        return {"inflated": self.factor}


def test_a_loose_failure_gets_a_restart_and_a_real_one_does_not():
    problem, _, pruned = gate_problem()
    x0 = problem.initial_set.sample(500, np.random.default_rng(0))
    loose = TubeVerifier(problem, pruned, Inflated(1.3, None), CAP)
    assert not isinstance(loose.run(GOOD), EventStrategy)  # the inflated tube fails, though every run is done
    restart = find_restart(problem, pruned, loose.failed, CAP, x0, 1.75)
    assert restart is not None and 0 < restart.step < loose.failed[0].failure.step and restart.looseness > 1.75
    assert restart.run.mode == GOOD and restart.pieces >= 1
    real = TubeVerifier(problem, pruned, LPReach(partition="uniform", budget=4), CAP)
    assert not isinstance(real.run({"1": "xi1"}), EventStrategy)  # xi1 never reaches the gate: the cap, truly
    assert find_restart(problem, pruned, real.failed, CAP, x0, 1.75) is None
    assert find_restart(problem, pruned, real.failed + loose.failed, CAP, x0, 1.75).run is loose.failed[0]
    assert find_restart(problem, pruned, loose.failed, CAP, x0, 0.0) is None  # factor 0: never


@pytest.mark.slow  # > 10 s: the full suite (make test) runs it
def test_the_search_continues_the_loose_run_instead_of_starting_over():
    problem, _, pruned = gate_problem()
    backend = Inflated(1.3, LPReach(partition="uniform", budget=16))
    search = EventTriggered(horizon_cap=CAP)
    out = search.search(problem, pruned, backend, samples=500, rng=np.random.default_rng(0))
    rounds = out.notes["rounds"]
    assert [r["verified"] for r in rounds] == [False, True] and out.strategy.mode == GOOD
    assert rounds[1]["continued"]["mode"] == {"1": "xi2"} and rounds[1]["continued"]["restart_step"] >= 1
    assert escapes(problem, pruned, out.strategy.mode, out.strategy.tube.layers) == 0
    plain = search.search(problem, pruned, backend)  # no samples: the refinement starts over from X0
    assert "continued" not in plain.notes["rounds"][1]
