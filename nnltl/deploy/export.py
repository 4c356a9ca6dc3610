"""Export a verified event-triggered strategy as a deployable bundle: `python -m nnltl.deploy.export RUN_DIR OUT`.

The bundle is a directory:

    OUT/supervisor.json
    OUT/controllers/<name>.onnx      one per controller the mode map uses

supervisor.json (format "nnltl-event-supervisor", version 2):

    formula       the task (for the record)
    mode          {DFA state: controller name}
    steps         {DFA state: {"first": t, "last": t}}: the steps at which the mode runs (from the tube)
    horizon_cap   the run fails when it has not reached a good prefix after reading x_cap
    dfa           {"atoms": [region names, in labelling order], "states", "initial", "accepting",
                   "edges": [[src, dst, [symbol, ...]], ...]}; a symbol is the list of atoms that hold;
                   the edges cover every feasible symbol (result.json's dfa.edges)
    regions       {name: {"lo", "hi", "dims"}}: closed boxes over state dimensions dims
    workspace     {"lo", "hi", "dims"} or null
    initial_set   X0, as a set's config ({"type": "box", "lo", "hi"}, {"type": "ellipsoid", ...}): the
                  supervisor refuses a run that starts outside it
    tube          [{DFA state: {"lo", "hi"}}, ...] per step: boxes containing the verified tube's pieces
                  (result.json's strategy.tube); a run whose state leaves its box is stopped
    system        {"A", "B", "c": per-step stacks, "u_lo", "u_hi"}: the dynamics and the input box
    controllers   {name: {"file": "controllers/<name>.onnx", "sha256": of that file's bytes,
                   "weights_sha256": of the weights in canonical form, "source": {"file", "sha256"}:
                   the file the run verified}}

Only a run whose verdict is `verified` (and whose validation, where one ran, is clean) is exported,
and only when every controller file still has the SHA-256 result.json recorded when the run read
it. Controllers configured as .onnx are copied byte for byte; others (.pt, .pth, .h5) are written as
ONNX with float64 weights, so the deployed network is the verified one (the same weights_sha256).
Loading checks both hashes of every controller. The bundle is written into a temporary folder
beside OUT, read back, then renamed to OUT: a failed export leaves nothing behind.
A run directory is read from result.json (read back as a typed record: an event-triggered strategy, the dfa
section, the controllers' fingerprints) and .hydra/config.yaml (spec regions, workspace, region_dims, initial_set, controllers,
system, horizon_cap).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from nnltl.compose.record import DFAInfo, RecordError, RunRecord, Verdict
from nnltl.compose.supervisor import Supervisor
from nnltl.compose.tube import EventStrategy
from nnltl.errors import ConfigError, run_command, unwritable
from nnltl.problem.automaton import DFA, Guard
from nnltl.problem.network import NNController, file_sha256
from nnltl.problem.plant import LinearSystem
from nnltl.problem.regions import Labeller, Region, spec_labeller
from nnltl.sets import make_set

FORMAT, VERSION = "nnltl-event-supervisor", 2
BUNDLE_FILE = "supervisor.json"


class BundleError(ConfigError):
    """A bundle or run directory that cannot be deployed: malformed, incomplete or not verified."""


class FingerprintMismatch(BundleError):
    """A controller file is not the network that was verified (its SHA-256 or its weights' differ)."""


def dfa_from_dict(d: dict[str, Any] | DFAInfo, atoms: tuple[str, ...]) -> DFA:
    """The DFA of result.json's dfa section (or a bundle's): one exact guard per listed symbol."""
    if isinstance(d, DFAInfo):
        d = d.to_dict()
    transitions: dict[str, list[tuple[Guard, str]]] = {}
    for src, dst, symbols in d["edges"]:
        for sym in symbols:
            unknown = set(sym) - set(atoms)
            if unknown:
                raise BundleError(f"the DFA's symbol {sorted(sym)} names atoms {sorted(unknown)} that are not regions")
            transitions.setdefault(str(src), []).append(
                (Guard("".join("1" if a in sym else "0" for a in atoms)), str(dst))
            )
    return DFA(
        tuple(atoms),
        tuple(str(q) for q in d["states"]),
        str(d["initial"]),
        frozenset(str(q) for q in d["accepting"]),
        transitions,
    )


def load_supervisor(path: str | Path) -> Supervisor:
    """A bundle directory (supervisor.json) or a run directory (result.json + .hydra/config.yaml)."""
    path = Path(path)
    if (path / BUNDLE_FILE).is_file():
        return _from_bundle(path)
    if (path / "result.json").is_file():
        return _from_run_dir(path)[0]
    raise BundleError(f"{path} is neither an export bundle ({BUNDLE_FILE}) nor a run directory (result.json)")


def _from_bundle(path: Path) -> Supervisor:
    file = path / BUNDLE_FILE
    doc = _json(file)
    if doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise BundleError(
            f"{file} is not a {FORMAT} bundle of version {VERSION} (format {doc.get('format')!r}, "
            f"version {doc.get('version')!r}): export the run again"
        )
    try:
        return _bundle_supervisor(path, doc)
    except KeyError as exc:
        raise BundleError(f"{file} is malformed: it has no key {exc.args[0]!r}") from None
    except (TypeError, ValueError, IndexError, AttributeError) as exc:
        raise BundleError(
            f"{file} is malformed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        ) from None


def _bundle_supervisor(path: Path, doc: dict[str, Any]) -> Supervisor:
    """The supervisor a parsed supervisor.json describes, every controller checked by both its hashes."""
    system = doc["system"]
    n = len(system["A"][0])
    regions = [
        Region(name, np.asarray(r["lo"], float), np.asarray(r["hi"], float), tuple(r["dims"]))
        for name, r in doc["regions"].items()
    ]
    ws = doc["workspace"]
    labeller = Labeller(
        regions,
        Region("workspace", np.asarray(ws["lo"], float), np.asarray(ws["hi"], float), tuple(ws["dims"]))
        if ws
        else None,
    )
    if tuple(doc["dfa"]["atoms"]) != labeller.names:
        raise BundleError(
            f"the bundle's DFA atoms {doc['dfa']['atoms']} differ from its regions {list(labeller.names)}"
        )
    controllers = {}
    for name, entry in doc["controllers"].items():
        controllers[name] = NNController.load(name, path / entry["file"])
        check_fingerprint(controllers[name], entry, f"the bundle's {entry['file']}")
    if controllers and next(iter(controllers.values())).in_dim != n:
        raise BundleError(
            f"the bundle's controllers take {next(iter(controllers.values())).in_dim} states, its system has {n}"
        )
    initial_set = make_set(doc["initial_set"])
    if initial_set.dim != n:
        raise BundleError(f"the bundle's initial_set has dimension {initial_set.dim}, its system has {n} states")
    sys_ = LinearSystem.create(system["A"], system["B"], system["u_lo"], system["u_hi"], system["c"])
    return Supervisor(
        dfa_from_dict(doc["dfa"], labeller.names),
        labeller,
        controllers,
        doc["mode"],
        sys_,
        int(doc["horizon_cap"]),
        initial_set,
        doc["tube"],
    )


def check_fingerprint(controller: NNController, recorded: Any, what: str) -> None:
    """FingerprintMismatch unless the bytes controller was read from and its weights have the recorded SHA-256s."""
    if not isinstance(recorded, dict) or not recorded.get("sha256") or not recorded.get("weights_sha256"):
        raise BundleError(
            f"controller {controller.name}: no fingerprint of the verified network is recorded for {what} "
            "(written by an older nnltl?): run the verification again"
        )
    source = controller.source
    if source is None or source.sha256 != recorded["sha256"]:
        raise FingerprintMismatch(
            f"controller {controller.name}: {what} is not the verified file (SHA-256 "
            f"{source.sha256[:12] if source else '?'}... differs from the recorded {recorded['sha256'][:12]}...)"
        )
    if controller.weights_sha256() != recorded["weights_sha256"]:
        raise FingerprintMismatch(
            f"controller {controller.name}: {what} does not hold the verified weights (weights SHA-256 differs)"
        )


def _check_verified(record: RunRecord, where: Path) -> None:
    """BundleError unless the record says verified and its validation, where one ran, is clean."""
    if record.verdict is not Verdict.VERIFIED:
        raise BundleError(f"{where} has verdict {record.verdict.value!r}: only a verified strategy is deployed")
    validation = record.validation
    if validation is not None and validation.samples and not validation.clean:
        raise BundleError(
            f"{where}: Monte-Carlo validation contradicts the verified verdict ({validation.to_dict()}): not deployed"
        )


def _from_run_dir(path: Path) -> tuple[Supervisor, RunRecord, dict[str, str]]:
    """The supervisor of a verified run, its record and its controller files (name -> path), every
    controller file checked against the fingerprints result.json recorded."""
    from omegaconf import DictConfig, OmegaConf

    from nnltl.config.stages import instantiate_stage, resolve_path

    try:
        record = RunRecord.read(path / "result.json")
    except RecordError as exc:
        raise BundleError(str(exc)) from None
    strategy = record.strategy
    if not isinstance(strategy, EventStrategy):
        raise BundleError(
            f"{path / 'result.json'} holds no event-triggered strategy (verdict {record.verdict.value!r})"
        )
    _check_verified(record, path / "result.json")
    config = path / ".hydra" / "config.yaml"
    if not config.is_file():
        raise BundleError(f"{config} is missing: the run's regions, controllers and system are read from it")
    cfg = OmegaConf.load(config)
    if not isinstance(cfg, DictConfig):
        raise BundleError(f"{config} is not a mapping of config groups")
    system = instantiate_stage(cfg.system, "system")
    spec = _mapping(cfg.get("spec"), f"{config}: spec")
    _mapping(cfg.spec.get("regions"), f"{config}: spec.regions")
    labeller = spec_labeller(spec, system.n_states)
    if spec.get("initial_set") is None:
        raise BundleError(f"{config} has no spec.initial_set: the bundle records X0")
    initial_set = make_set(_mapping(cfg.spec.initial_set, f"{config}: spec.initial_set"))
    files = {str(k): str(v) for k, v in _mapping(cfg.get("controllers"), f"{config}: controllers").items()}
    mode = dict(strategy.mode)
    missing = sorted(set(mode.values()) - set(files))
    if missing:
        raise BundleError(f"the mode map uses controller(s) {', '.join(missing)}, which the run's config does not list")
    used = {name: str(resolve_path(files[name])) for name in dict.fromkeys(mode.values())}
    recorded = record.controllers
    controllers = {}
    for name, file in used.items():
        controllers[name] = NNController.load(name, file)
        check_fingerprint(controllers[name], recorded.get(name), file)
    assert record.dfa is not None, "a verified record has its DFA"
    supervisor = Supervisor(
        dfa_from_dict(record.dfa, labeller.names),
        labeller,
        controllers,
        mode,
        system,
        strategy.horizon_cap,
        initial_set,
        strategy.boxes,
    )
    return supervisor, record, used


def export(run_dir: Path, out: Path) -> Path:
    """Write the bundle of the verified run in run_dir to out (a new or empty directory), atomically;
    returns supervisor.json's path."""
    supervisor, record, files = _from_run_dir(run_dir)
    _check_destination(out)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    except OSError as exc:
        raise BundleError(f"cannot write the bundle to {out}: {exc.strerror or exc}") from None
    try:
        tmp.chmod(0o755)
        _write_bundle(tmp, run_dir, supervisor, record, files)
        load_supervisor(tmp)  # the bundle reads back (fingerprints checked)
        os.replace(tmp, out)  # atomic; onto an empty directory too
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError):
            raise BundleError(f"cannot write the bundle to {out}: {exc.strerror or exc}") from None
        raise
    return out / BUNDLE_FILE


def _check_destination(out: Path) -> None:
    """BundleError unless out is a new or empty directory in a folder one can write to."""
    if out.exists() and not out.is_dir():
        raise BundleError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise BundleError(f"{out} exists and is not empty")
    if out.parent.exists() and not out.parent.is_dir():
        raise BundleError(f"{out.parent} is not a folder")
    reason = unwritable(out.parent)
    if reason:
        raise BundleError(f"cannot write the bundle into {out.parent}: {reason}")


def _write_bundle(out: Path, run_dir: Path, supervisor: Supervisor, record: RunRecord, files: dict[str, str]) -> None:
    """supervisor.json and controllers/ in the (empty) directory out."""
    lab, s, initial_set = supervisor.labeller, supervisor.system, supervisor.initial_set
    assert s is not None and initial_set is not None, "_from_run_dir builds the supervisor with both"
    (out / "controllers").mkdir()
    entries = {}
    for name, src in files.items():
        target = out / "controllers" / f"{name}.onnx"
        controller = supervisor.controllers[name]
        source = controller.source
        assert source is not None, "NNController.load records the file it read"
        if Path(src).suffix == ".onnx":
            shutil.copyfile(src, target)
        else:
            save_onnx_float64(controller, target)
        shipped = file_sha256(target)
        if Path(src).suffix == ".onnx" and shipped != source.sha256:
            raise FingerprintMismatch(f"controller {name}: {src} changed while it was exported")
        entries[name] = {
            "file": f"controllers/{name}.onnx",
            "sha256": shipped,
            "weights_sha256": controller.weights_sha256(),
            "source": {"file": src, "sha256": source.sha256},
        }
    assert record.strategy is not None and record.dfa is not None, "_from_run_dir reads a verified record"
    strategy, dfa = record.strategy.to_dict(), record.dfa.to_dict()
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "formula": record.formula,
        "source": str(run_dir),
        "mode": supervisor.mode,
        "steps": strategy["steps"],
        "horizon_cap": supervisor.horizon_cap,
        "dfa": {"atoms": list(lab.names), **{k: dfa[k] for k in ("states", "initial", "accepting", "edges")}},
        "regions": {r.name: _region(r) for r in lab.regions},
        "workspace": _region(lab.workspace) if lab.workspace else None,
        "initial_set": initial_set.to_dict(),
        "tube": strategy["tube"],
        "system": {
            "A": s.A.tolist(),
            "B": s.B.tolist(),
            "c": s.c.tolist(),
            "u_lo": s.u_lo.tolist(),
            "u_hi": s.u_hi.tolist(),
        },
        "controllers": entries,
    }
    (out / BUNDLE_FILE).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def save_onnx_float64(controller: NNController, path: Path) -> None:
    """The controller's ONNX graph with float64 weights, input `x` [batch, n], output `u` [batch, m]."""
    import onnx

    onnx.save(controller.onnx_model(np.float64), str(path))


def _mapping(node: Any, what: str) -> dict[str, Any]:
    """A config node as a plain dict, resolved (a BundleError when it is not a mapping)."""
    from omegaconf import DictConfig, OmegaConf

    value = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else None
    if not isinstance(value, dict):
        raise BundleError(f"{what} is not a mapping")
    return {str(k): v for k, v in value.items()}


def _region(r: Region) -> dict[str, Any]:
    return {"lo": r.lo.tolist(), "hi": r.hi.tolist(), "dims": list(r.dims)}


def _json(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise BundleError(f"cannot read {path}: {exc}") from None
    if not isinstance(doc, dict):
        raise BundleError(f"{path} is not a JSON object")
    return doc


class _Parser(argparse.ArgumentParser):
    """Usage mistakes are bad input: one line (and exit 2 through run_command), not argparse's usage and message."""

    def error(self, message: str) -> NoReturn:
        raise ConfigError(f"{message} (usage: {self.format_usage().strip().removeprefix('usage: ')})")


def main(argv: list[str] | None = None) -> None:
    parser = _Parser(prog="python -m nnltl.deploy.export", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a run directory with result.json and .hydra/config.yaml")
    parser.add_argument("out", type=Path, help="the bundle directory to write (new or empty)")
    args = parser.parse_args(argv)
    print(export(args.run_dir, args.out))


if __name__ == "__main__":
    run_command(main)
