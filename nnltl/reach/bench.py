"""Reachability benchmarks: python -m nnltl.reach.bench benchmark=NAME reach=NAME [reach.SETTING=VALUE ...].

Times a backend's reach computation on a benchmark (median over `runs`, in total and up to
each step), measures the peak memory of one more pass, checks every set against simulated
trajectories and compares the sets' bounding boxes with the true boxes (a reference file, or the
sampled ones). Writes bench.json into the Hydra run dir, prints where it went and one markdown
table row.

A reach computation that fails (the backend raises ReachFailure, e.g. an SDP solver that gives up)
is an outcome, not a crash: one line `bench: reach failed in run R of N at step T: REASON` on
stderr, the record (`failed`: `{pass, step, reason}`, every per-step field up to step T - 1 of the
failed pass) written as usual, and exit status 5 (FAILED_EXIT) once every job has run.

Reference file (`benchmark.reference`): JSON `{"steps": [{"lo": [...], "hi": [...]}, ...]}`, entry
k the box of the true states at t = k + 1 over all state dims (other keys are ignored), at least
`benchmark.steps` entries; a bench.json is one too (its `steps[k].sampled` boxes are read).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
import tracemalloc
from collections.abc import Iterator
from itertools import islice
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from nnltl.checks import fits_in_memory, flag, integer, integers, number
from nnltl.config.environment import blas_threads
from nnltl.config.nodes import plain_dict
from nnltl.config.paths import CONF_DIR, PROJECT_ROOT
from nnltl.config.settings import register_schemas
from nnltl.config.stages import instantiate_stage
from nnltl.errors import ConfigError, hydra_command, run_command
from nnltl.problem.network import NNController
from nnltl.problem.plant import check_compatible
from nnltl.reach.backend import ReachFailure
from nnltl.sets import ConvexSet, make_set

HEADER = "| benchmark | backend | seconds | error at T | max width ratio | sound |\n|---|---|---|---|---|---|"
FAILED_EXIT = 5  # the exit status of a command in which a reach computation failed (bad input is 2)
_failures: list[str] = []  # the failure line of each job of this process whose reach computation failed (cli)


class BenchFailure(ReachFailure):
    """A reach computation of the benchmark failed: `failed` says in which pass, at which step and why;
    `record` (set by run) is the benchmark's record up to the step before."""

    def __init__(self, failed: dict[str, Any]):
        super().__init__(f"reach failed in {failed['pass']} at step {failed['step']}: {failed['reason']}")
        self.failed = failed
        self.record: dict[str, Any] | None = None


def _path(value: str) -> Path:
    p = Path(value)
    return p if p.is_absolute() else PROJECT_ROOT / p


def _reference_boxes(bench: DictConfig, n: int) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """The true boxes per step over all n dims from the benchmark's reference file (None without one)."""
    if bench.get("reference") is None:
        return None
    path = _path(bench.reference)
    if not path.is_file():
        raise ConfigError(f"benchmark.reference: file not found: {path}")
    steps = json.loads(path.read_text()).get("steps")
    if not isinstance(steps, list) or len(steps) < bench.steps:
        raise ConfigError(
            f"benchmark.reference {path} has {len(steps or [])} steps, the benchmark asks for {bench.steps}"
        )
    boxes = []
    for k, entry in enumerate(steps[: bench.steps]):
        box = entry.get("sampled", entry) if isinstance(entry, dict) else {}
        lo, hi = (np.asarray(box.get(key, []), float) for key in ("lo", "hi"))
        if lo.shape != (n,) or hi.shape != (n,) or not np.all(np.isfinite(lo) & np.isfinite(hi) & (lo <= hi)):
            raise ConfigError(f"benchmark.reference {path}: step {k + 1} needs finite lo <= hi of length {n}")
        boxes.append((lo, hi))
    return boxes


def _sets(backend: Any, system: Any, controller: NNController, x0: Any, steps: int, where: str) -> Iterator[ConvexSet]:
    """R_1..R_steps of one reach pass; a ReachFailure is a BenchFailure naming the pass (`where`) and the step."""
    produced = 0
    try:
        for s in islice(backend.reach(system, controller, x0), steps):
            produced += 1
            yield s
    except ReachFailure as exc:
        raise BenchFailure({"pass": where, "step": produced + 1, "reason": str(exc).splitlines()[0]}) from exc


def _peak_mib(sets: Iterator[ConvexSet]) -> float:
    """Peak traced memory (MiB) of one reach pass that keeps only each set's bounding box."""
    tracemalloc.start()
    try:
        for s in sets:
            s.bounds()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def _box(lo: np.ndarray, hi: np.ndarray) -> dict[str, list[float]]:
    return {"lo": lo.tolist(), "hi": hi.tolist()}


def run(cfg: DictConfig) -> dict[str, Any]:
    """The benchmark's record: backend, settings, seconds, peak memory, sound, and per step the error, width
    ratios and the reach, sampled (and reference) boxes, measured with the BLAS threads of a run (blas_threads).
    A failed reach computation raises BenchFailure with the record up to it (`failed`; a failed timed run's own
    sets and times, `seconds` None)."""
    with blas_threads(cfg.get("blas_threads")):
        return _record(cfg)


def _record(cfg: DictConfig) -> dict[str, Any]:
    bench = cfg.benchmark
    runs, steps = integer("runs", cfg.runs, least=1), integer("benchmark.steps", bench.steps, least=1)
    samples, seed = integer("samples", cfg.samples, least=1), integer("seed", cfg.seed)
    progress_every, memory = number("progress_every", cfg.progress_every, least=0.0), flag("memory", cfg.memory)
    system = instantiate_stage(bench.system, "benchmark.system")
    controller = NNController.load(bench.name, _path(bench.controller))
    check_compatible(system, [(controller.name, controller.in_dim, controller.out_dim)])
    x0 = make_set(plain_dict(bench.initial_set, "benchmark.initial_set"))
    backend = instantiate_stage(cfg.reach, "reach")
    backend.check_controller(controller)
    dims = integers("benchmark.dims", bench.dims)
    if not dims or not all(0 <= d < system.n_states for d in dims):
        raise ConfigError(f"benchmark.dims must be state indices in 0..{system.n_states - 1}, got {dims}")
    widest = max(layer.W.shape[0] for layer in controller.layers())
    fits_in_memory(
        "samples", samples, 8 * (system.n_states * (steps + 1) + 2 * widest), "sampled trajectory"
    )  # all steps kept
    reference = _reference_boxes(bench, system.n_states)

    seconds: list[float] = []
    marks: list[list[float]] = []  # per run: the seconds until each set was produced
    sets: list[ConvexSet] = []
    failure: BenchFailure | None = None
    try:
        for run_index in range(runs):
            mark: list[float] = []
            start, sets, shown = time.perf_counter(), [], 0.0
            marks.append(mark)
            for s in _sets(backend, system, controller, x0, steps, f"run {run_index + 1} of {runs}"):
                sets.append(s)
                mark.append(time.perf_counter() - start)  # seconds until R_t was produced
                if mark[-1] - shown >= progress_every:  # long runs show where they are (stderr, not timed)
                    shown = mark[-1]
                    print(
                        f"bench: run {run_index + 1}/{runs}, step {len(sets)}/{steps}, {shown:.1f} s",
                        file=sys.stderr,
                        flush=True,
                    )
            seconds.append(mark[-1])
        peak = _peak_mib(_sets(backend, system, controller, x0, steps, "the memory pass")) if memory else None
    except BenchFailure as exc:
        failure, peak = exc, None
        if len(seconds) < runs:  # a timed run failed: the record is that run's, up to its last set
            seconds, marks = [], marks[-1:]

    traj = system.simulate(controller, x0.sample(samples, np.random.default_rng(seed)), steps)
    if sets and marks[-1][-1] >= progress_every:
        print(f"bench: checking {samples} simulated trajectories against the {steps} sets", file=sys.stderr, flush=True)
    sound = all(bool(s.contains_points(traj[k + 1]).all()) for k, s in enumerate(sets))
    error, width_ratio, sampled_ratio, boxes, excess = [], [], [], [], -np.inf
    for k, s in enumerate(sets):
        lo, hi = s.bounds()
        s_lo, s_hi = traj[k + 1].min(axis=0), traj[k + 1].max(axis=0)
        r_lo, r_hi = (s_lo, s_hi) if reference is None else reference[k]
        w, s_w, r_w = (hi - lo)[dims], (s_hi - s_lo)[dims], (r_hi - r_lo)[dims]
        error.append(float((np.prod(w) - np.prod(r_w)) / np.prod(r_w)))
        width_ratio.append(float(np.max(w / r_w)))
        sampled_ratio.append(float(np.max(w / s_w)))
        excess = max(excess, float(np.max(np.r_[lo - r_lo, r_hi - hi])))
        step = {"t": k + 1, "reach": _box(lo, hi), "sampled": _box(s_lo, s_hi)}
        boxes.append(step if reference is None else {**step, "reference": _box(r_lo, r_hi)})
    record = {
        "benchmark": bench.name,
        "backend": backend.name,
        "settings": backend.settings(),
        "blas_threads": cfg.get("blas_threads"),  # BLAS threads while measured (null: the library's default)
        "controller": {
            "file": str(bench.controller),
            "hidden": [layer.W.shape[0] for layer in controller.layers()[:-1]],
        },
        "reference": None if reference is None else str(bench.reference),
        "seconds": statistics.median(seconds) if seconds else None,
        "step_seconds": [statistics.median(m[k] for m in marks) for k in range(len(sets))],  # cumulative, per step
        "peak_mib": peak,
        "error": error,  # box volume on dims against the reference boxes (the sampled ones without a reference)
        "sound": sound,  # every simulated state in its set
        # how far a reference box sticks out of the set's box, worst dim and step (<= 0: inside; a sound set
        # contains the true states, so more than the reference's own rounding would be a soundness bug)
        "reference_excess": excess if reference is not None and sets else None,
        "width_ratio": width_ratio,  # largest set / reference width on dims, per step
        "sampled_width_ratio": sampled_ratio,  # the same against the sampled boxes
        "steps": boxes,
    }
    if failure is None:
        return record
    failure.record = {**record, "failed": failure.failed}
    raise failure


def markdown_row(record: dict[str, Any]) -> str:
    """The record as a row under HEADER; a failed timed run shows `failed at step T` for its time and error."""
    failed = record.get("failed") if record["seconds"] is None else None
    seconds = "-" if failed else f"{record['seconds']:.4f}"
    error = f"failed at step {failed['step']}" if failed else f"{record['error'][-1]:.4g}"
    ratio = f"{max(record['width_ratio']):.4f}" if record["width_ratio"] else "-"
    return f"| {record['benchmark']} | {record['backend']} | {seconds} | {error} | {ratio} | {'yes' if record['sound'] else 'NO'} |"


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="bench")
def main(cfg: DictConfig) -> None:
    """Hydra entry: bad input is one line `error: ...` and exit 2 (run_command here for what the run finds,
    nnltl.errors.hydra_command around it for what Hydra rejects while composing)."""
    run_command(lambda: report(cfg))


def report(cfg: DictConfig) -> None:
    """One job: the record written; a failed reach computation is its one line on stderr, kept for cli's exit status."""
    try:
        record = run(cfg)
    except BenchFailure as exc:
        print(f"bench: {exc}", file=sys.stderr, flush=True)
        _failures.append(str(exc))
        assert exc.record is not None  # run sets it before it raises
        record = exc.record
    write_record(record)


def cli() -> None:
    """python -m nnltl.reach.bench: every job runs (-m included); exit FAILED_EXIT when a reach computation failed in one."""
    _failures.clear()
    register_schemas()
    hydra_command(main)
    if _failures:
        sys.exit(FAILED_EXIT)


def write_record(record: dict[str, Any]) -> None:
    """bench.json into the Hydra run dir; then where it went and the markdown table row."""
    out = Path(HydraConfig.get().runtime.output_dir) / "bench.json"
    out.write_text(json.dumps(record, indent=1))
    print(f"wrote {out}")
    print(HEADER)
    print(markdown_row(record))


if __name__ == "__main__":
    cli()
