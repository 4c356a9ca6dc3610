"""Event-triggered against time-triggered composition, side by side: the stage times of the same experiment.

    python experiments/event/speed_bench.py [--experiments case1 ...] [--runs 5] [--base BASE_CHECKOUT]

Each run is a fresh process `python -m nnltl +experiment=NAME composition=C tracking=none plots.enabled=false`; the
runs alternate (time, event, time, event, ...; with --base, each checkout's pair in turn), so that both see the same
load. Printed per experiment, checkout and composition: the verdict, the strategy in brief, the validation's summary
and the medians of timings search, reach, validation and total (wall clock) and of the process's CPU time (`cpu`,
user + system, less sensitive to other jobs on the machine); then event / time of each median. With --base
(another copy of the project, e.g. `git archive <commit> | tar -x -C BASE`, run as experiments/parity.py does) it
also says whether both checkouts give the same verdict, strategy and attempts. Exit 1 when they differ.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/ is not a package
from parity import HERE, env_for, essence

COMPOSITIONS = ("time", "event")
STAGES = ("search", "reach", "validation", "total", "cpu")


def run(root: Path, name: str, composition: str, out: Path) -> dict[str, Any]:
    cmd = [
        sys.executable,
        "-m",
        "nnltl",
        f"+experiment={name}",
        f"composition={composition}",
        "tracking=none",
        "plots.enabled=false",
        f"hydra.run.dir={out}",
    ]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, cwd=root, env=env_for(root), capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if not (out / "result.json").is_file():
        raise SystemExit(f"error: {' '.join(cmd[2:])} in {root} wrote no result.json: {proc.stderr.strip()[-300:]}")
    result: dict[str, Any] = json.loads((out / "result.json").read_text())
    # the process's CPU time (user + system), less sensitive than the wall times to other jobs on the machine
    result["timings"]["cpu"] = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return result


def brief(result: dict[str, Any]) -> str:
    strategy = result.get("strategy")
    if isinstance(strategy, dict) and "mode" in strategy:
        return "mode " + ", ".join(f"{q}: {c}" for q, c in strategy["mode"].items())
    if isinstance(strategy, list) and strategy:
        return ", ".join(f"{s['controller']} x{s['horizon']}" for s in strategy)
    return "no strategy"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiments", nargs="*", default=["case1"])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--base", type=Path, default=None)
    args = parser.parse_args()
    roots = {"this checkout": HERE, **({"base": args.base.resolve()} if args.base else {})}
    differ = False
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.experiments:
            results: dict[tuple[str, str], list[dict[str, Any]]] = {}
            for k in range(args.runs):
                for label, root in roots.items():
                    for composition in COMPOSITIONS:
                        out = Path(tmp) / f"{name}-{label.replace(' ', '_')}-{composition}-{k}"
                        results.setdefault((label, composition), []).append(run(root, name, composition, out))
            medians = {}
            for (label, composition), runs in results.items():
                medians[label, composition] = {  # a run that is not verified has no validation: 0 s
                    s: statistics.median(r["timings"].get(s, 0.0) for r in runs) for s in STAGES
                }
                last = runs[-1]
                times = ", ".join(f"{s} {medians[label, composition][s]:.3f} s" for s in STAGES)
                print(
                    f"{name} [{label}] {composition}: {last['verdict']}, {brief(last)}; {times} (medians of {len(runs)})"
                )
                print(f"    validation: {json.dumps(last.get('validation'))}")
            for label in roots:
                ratio = ", ".join(
                    f"{s} {medians[label, 'event'][s] / medians[label, 'time'][s]:.2f}"
                    for s in STAGES
                    if medians[label, "time"][s] > 0
                )
                print(f"{name} [{label}] event / time: {ratio}")
            if args.base:
                for composition in COMPOSITIONS:
                    same = all(
                        essence(a) == essence(b)
                        for a, b in zip(
                            results["this checkout", composition], results["base", composition], strict=True
                        )
                    )
                    differ |= not same
                    print(
                        f"{name} {composition}: same verdict, strategy and attempts as the base: {'yes' if same else 'NO'}"
                    )
            sys.stdout.flush()
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
