"""Every search strategy on the suite of tasks: verdict, reach calls, strategy and times.

Run: python experiments/search_table.py  (prints a markdown table; each row is one in-process run
with tracking, plots and counterexamples off, default reach backend of each experiment).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from hydra import compose, initialize_config_dir

from nnltl.run.app import CONF_DIR, execute

SUITE = ["paper_example", "search_gap", "search_dwell", "case1", "case2", "case3"]
STRATEGIES = ["dfs", "bfs", "exhaustive", "exhaustive search.objective=shortest"]


def main() -> None:
    print("| experiment | search | verdict | strategy (controller x steps) | reach calls | search s | reach s |")
    print("|---|---|---|---|---|---|---|")
    for experiment in SUITE:
        for search in STRATEGIES:
            name, *extra = search.split()
            with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
                cfg = compose(
                    config_name="config",
                    overrides=[
                        f"+experiment={experiment}",
                        f"search={name}",
                        *extra,
                        "tracking=none",
                        "plots.enabled=false",
                        "counterexample.samples=0",
                    ],
                )
            with tempfile.TemporaryDirectory() as tmp:
                _, s = execute(cfg, Path(tmp))
            steps = (
                ", ".join(
                    f"{p['controller']} x{p['horizon']}" + (" (dwell)" if p["from"] == p["to"] else "")
                    for p in s["strategy"]
                )
                or "-"
            )
            t = s["timings"]
            print(
                f"| {experiment} | {search} | {s['verdict']} | {steps} | {s['search']['reach_calls']} | {t['search']:.3f} | {t['reach']:.3f} |"
            )


if __name__ == "__main__":
    main()
