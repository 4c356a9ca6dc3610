"""Error against time of the reachability backends over partition budgets and set types.

Run: python experiments/reach_pareto.py  (one process, every configuration side by side: prints a
markdown table and writes experiments/reach_pareto.png). Each row is nnltl.reach.bench's record for one
benchmark and backend setting (median of `runs` timed repetitions, soundness against `samples`
simulated initial states).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR, PROJECT_ROOT
from nnltl.reach.bench import run

BENCHMARKS = {"double_integrator": 2, "quadrotor_30": 6, "quadrotor_30_xi2": 6}  # name: state dimension
BUDGETS = (1, 4, 16, 64)
ORDERS = ("box", 20, 50)  # zonotope generators carried per piece; "box": the state dimension (re-boxed every step)


def settings(n_states: int) -> list[tuple[str, list[str]]]:
    """interval, then lp over partition budgets and zonotope orders."""
    return [("interval", [])] + [
        (
            "lp",
            [
                f"reach.partition={'none' if budget == 1 else 'uniform'}",
                f"reach.budget={budget}",
                f"reach.max_generators={n_states if order == 'box' else order}",
            ],
        )
        for order in ORDERS
        for budget in BUDGETS
    ]


def measure(benchmark: str, backend: str, overrides: list[str], runs: int, samples: int) -> dict:
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR)):
        cfg = compose(
            config_name="bench",
            overrides=[f"benchmark={benchmark}", f"reach={backend}", f"runs={runs}", f"samples={samples}", *overrides],
        )
    return run(cfg)


def label(backend: str, overrides: list[str], n_states: int) -> str:
    if backend != "lp":
        return backend
    values = dict(o.removeprefix("reach.").split("=") for o in overrides)
    order = "box" if int(values["max_generators"]) == n_states else f"order {values['max_generators']}"
    return f"lp, {order}, {values['budget']} piece{'s' if values['budget'] != '1' else ''}"


def plot(rows: list[tuple[str, str, dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(BENCHMARKS), figsize=(5 * len(BENCHMARKS), 4.2))
    for ax, benchmark in zip(axes, BENCHMARKS, strict=True):
        for marker, order in zip("sod", ORDERS, strict=True):
            tag = "box" if order == "box" else f"order {order}"
            pts = [
                (r["seconds"], max(r["width_ratio"]), name)
                for b, name, r in rows
                if b == benchmark and f", {tag}," in name
            ]
            ax.plot(
                [p[0] for p in pts],
                [p[1] for p in pts],
                marker=marker,
                label="lp, re-boxed every step" if order == "box" else f"lp, zonotope of {order} generators",
            )
            for x, y, name in pts:
                ax.annotate(
                    name.rsplit(", ", 1)[1].split()[0], (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8
                )
        interval = [r for b, name, r in rows if b == benchmark and name == "interval"]
        if interval:
            ax.plot(interval[0]["seconds"], max(interval[0]["width_ratio"]), "kx", markersize=9, label="interval")
        ax.set(
            xscale="log",
            yscale="log",
            title=benchmark,
            xlabel="reach seconds (median)",
            ylabel="worst width ratio (computed / sampled)",
        )
        ax.axhline(1.0, color="grey", lw=0.8, ls=":")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Tightness against time; numbers next to points = pieces of X0")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--samples", type=int, default=5000)
    parser.add_argument("--plot", type=Path, default=PROJECT_ROOT / "experiments" / "reach_pareto.png")
    args = parser.parse_args()
    rows = []
    print("| benchmark | setting | seconds | error at T | max width ratio | sound |")
    print("|---|---|---|---|---|---|")
    for benchmark, n_states in BENCHMARKS.items():
        for backend, overrides in settings(n_states):
            record = measure(benchmark, backend, overrides, args.runs, args.samples)
            name = label(backend, overrides, n_states)
            rows.append((benchmark, name, record))
            print(
                f"| {benchmark} | {name} | {record['seconds']:.4f} | {record['error'][-1]:.4g} | "
                f"{max(record['width_ratio']):.4g} | {'yes' if record['sound'] else 'NO'} |",
                flush=True,
            )
    plot(rows, args.plot)
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
