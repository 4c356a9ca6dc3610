"""Side by side: the same experiments and reach benchmarks run by two checkouts of nnltl, compared.

    python experiments/parity.py BASE_CHECKOUT [--experiments case1 gate ...] [--benchmarks quadrotor_30 ...]

BASE_CHECKOUT is another copy of the project (e.g. `git archive <commit> | tar -x -C BASE`); each run is a fresh
process with that copy first on PYTHONPATH (its plugins/ folder reached as `nnltl_plugins` through a symlink the
script makes), interleaved with this checkout's. For every experiment it compares the verdict, the strategy, the DFA
path and each attempt's (edge, controller, outcome, horizon), and prints both runs' `timings.total`; for every
benchmark and backend, the largest difference between the two runs' reach boxes over all steps, and both median times.
Exit 1 when anything differs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parents[1]
EXPERIMENTS = [
    "paper_example",
    "case1",
    "case2",
    "case3",
    "gate",
    "waypoint",
    "search_dwell",
    "search_gap",
    "scaling_seq1",
]
BENCHMARKS = ["double_integrator", "quadrotor_30"]
BACKENDS = ["interval", "lp", "sdp"]


def env_for(root: Path) -> dict[str, str]:
    link = root / "nnltl_plugins"
    if not link.exists():
        link.symlink_to("plugins")
    return {**os.environ, "PYTHONPATH": str(root), "HYDRA_FULL_ERROR": "0"}


def bench_module(root: Path) -> str:
    return "nnltl.reach.bench" if (root / "nnltl" / "reach" / "bench.py").is_file() else "nnltl.bench"


def run_experiment(root: Path, name: str, out: Path) -> dict[str, Any]:
    cmd = [
        sys.executable,
        "-m",
        "nnltl",
        f"+experiment={name}",
        "tracking=none",
        "plots.enabled=false",
        f"hydra.run.dir={out}",
    ]
    subprocess.run(cmd, cwd=root, env=env_for(root), capture_output=True, text=True)
    return json.loads((out / "result.json").read_text())


def essence(result: dict[str, Any]) -> dict[str, Any]:
    attempts = [
        (a.get("from"), a.get("to"), a.get("controller"), a.get("outcome"), a.get("horizon"))
        for a in result.get("attempts", [])
    ]
    return {
        "verdict": result["verdict"],
        "strategy": result.get("strategy"),
        "dfa_path": result.get("dfa_path"),
        "attempts": attempts,
    }


def run_bench(root: Path, benchmark: str, backend: str, out: Path) -> dict[str, Any]:
    cmd = [
        sys.executable,
        "-m",
        bench_module(root),
        f"benchmark={benchmark}",
        f"reach={backend}",
        "runs=3",
        "memory=false",
        f"hydra.run.dir={out}",
    ]
    subprocess.run(cmd, cwd=root, env=env_for(root), capture_output=True, text=True)
    return json.loads((out / "bench.json").read_text())


def boxes(record: dict[str, Any]) -> list[list[float]]:
    return [[*step["reach"]["lo"], *step["reach"]["hi"]] for step in record["steps"]]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", type=Path)
    parser.add_argument("--experiments", nargs="*", default=EXPERIMENTS)
    parser.add_argument("--benchmarks", nargs="*", default=BENCHMARKS)
    args = parser.parse_args()
    base, differ = args.base.resolve(), False
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.experiments:
            old = run_experiment(base, name, Path(tmp) / f"old-{name}")
            new = run_experiment(HERE, name, Path(tmp) / f"new-{name}")
            same = essence(old) == essence(new)
            differ |= not same
            print(
                f"experiment {name}: {old['verdict']} / {new['verdict']}, same verdict, strategy and attempts: "
                f"{'yes' if same else 'NO'}; timings.total {old['timings']['total']:.2f} s / {new['timings']['total']:.2f} s",
                flush=True,
            )
        for benchmark in args.benchmarks:
            for backend in BACKENDS:
                old = run_bench(base, benchmark, backend, Path(tmp) / f"old-{benchmark}-{backend}")
                new = run_bench(HERE, benchmark, backend, Path(tmp) / f"new-{benchmark}-{backend}")
                a, b = boxes(old), boxes(new)
                gap = (
                    max(
                        (abs(x - y) for ra, rb in zip(a, b, strict=True) for x, y in zip(ra, rb, strict=True)),
                        default=0.0,
                    )
                    if len(a) == len(b)
                    else float("inf")
                )
                differ |= gap > 0
                print(
                    f"bench {benchmark} {backend}: {len(a)} / {len(b)} steps, largest box difference {gap:.3g}; "
                    f"reach time (median of 3) {old['seconds']:.4f} s / {new['seconds']:.4f} s",
                    flush=True,
                )
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
