"""The supervisor: one run and the batch agree, statuses, validation catches an unsound tube, export round trip."""

import json

import numpy as np
import pytest
from omegaconf import OmegaConf

from nnltl.errors import ConfigError
from nnltl.event_validation import validate_event, validate_strategy
from nnltl.export import export
from nnltl.paths import PROJECT_ROOT
from nnltl.runtime import Status, Supervisor
from nnltl.sets import Box
from nnltl.tube import Tube
from nnltl_plugins.composition.event import EventTriggered
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import GATE_REGIONS, gate_problem


@pytest.fixture(scope="module")
def gate():
    problem, dfa, pruned = gate_problem(controller_of={"gate": "xi2"})
    out = EventTriggered(horizon_cap=40).search(problem, pruned, LPReach(budget=8))
    assert out.verified
    return problem, dfa, out.strategy


def supervisor_of(problem, dfa, strategy):
    return Supervisor(dfa, problem.labeller, problem.controllers, strategy.mode, problem.system, strategy.horizon_cap)


def test_one_run_and_the_batch_give_the_same_trajectories(gate, rng):
    problem, dfa, strategy = gate
    sup = supervisor_of(problem, dfa, strategy)
    x0 = problem.initial_set.sample(20, rng)
    batch = sup.simulate(x0)
    for i, x in enumerate(x0):
        u, k, path = sup.reset(x), 0, [x]
        while u is not None:
            x = problem.system.step(x[None], u[None], k)[0]
            k += 1
            path.append(x)
            u = sup.step(x)
        assert sup.status is batch.status[i] is Status.DONE and sup.t == batch.end_step[i]
        assert np.array_equal(np.array(path), batch.states[: k + 1, i])
        assert sup.step(x) is None  # the run is over


def test_statuses_left_workspace_and_horizon_cap(gate):
    problem, dfa, strategy = gate
    sup = supervisor_of(problem, dfa, strategy)
    assert sup.reset(np.array([10.0, 0.0])) is None and sup.status is Status.LEFT_WORKSPACE
    u = sup.reset(np.array([0.3, 2.0]))
    assert u is not None and np.all(np.abs(u) <= 0.4)  # clipped to the input box
    short = Supervisor(dfa, problem.labeller, problem.controllers, strategy.mode, problem.system, 3)
    run = short.simulate(np.array([[0.3, 2.0]]))
    assert run.status == [Status.HORIZON_CAP] and run.end_step[0] == 3
    with pytest.raises(ConfigError, match="not given"):
        Supervisor(dfa, problem.labeller, {}, strategy.mode)


def test_the_verified_gate_strategy_validates_and_a_shrunk_tube_is_caught(gate, rng):
    problem, dfa, strategy = gate
    assert validate_strategy(problem, dfa, strategy, 10_000, rng).clean
    shrunk = Tube([[type(p)(p.state, Box.from_center(p.set.center, 1e-3)) for p in layer] for layer in strategy.tube.layers])
    bad = validate_event(supervisor_of(problem, dfa, strategy), problem.initial_set,
                         type(strategy)(strategy.mode, strategy.steps, strategy.horizon, strategy.horizon_cap, shrunk), 500, rng)
    assert not bad.clean and bad.outside_tube > 0 and bad.done == 500


def fake_run_dir(tmp_path, problem, dfa, strategy, pruned_edges):
    """A run directory as the orchestrator will write it: result.json (event strategy, dfa) + .hydra/config.yaml."""
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    files = {}
    for name, c in problem.controllers.items():
        files[name] = str(tmp_path / f"{name}.pt")
        c.save_torch(files[name])
    cfg = {"horizon_cap": strategy.horizon_cap, "controllers": files,
           "system": {"_target_": "nnltl.systems.single_integrator", "n": 2, "dt": 0.5, "u_max": 0.4},
           "spec": {"formula": problem.formula, "region_dims": [0, 1], "regions": GATE_REGIONS,
                    "workspace": {"lo": [-1, -1], "hi": [7, 5]}}}
    (run / ".hydra" / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(cfg)))
    result = {"verdict": "verified", "formula": problem.formula, "strategy": strategy.to_dict(),
              "dfa": {"states": list(dfa.states), "initial": dfa.initial, "accepting": sorted(dfa.accepting),
                      "edges": pruned_edges}}
    (run / "result.json").write_text(json.dumps(result))
    return run


def test_export_bundle_round_trip_runs_exactly_the_verified_supervisor(gate, tmp_path, rng):
    problem, dfa, strategy = gate
    from nnltl.automaton import PrunedDFA

    pruned = PrunedDFA(dfa, problem.labeller.feasible)
    edges = [[s, d, sorted(sorted(sym) for sym in e.symbols)] for (s, d), e in sorted(pruned.edges.items())]
    run = fake_run_dir(tmp_path, problem, dfa, strategy, edges)
    bundle = tmp_path / "bundle"
    export(run, bundle)
    assert sorted(p.name for p in (bundle / "controllers").iterdir()) == ["xi2.onnx"]
    x0 = problem.initial_set.sample(300, rng)
    reference = supervisor_of(problem, dfa, strategy).simulate(x0)
    for where in (run, bundle):
        loaded = Supervisor.load(where)
        again = loaded.simulate(x0)
        assert again.status == reference.status and np.array_equal(again.states, reference.states, equal_nan=True)
    doc = json.loads((bundle / "supervisor.json").read_text())
    assert doc["mode"] == strategy.mode and doc["dfa"]["atoms"] == list(problem.labeller.names)
    with pytest.raises(ConfigError, match="not empty"):
        export(run, bundle)
    problem.controllers["xi1"].save_onnx(bundle / "controllers" / "xi2.onnx")  # a different network in the bundle
    with pytest.raises(ConfigError, match="fingerprint"):
        Supervisor.load(bundle)


def test_export_command_line_reports_bad_input_in_one_line(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "nnltl.export", str(tmp_path), str(tmp_path / "out")],
                          capture_output=True, text=True, cwd=PROJECT_ROOT)
    assert proc.returncode == 2 and proc.stderr.startswith("error: ") and len(proc.stderr.splitlines()) == 1
