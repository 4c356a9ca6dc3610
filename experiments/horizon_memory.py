"""Peak memory of one long attempt against the horizon cap, with bounded and with unbounded set traces.

A goal that is never reached (the paper example with `F l2` and l2 mapped to xi1, which drives the
system into l1 and keeps it there) runs every attempt to the cap unless an invariant box stops it.
Each configuration is one CLI run in its own process, measured by /usr/bin/time (peak resident
set size, wall time). Run: python experiments/horizon_memory.py [--caps 100 1000 10000]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

BASE = [
    "+experiment=paper_example",
    'spec.formula="F l2"',
    "+spec.controller_of={l2: xi1}",
    "tracking=none",
    "plots.enabled=false",
]
CONFIGS = {  # name -> overrides
    "keep all sets, no early stop": ["verify.keep_sets=100000", "verify.fixed_point.every=0"],
    "keep_sets=200, no early stop": ["verify.fixed_point.every=0"],
    "defaults (keep_sets=200, fixed point every 20)": [],
}


def measure(cap: int, overrides: list[str], out: Path) -> dict:
    cmd = [
        "/usr/bin/time",
        "-f",
        "%M %e",
        sys.executable,
        "-m",
        "nnltl",
        *BASE,
        f"horizon_cap={cap}",
        *overrides,
        f"hydra.run.dir={out}",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    rss_kb, wall = proc.stderr.strip().splitlines()[-1].split()
    attempt = json.loads((out / "result.json").read_text())["attempts"][0]
    return {
        "rss_mb": int(rss_kb) / 1024,
        "wall_s": float(wall),
        "step": attempt["step"],
        "outcome": attempt["outcome"],
        "reach_s": attempt["reach_seconds"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--caps", type=int, nargs="+", default=[100, 1000, 10000])
    args = parser.parse_args()
    print("| configuration | horizon cap | decided at step | peak RSS MB | wall s | reach s |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for cap in args.caps:  # configurations side by side for each cap
            for k, (name, overrides) in enumerate(CONFIGS.items()):
                r = measure(cap, overrides, Path(tmp) / f"{cap}_{k}")
                print(
                    f"| {name} | {cap} | {r['step']} ({r['outcome']}) | {r['rss_mb']:.0f} | {r['wall_s']:.1f} | {r['reach_s']:.1f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
