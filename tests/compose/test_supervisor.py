"""The supervisor: one run and the batch agree, statuses, validation catches an unsound tube, export: round trip,
fingerprints, verdicts, X0 and invalid states, malformed bundles, destinations."""

import errno
import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from nnltl.compose.event_validation import validate_event, validate_strategy
from nnltl.compose.record import DFAInfo, RunRecord, Verdict
from nnltl.compose.supervisor import Status, Supervisor
from nnltl.compose.tube import Tube
from nnltl.config.paths import PROJECT_ROOT
from nnltl.deploy.export import BundleError, FingerprintMismatch, export, load_supervisor, save_onnx_float64
from nnltl.errors import ConfigError
from nnltl.problem.automaton import PrunedDFA
from nnltl.problem.network import NNController
from nnltl.run.orchestrator import controller_record
from nnltl.sets import Box
from nnltl_plugins.composition.event import EventTriggered
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import GATE_REGIONS, gate_problem

REPLAY = PROJECT_ROOT / "experiments" / "event" / "replay.py"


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
    shrunk = Tube(
        [[type(p)(p.state, Box.from_center(p.set.center, 1e-3)) for p in layer] for layer in strategy.tube.layers]
    )
    bad = validate_event(
        supervisor_of(problem, dfa, strategy),
        problem.initial_set,
        type(strategy)(strategy.mode, strategy.steps, strategy.horizon, strategy.horizon_cap, shrunk),
        500,
        rng,
    )
    assert not bad.clean and bad.outside_tube > 0 and bad.done == 500


def fake_run_dir(tmp_path, problem, dfa, strategy, pruned_edges, suffix=".pt", **result_keys):
    """A run directory as the orchestrator writes it: result.json (event strategy, dfa, the controllers' fingerprints,
    recorded from the files as read) + .hydra/config.yaml; result_keys override result.json's keys."""
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    files = {}
    for name, c in problem.controllers.items():
        files[name] = str(tmp_path / f"{name}{suffix}")
        c.save_torch(files[name]) if suffix == ".pt" else save_onnx_float64(c, Path(files[name]))
    cfg = {
        "horizon_cap": strategy.horizon_cap,
        "controllers": files,
        "system": {"_target_": "nnltl.problem.plant.single_integrator", "n": 2, "dt": 0.5, "u_max": 0.4},
        "spec": {
            "formula": problem.formula,
            "region_dims": [0, 1],
            "regions": GATE_REGIONS,
            "workspace": {"lo": [-1, -1], "hi": [7, 5]},
            "initial_set": problem.initial_set.to_dict(),
        },
    }
    (run / ".hydra" / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(cfg)))
    info = DFAInfo(list(dfa.states), dfa.initial, dfa.initial, sorted(dfa.accepting), [], pruned_edges, [], [])
    record = RunRecord(
        Verdict.VERIFIED,
        formula=problem.formula,
        strategy=strategy,
        root=dfa.initial,
        dfa=info,
        composition="event",
        controllers={name: controller_record(NNController.load(name, f)) for name, f in files.items()},
    )
    result = {**record.to_dict(), **result_keys}
    (run / "result.json").write_text(json.dumps(result))
    return run


@pytest.fixture
def run_dir(gate, tmp_path):
    """Makes fake run directories of the verified gate strategy (controllers as .pt, or suffix=".onnx"; other result keys)."""
    problem, dfa, strategy = gate
    pruned = PrunedDFA(dfa, problem.labeller.feasible)
    edges = [[s, d, sorted(sorted(sym) for sym in e.symbols)] for (s, d), e in sorted(pruned.edges.items())]
    return lambda where=tmp_path, **keys: fake_run_dir(where, problem, dfa, strategy, edges, **keys)


def one_line_error(*args: str) -> str:
    """Run a command that must fail on bad input: exit 2 and one line `error: ...` on stderr; that line."""
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=PROJECT_ROOT, timeout=600)
    assert proc.returncode == 2 and proc.stderr.startswith("error: ") and len(proc.stderr.splitlines()) == 1, (
        proc.stderr
    )
    return proc.stderr


def test_export_bundle_round_trip_runs_exactly_the_verified_supervisor(gate, run_dir, tmp_path, rng):
    problem, dfa, strategy = gate
    run = run_dir()
    bundle = tmp_path / "bundle"
    export(run, bundle)
    assert sorted(p.name for p in (bundle / "controllers").iterdir()) == ["xi2.onnx"]
    x0 = problem.initial_set.sample(300, rng)
    reference = supervisor_of(problem, dfa, strategy).simulate(x0)
    for where in (run, bundle):
        loaded = load_supervisor(where)
        again = loaded.simulate(x0)
        assert again.status == reference.status and np.array_equal(again.states, reference.states, equal_nan=True)
    doc = json.loads((bundle / "supervisor.json").read_text())
    assert doc["mode"] == strategy.mode and doc["dfa"]["atoms"] == list(problem.labeller.names)
    assert doc["initial_set"] == problem.initial_set.to_dict()
    entry = doc["controllers"]["xi2"]
    assert entry["sha256"] == hashlib.sha256((bundle / entry["file"]).read_bytes()).hexdigest()
    assert (
        entry["weights_sha256"] == problem.controllers["xi2"].weights_sha256()
    )  # .pt -> float64 ONNX: the same weights
    assert entry["source"]["sha256"] == json.loads((run / "result.json").read_text())["controllers"]["xi2"]["sha256"]
    with pytest.raises(ConfigError, match="not empty"):
        export(run, bundle)


def test_an_onnx_controller_ships_byte_for_byte_and_a_change_during_export_is_caught(run_dir, tmp_path, monkeypatch):
    run = run_dir(suffix=".onnx")
    export(run, tmp_path / "bundle")
    assert (tmp_path / "bundle" / "controllers" / "xi2.onnx").read_bytes() == (tmp_path / "xi2.onnx").read_bytes()

    def copy_of_a_rewritten_file(src, dst):  # rewritten between its check and its copy: other bytes, the same weights
        import onnx

        model = onnx.load(src)
        model.doc_string = "rewritten"
        onnx.save(model, dst)

    monkeypatch.setattr("nnltl.deploy.export.shutil.copyfile", copy_of_a_rewritten_file)
    with pytest.raises(FingerprintMismatch, match="changed while it was exported"):
        export(run, tmp_path / "again")
    assert not (tmp_path / "again").exists() and not list(tmp_path.glob(".again*"))


def test_a_controller_file_replaced_after_the_run_is_neither_exported_nor_loaded(gate, run_dir, tmp_path):
    problem, _, _ = gate
    run = run_dir()
    problem.controllers["xi1"].save_torch(tmp_path / "xi2.pt")  # another network in the verified file's place
    with pytest.raises(FingerprintMismatch, match=re.escape("xi2.pt is not the verified file")):
        export(run, tmp_path / "bundle")
    with pytest.raises(FingerprintMismatch):
        load_supervisor(run)
    assert not (tmp_path / "bundle").exists()
    assert "is not the verified file" in one_line_error("-m", "nnltl.deploy.export", str(run), str(tmp_path / "bundle"))


def test_a_bundle_whose_controller_was_replaced_is_refused(gate, run_dir, tmp_path):
    problem, _, _ = gate
    bundle = tmp_path / "bundle"
    export(run_dir(), bundle)
    save_onnx_float64(
        NNController("xi2", problem.controllers["xi1"].affine_layers()), bundle / "controllers" / "xi2.onnx"
    )
    with pytest.raises(FingerprintMismatch, match=re.escape("controllers/xi2.onnx is not the verified file")):
        load_supervisor(bundle)
    assert "is not the verified file" in one_line_error(str(REPLAY), str(bundle), "--runs", "1")


def test_only_a_verified_and_cleanly_validated_run_is_exported(run_dir, tmp_path):
    refuted = run_dir(tmp_path / "a", verdict="error")  # validation refuted it, the strategy is still recorded
    with pytest.raises(BundleError, match="verdict 'error'"):
        export(refuted, tmp_path / "a" / "bundle")
    dirty = run_dir(
        tmp_path / "b",
        validation={
            "samples": 100,
            "done": 99,
            "rejected": 1,
            "left_workspace": 0,
            "horizon_cap": 0,
            "no_mode": 0,
            "outside_tube": 0,
        },
    )
    with pytest.raises(BundleError, match="validation contradicts"):
        export(dirty, tmp_path / "b" / "bundle")
    unrecorded = run_dir(tmp_path / "c", controllers={})  # a run that recorded no fingerprints
    with pytest.raises(BundleError, match="no fingerprint"):
        export(unrecorded, tmp_path / "c" / "bundle")
    assert not any((tmp_path / d / "bundle").exists() for d in "abc")


def test_the_bundle_supervisor_refuses_states_it_cannot_vouch_for(run_dir, tmp_path):
    bundle = tmp_path / "bundle"
    export(run_dir(), bundle)
    sup = load_supervisor(bundle)
    assert sup.reset(np.array([0.3, 2.0])) is not None and sup.status is Status.RUNNING  # inside X0
    assert sup.reset(np.array([3.5, 3.5])) is None and sup.status is Status.OUTSIDE_X0  # in the workspace, not in X0
    assert sup.reset(np.array([0.6 + 1e-9, 2.0])) is None and sup.status is Status.OUTSIDE_X0  # just past X0's face
    for bad in (np.array([np.nan, 2.0]), np.array([0.3, np.inf]), np.array([0.3]), np.zeros((2, 2)), "x", None):
        assert sup.reset(bad) is None and sup.status is Status.INVALID_STATE
    assert sup.reset(np.array([0.3, 2.0])) is not None
    assert sup.step(np.array([np.nan, 2.0])) is None and sup.status is Status.INVALID_STATE
    assert sup.step(np.array([0.3, 2.0])) is None  # the run is over
    run = sup.simulate(np.array([[0.3, 2.0], [3.5, 3.5], [np.nan, 0.0]]))
    assert run.status == [Status.DONE, Status.OUTSIDE_X0, Status.INVALID_STATE]
    with pytest.raises(ConfigError, match="shape"):
        sup.simulate(np.zeros((3, 5)))


def test_the_bundle_supervisor_stops_a_run_that_leaves_the_verified_tube(gate, run_dir, tmp_path):
    problem, _, strategy = gate
    bundle = tmp_path / "bundle"
    export(run_dir(), bundle)
    doc = json.loads((bundle / "supervisor.json").read_text())
    assert doc["tube"] == strategy.tube.boxes and len(doc["tube"]) == len(strategy.tube.layers)
    sup = load_supervisor(bundle)
    x = np.array([0.3, 2.0])
    u = sup.reset(x)
    x = problem.system.step(x[None], u[None], 0)[0]
    assert sup.step(x) is not None and sup.status is Status.RUNNING  # the verified model: inside the tube
    pushed = np.array([6.5, 0.0])  # in the workspace, in no region, far from where the tube is at step 2
    assert sup.step(pushed) is None and sup.status is Status.OUTSIDE_TUBE
    box = doc["tube"][2][sup.state]
    assert not np.all((np.array(box["lo"]) <= pushed) & (pushed <= np.array(box["hi"])))


@pytest.mark.parametrize("key", ["mode", "system", "initial_set", "controllers"])
def test_a_bundle_missing_a_key_is_refused_in_one_line(run_dir, tmp_path, key):
    bundle = tmp_path / "bundle"
    export(run_dir(), bundle)
    doc = json.loads((bundle / "supervisor.json").read_text())
    del doc[key]
    (bundle / "supervisor.json").write_text(json.dumps(doc))
    with pytest.raises(BundleError, match=f"has no key '{key}'"):
        load_supervisor(bundle)


def test_a_bundle_missing_a_key_fails_the_command_line_in_one_line(run_dir, tmp_path):
    bundle = tmp_path / "bundle"
    export(run_dir(), bundle)
    doc = json.loads((bundle / "supervisor.json").read_text())
    del doc["dfa"]["edges"]
    (bundle / "supervisor.json").write_text(json.dumps(doc))
    assert "has no key 'edges'" in one_line_error(str(REPLAY), str(bundle), "--runs", "1")


def test_export_checks_its_destination_first(run_dir, tmp_path):
    run = run_dir()
    (tmp_path / "file").write_text("not a folder")
    assert "exists and is not a folder" in one_line_error("-m", "nnltl.deploy.export", str(run), str(tmp_path / "file"))
    assert "is not a folder" in one_line_error("-m", "nnltl.deploy.export", str(run), str(tmp_path / "file" / "bundle"))
    assert (tmp_path / "file").read_text() == "not a folder"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_export_into_a_read_only_folder_fails_in_one_line(run_dir, tmp_path):
    run = run_dir()
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert "cannot write the bundle into" in one_line_error(
            "-m", "nnltl.deploy.export", str(run), str(locked / "bundle")
        )
    finally:
        locked.chmod(0o700)


def test_export_on_a_full_disk_leaves_nothing_behind(run_dir, tmp_path, monkeypatch):
    run = run_dir()
    out = tmp_path / "out"
    out.mkdir()

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))

    monkeypatch.setattr(Path, "write_text", full)  # supervisor.json is written after the controllers
    with pytest.raises(BundleError, match=r"cannot write the bundle to .*: No space left on device"):
        export(run, out / "bundle")
    assert list(out.iterdir()) == []  # no bundle, no partial folder


def test_export_command_line_reports_bad_input_in_one_line(tmp_path):
    one_line_error("-m", "nnltl.deploy.export", str(tmp_path), str(tmp_path / "out"))
