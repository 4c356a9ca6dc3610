"""Start-up side by side: wall time of `import nnltl.run.app` and of the bare case1 run, in several checkouts.

    python experiments/startup_bench.py CHECKOUT [CHECKOUT ...] [--repeat 3]

Each CHECKOUT is a folder holding an nnltl/ package (e.g. a `git worktree` of an older commit); the
commands run with that folder as working directory, so its nnltl/ is the one imported. The
checkouts alternate within each repetition; the medians over the repetitions are printed, with the
run's own timings.total and whether torch was imported.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUN = ["-m", "nnltl", "+experiment=case1", "tracking=none", "plots.enabled=false"]
IMPORT = ["-c", "import sys, nnltl.run.app; print('torch' in sys.modules)"]


def timed(cwd: Path, args: list[str]) -> tuple[float, str]:
    """Wall seconds of `python ARGS` run in cwd, and its stdout."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"error: {' '.join(args)} in {cwd} exited {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}")
    return seconds, proc.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkouts", nargs="+", type=Path)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rows: dict[Path, dict[str, list[float]]] = {c: {"import": [], "run": [], "total": []} for c in args.checkouts}
    torch_loaded: dict[Path, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            for c in args.checkouts:
                seconds, out = timed(c, IMPORT)
                rows[c]["import"].append(seconds)
                torch_loaded[c] = out.strip()
                run_dir = Path(tmp) / f"{c.name}-{k}"
                seconds, _ = timed(c, [*RUN, f"hydra.run.dir={run_dir}"])
                rows[c]["run"].append(seconds)
                rows[c]["total"].append(json.loads((run_dir / "result.json").read_text())["timings"]["total"])
    print("| checkout | torch imported | import nnltl.run.app (s) | bare case1 run (s) | its timings.total (s) |")
    print("|---|---|---|---|---|")
    for c, r in rows.items():
        cells = [
            f"{statistics.median(r[key]):.2f} ({', '.join(f'{v:.2f}' for v in r[key])})"
            for key in ("import", "run", "total")
        ]
        print(f"| {c} | {torch_loaded[c]} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
