"""composition=auto: backend calls that one shared reach cache saves, and auto's cost beside the composition alone.

    python experiments/auto/share.py [CASE ...]   (CASE: case1, gate, case3; default all three)

Per case, interleaved in this process: composition=auto with composition.share_reach=true, the same with
false, then the composition that decides alone (time for case1 and case3, event for gate). Printed per
run: verdict, the deciding composition, per composition its backend reach calls, cache hits / misses and
seconds, and the run's search seconds. With sharing, the event search's calls go through the run's reach
cache: its hits are backend calls saved (without sharing it bypasses the cache and its memo decides).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR
from nnltl.config.settings import register_schemas
from nnltl.run.app import execute

ALONE = {"case1": "time", "gate": "event", "case3": "time"}


def one(case: str, *extra: str) -> dict:
    register_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config", overrides=[f"+experiment={case}", "tracking=none", "plots.enabled=false", *extra]
        )
    with tempfile.TemporaryDirectory() as tmp:
        _, s = execute(cfg, Path(tmp))
    return s


def line(label: str, s: dict) -> str:
    parts = [
        f"{c['kind']} {c['verdict']}"
        + (f" calls {c['reach_calls']}" if "reach_calls" in c else "")
        + (f" cache {c['cache']['hits']}/{c['cache']['misses']}" if "cache" in c else "")
        + (f" {c['seconds']:.1f}s" if "seconds" in c else "")
        for c in s.get("compositions", [])
    ]
    return f"  {label:<14} {s['verdict']:<12} by {s.get('composition')}: {'; '.join(parts)}; search {s['timings']['search']:.1f}s"


def main() -> None:
    for case in sys.argv[1:] or list(ALONE):
        print(case, flush=True)
        print(line("auto shared", one(case, "composition.share_reach=true")), flush=True)
        print(line("auto unshared", one(case, "composition.share_reach=false")), flush=True)
        print(line(ALONE[case] + " alone", one(case, f"composition={ALONE[case]}")), flush=True)


if __name__ == "__main__":
    main()
