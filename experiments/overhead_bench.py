"""What tracking, figures and process start-up add to a run, and what a parallel sweep adds to its jobs.

    python experiments/overhead_bench.py [--repeat 3] [--sweep] [--formulas] [--out experiments/overhead.json]

Per repetition, side by side in this order: `python -c "import nnltl"`, the bare case I run
(`tracking=none plots.enabled=false`) and the default one (MLflow on, figures on), each a fresh
process in the project root; the MLflow store is a temporary SQLite file created by a warm-up
run first, as a user's store exists after their first run, and that run starts the tracking service
the later default runs use (in a folder of the benchmark's own, so it is never one already up; its
wall time is reported as `first_default`, and the service is stopped at the end). Each repetition
also times a default run that starts a service of its own (`default_cold`: a first run's cost; it draws its figures
in a fork, since its service is not up when its figure session would open). The service also draws the figures of
the default runs it serves, so its CPU seconds are reported with theirs. Printed: the medians and the two
ratios of the run-time targets (default / bare, bare / (import + the bare run's timings.total)), and CPU
seconds (user + system) of each run's process tree and of the tracking service meanwhile (wall time
grows with the machine's load, CPU time much less).
With --sweep, the 16-job `+sweep=case1_grid` with `hydra/launcher=joblib` (2 workers, MLflow on,
an empty reach cache) once: its wall time against the sum of its jobs' timings.total. With --formulas,
the shipped 8-job `+sweep=case1_formulas` as shipped (the basic launcher), each once with an empty reach
cache: tracked into the runs' store through their running tracking service, through a service it starts
itself, and with `tracking=none`: the same ratio.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASE = ["-m", "nnltl", "+experiment=case1"]
BARE = ["tracking=none", "plots.enabled=false"]


CPU: dict[str, float] = {}  # the CPU seconds of the last timed command, filled by timed()


def timed(args: list[str], service: Path | None = None) -> float:
    """Wall seconds of `python ARGS` in the project root (exit on failure). CPU["cpu"] gets the user + system
    seconds of that process and the children it waited for (the figure process, a forked tracker);
    CPU["service"] the CPU seconds a tracking service already running in folder `service` spent meanwhile
    (a service the command starts is not its child: its first seconds are not counted)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    pids = service_pids(service) if service else []
    service_before = sum(process_cpu(pid) for pid in pids)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU["cpu"] = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    CPU["service"] = sum(process_cpu(pid) for pid in pids) - service_before
    if proc.returncode != 0:
        sys.exit(f"error: python {' '.join(args)} exited {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}")
    return seconds


def process_cpu(pid: int) -> float:
    """User + system CPU seconds of a running process (Linux /proc; 0 once it has ended)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def total(run_dir: Path) -> float:
    """timings.total of a run directory's result.json."""
    return float(json.loads((run_dir / "result.json").read_text())["timings"]["total"])


def runs(tmp: Path, repeat: int) -> dict:
    store = [f"tracking.uri=sqlite:///{tmp / 'mlflow.db'}", f"tracking.service_dir={tmp / 'service'}"]
    first = timed([*CASE, *store, f"hydra.run.dir={tmp / 'warmup'}"])
    print(f"first default run (creates the store, starts the tracking service): {first:.2f} s", flush=True)
    rows = []
    for k in range(repeat):
        row = {"import": timed(["-c", "import nnltl"])}
        row["bare"] = timed([*CASE, *BARE, f"hydra.run.dir={tmp / f'bare{k}'}"])
        row["bare_cpu"] = CPU["cpu"]
        row["bare_total"] = total(tmp / f"bare{k}")
        row["default"] = timed([*CASE, *store, f"hydra.run.dir={tmp / f'default{k}'}"], tmp / "service")
        row["default_cpu"] = CPU["cpu"]
        row["default_service_cpu"] = CPU["service"]
        row["default_total"] = total(tmp / f"default{k}")
        cold = tmp / f"service-cold{k}"  # a service folder of its own: this run starts its service, as a first run does
        row["default_cold"] = timed(
            [*CASE, store[0], f"tracking.service_dir={cold}", f"hydra.run.dir={tmp / f'cold{k}'}"]
        )
        row["default_cold_cpu"] = CPU["cpu"]
        row["default_cold_service_cpu"] = sum(
            process_cpu(pid) for pid in service_pids(cold)
        )  # the service's start and this run
        stop_services(cold)
        rows.append(row)
        print(
            f"repetition {k + 1}/{repeat}: " + ", ".join(f"{key} {value:.2f} s" for key, value in row.items()),
            flush=True,
        )
    median = {key: statistics.median(r[key] for r in rows) for key in rows[0]}
    return {
        "first_default": first,
        "repetitions": rows,
        "median": median,
        "default_over_bare": median["default"] / median["bare"],
        "default_cold_over_bare": median["default_cold"] / median["bare"],
        "default_cpu_over_bare_cpu": (median["default_cpu"] + median["default_service_cpu"]) / median["bare_cpu"],
        "bare_over_import_plus_total": median["bare"] / (median["import"] + median["bare_total"]),
    }


def service_pids(folder: Path) -> list[int]:
    """The pids of the tracking services started in this benchmark's own service folder (their logs name them)."""
    return [
        int(pid)
        for log in folder.glob("tracker-*.log")
        for pid in re.findall(r"tracking service (\d+) listening", log.read_text())
    ]


def stop_services(folder: Path) -> None:
    """End the tracking services of this benchmark's own service folder."""
    for pid in service_pids(folder):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)


def sweep(tmp: Path) -> dict:
    sweep_dir = tmp / "sweep"
    wall = timed(
        [
            *CASE[:2],
            "-m",
            "+experiment=case1",
            "+sweep=case1_grid",
            "hydra/launcher=joblib",
            "hydra.launcher.n_jobs=2",
            f"hydra.sweep.dir={sweep_dir}",
            f"cache.dir={tmp / 'cache'}",
            f"tracking.uri=sqlite:///{tmp / 'sweep.db'}",
        ]
    )
    totals = [total(d) for d in sorted(sweep_dir.iterdir()) if (d / "result.json").is_file()]
    print(f"sweep: {len(totals)} jobs, wall {wall:.2f} s, sum of timings.total {sum(totals):.2f} s", flush=True)
    return {"jobs": len(totals), "wall": wall, "sum_of_totals": sum(totals), "wall_over_sum": wall / sum(totals)}


def formulas(tmp: Path) -> dict:
    """The shipped formula sweep as shipped (Hydra's basic launcher: its 8 jobs one after another in one process),
    each time with an empty reach cache: tracked into the store of the runs above through their tracking service
    (`warm`: up, as after a user's run in the last 15 minutes), tracked through a service the sweep starts
    (`cold`: its CPU seconds are added), and with tracking=none."""
    out = {}
    store = f"tracking.uri=sqlite:///{tmp / 'mlflow.db'}"
    variants = {
        "warm": ([store, f"tracking.service_dir={tmp / 'service'}"], tmp / "service"),
        "cold": ([store, f"tracking.service_dir={tmp / 'service-formulas'}"], tmp / "service-formulas"),
        "none": (["tracking=none"], None),
    }
    for label, (tracking, service) in variants.items():
        sweep_dir = tmp / f"formulas-{label}"
        wall = timed(
            [
                *CASE[:2],
                "-m",
                "+experiment=case1",
                "+sweep=case1_formulas",
                f"hydra.sweep.dir={sweep_dir}",
                f"cache.dir={tmp / f'formulas-cache-{label}'}",
                *tracking,
            ],
            service if label == "warm" else None,
        )
        cpu = CPU["cpu"] + (CPU["service"] if label == "warm" else 0.0)
        if label == "cold":
            cpu += sum(process_cpu(pid) for pid in service_pids(service))
            stop_services(service)
        totals = [total(d) for d in sorted(sweep_dir.iterdir()) if (d / "result.json").is_file()]
        out[label] = {
            "jobs": len(totals),
            "wall": wall,
            "cpu": cpu,
            "sum_of_totals": sum(totals),
            "wall_over_sum": wall / sum(totals),
        }
        print(
            f"formula sweep ({label}): {len(totals)} jobs, wall {wall:.2f} s (CPU {cpu:.2f} s with the service's), "
            f"sum of timings.total {sum(totals):.2f} s, wall / sum {wall / sum(totals):.2f}",
            flush=True,
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sweep", action="store_true", help="also the 16-job joblib sweep")
    parser.add_argument(
        "--formulas", action="store_true", help="also the 8-job formula sweep, with and without tracking"
    )
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "overhead.json")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        result = {"load_before": os.getloadavg(), **runs(tmp, args.repeat)}
        if args.sweep:
            result["sweep"] = sweep(tmp)
        if args.formulas:
            result["formulas"] = formulas(tmp)
        stop_services(tmp / "service")
        result["load_after"] = os.getloadavg()
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    m = result["median"]
    print(
        f"medians: import {m['import']:.2f} s, bare {m['bare']:.2f} s (timings.total {m['bare_total']:.2f} s), "
        f"default {m['default']:.2f} s"
    )
    print(
        f"CPU medians: bare {m['bare_cpu']:.2f} s, default {m['default_cpu']:.2f} s + its tracking service "
        f"{m['default_service_cpu']:.2f} s (/ bare = {result['default_cpu_over_bare_cpu']:.2f}), a default run that "
        f"starts its service {m['default_cold_cpu']:.2f} s + the service {m['default_cold_service_cpu']:.2f} s"
    )
    print(
        f"default / bare = {result['default_over_bare']:.2f} (target <= 1.5); bare / (import + total) = "
        f"{result['bare_over_import_plus_total']:.2f} (target <= 1.5); a default run that starts its tracking "
        f"service / bare = {result['default_cold_over_bare']:.2f}"
    )
    if "sweep" in result:
        print(f"sweep wall / sum of job totals = {result['sweep']['wall_over_sum']:.2f} (target <= 2)")
    if "formulas" in result:
        f = result["formulas"]
        print(
            f"formula sweep wall / sum of job totals = {f['warm']['wall_over_sum']:.2f} tracked through a running "
            f"service, {f['cold']['wall_over_sum']:.2f} through one it starts (target <= 2), "
            f"{f['none']['wall_over_sum']:.2f} without tracking"
        )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
