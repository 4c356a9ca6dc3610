"""Reachability benchmarks: python -m nnltl.bench benchmark=NAME reach=NAME [reach.SETTING=VALUE ...].

Times a backend's reach computation on a benchmark (median over `runs`, in total and up to
each step), measures the peak memory of one more pass, checks every set against simulated
trajectories and compares the sets' bounding boxes with the true boxes (a reference file, or the
sampled ones). Writes bench.json into the Hydra run dir, prints where it went and one markdown
table row.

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
from itertools import islice
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from nnltl.checks import fits_in_memory, flag, integer, integers, number
from nnltl.controllers import NNController
from nnltl.environment import blas_threads
from nnltl.errors import ConfigError, hydra_command, run_command
from nnltl.paths import CONF_DIR, PROJECT_ROOT
from nnltl.sets import make_set
from nnltl.stages import instantiate_stage
from nnltl.systems import check_compatible

HEADER = "| benchmark | backend | seconds | error at T | max width ratio | sound |\n|---|---|---|---|---|---|"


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
        raise ConfigError(f"benchmark.reference {path} has {len(steps or [])} steps, the benchmark asks for {bench.steps}")
    boxes = []
    for k, entry in enumerate(steps[: bench.steps]):
        box = entry.get("sampled", entry) if isinstance(entry, dict) else {}
        lo, hi = (np.asarray(box.get(key, []), float) for key in ("lo", "hi"))
        if lo.shape != (n,) or hi.shape != (n,) or not np.all(np.isfinite(lo) & np.isfinite(hi) & (lo <= hi)):
            raise ConfigError(f"benchmark.reference {path}: step {k + 1} needs finite lo <= hi of length {n}")
        boxes.append((lo, hi))
    return boxes


def _peak_mib(backend: Any, system: Any, controller: NNController, x0: Any, steps: int) -> float:
    """Peak traced memory (MiB) of one reach pass that keeps only each set's bounding box."""
    tracemalloc.start()
    try:
        for s in islice(backend.reach(system, controller, x0), steps):
            s.bounds()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def _box(lo: np.ndarray, hi: np.ndarray) -> dict[str, list[float]]:
    return {"lo": lo.tolist(), "hi": hi.tolist()}


def run(cfg: DictConfig) -> dict[str, Any]:
    """The benchmark's record: backend, settings, seconds, peak memory, sound, and per step the error, width
    ratios and the reach, sampled (and reference) boxes; measured with the BLAS threads of a run (blas_threads)."""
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
    x0 = make_set(OmegaConf.to_container(bench.initial_set, resolve=True))
    backend = instantiate_stage(cfg.reach, "reach")
    dims = integers("benchmark.dims", bench.dims)
    if not dims or not all(0 <= d < system.n_states for d in dims):
        raise ConfigError(f"benchmark.dims must be state indices in 0..{system.n_states - 1}, got {dims}")
    widest = max(W.shape[0] for W, _, _ in controller.affine_layers())
    fits_in_memory("samples", samples, 8 * (system.n_states * (steps + 1) + 2 * widest), "sampled trajectory")  # all steps kept
    reference = _reference_boxes(bench, system.n_states)

    seconds, marks, sets = [], [], []
    for run_index in range(runs):
        start, sets, mark, shown = time.perf_counter(), [], [], 0.0
        for s in islice(backend.reach(system, controller, x0), steps):
            sets.append(s)
            mark.append(time.perf_counter() - start)  # seconds until R_t was produced
            if mark[-1] - shown >= progress_every:  # long runs show where they are (stderr, not timed)
                shown = mark[-1]
                print(f"bench: run {run_index + 1}/{runs}, step {len(sets)}/{steps}, {shown:.1f} s", file=sys.stderr, flush=True)
        seconds.append(mark[-1])
        marks.append(mark)
    peak = _peak_mib(backend, system, controller, x0, steps) if memory else None

    traj = system.simulate(controller, x0.sample(samples, np.random.default_rng(seed)), steps)
    if seconds[-1] >= progress_every:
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
    return {
        "benchmark": bench.name,
        "backend": backend.name,
        "settings": backend.settings(),
        "blas_threads": cfg.get("blas_threads"),  # BLAS threads while measured (null: the library's default)
        "controller": {"file": str(bench.controller), "hidden": [W.shape[0] for W, _, _ in controller.affine_layers()[:-1]]},
        "reference": None if reference is None else str(bench.reference),
        "seconds": statistics.median(seconds),
        "step_seconds": [statistics.median(m[k] for m in marks) for k in range(steps)],  # cumulative, per step
        "peak_mib": peak,
        "error": error,  # box volume on dims against the reference boxes (the sampled ones without a reference)
        "sound": sound,  # every simulated state in its set
        # how far a reference box sticks out of the set's box, worst dim and step (<= 0: inside; a sound set
        # contains the true states, so more than the reference's own rounding would be a soundness bug)
        "reference_excess": excess if reference is not None else None,
        "width_ratio": width_ratio,  # largest set / reference width on dims, per step
        "sampled_width_ratio": sampled_ratio,  # the same against the sampled boxes
        "steps": boxes,
    }


def markdown_row(record: dict[str, Any]) -> str:
    return (
        f"| {record['benchmark']} | {record['backend']} | {record['seconds']:.4f} | {record['error'][-1]:.4g} | "
        f"{max(record['width_ratio']):.4f} | {'yes' if record['sound'] else 'NO'} |"
    )


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="bench")
def main(cfg: DictConfig) -> None:
    """Hydra entry: bad input is one line `error: ...` and exit 2 (run_command here for what the run finds,
    nnltl.errors.hydra_command around it for what Hydra rejects while composing)."""
    run_command(lambda: write_record(run(cfg)))


def write_record(record: dict[str, Any]) -> None:
    """bench.json into the Hydra run dir; then where it went and the markdown table row."""
    out = Path(HydraConfig.get().runtime.output_dir) / "bench.json"
    out.write_text(json.dumps(record, indent=1))
    print(f"wrote {out}")
    print(HEADER)
    print(markdown_row(record))


if __name__ == "__main__":
    hydra_command(main)
