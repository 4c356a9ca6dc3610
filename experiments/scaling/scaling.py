"""Scaling of the lp backend and the engine: controller size, mission length, horizon.

    python experiments/scaling/scaling.py size [RUNS [SIZE ...]]   # size_xi2_* benchmarks, default lp and tighter
                                                    # settings (the rows of SIZE replace theirs in size.json)
    python experiments/scaling/scaling.py tighten RUNS SIZE [SKIP ...]  # TIGHTER settings side by side on one size
                                                    # (rows appended to size_tighten.json; SKIP: labels not run,
                                                    # or +LABEL ...: only those labels run)
    python experiments/scaling/scaling.py horizon   # horizon_xi2 at 10..300 steps: time and peak memory
    python experiments/scaling/scaling.py mission   # python -m nnltl +experiment=scaling_seqK, K = 1..8
    python experiments/scaling/scaling.py plot      # scaling.png from the three json files

Each part writes experiments/scaling/<part>.json (with the machine's 1/5/15-min load averages before and after)
and prints its markdown table; size and horizon run nnltl.reach.bench.run (the bench command's code) in this
process, mission runs the engine's command line and reads each run's result.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR, PROJECT_ROOT
from nnltl.reach.bench import run

HERE = Path(__file__).resolve().parent
SIZES = ["2x30", "3x64", "4x128"]  # 4x256 (trained later, conf/benchmark/size_xi2_4x256.yaml): only in `tighten`
# (label, lp overrides): the default and the tighter relaxations tried on every size
SETTINGS = [
    ("default", []),
    ("best intermediate", ["reach.intermediate=best"]),
    ("adaptive slopes, best intermediate", ["reach.lower_slope=adaptive", "reach.intermediate=best"]),
]
# (label, lp overrides): the tightening settings, run side by side with the default; the first six are round 2's (alpha-CROWN, branching in time)
TIGHTER = [
    ("default", []),
    ("alpha 20", ["reach.alpha_steps=20"]),
    ("time splits 2", ["reach.time_splits=2"]),
    ("time budget 64", ["reach.time_budget=64"]),
    ("time splits 2, alpha 10 (gap)", ["reach.time_splits=2", "reach.alpha_steps=10", "reach.alpha_objective=gap"]),
    ("time budget 256, alpha 10", ["reach.time_budget=256", "reach.alpha_steps=10"]),
    ("budget 256", ["reach.budget=256"]),  # round 3: more pieces of X0 (16x, 64x, 256x, 512x the default's work)
    ("budget 1024", ["reach.budget=1024"]),
    ("budget 4096", ["reach.budget=4096"]),
    ("budget 8192", ["reach.budget=8192"]),
    # round 5: every step's set bounded back through all earlier steps (reach.unroll_steps, CROWN's 0/1 lower slopes)
    ("unroll 30", ["reach.unroll_steps=30", "reach.lower_slope=adaptive"]),
    ("unroll 30, budget 256", ["reach.unroll_steps=30", "reach.lower_slope=adaptive", "reach.budget=256"]),
    ("unroll 30, budget 1024", ["reach.unroll_steps=30", "reach.lower_slope=adaptive", "reach.budget=1024"]),
    # round 6: a fixed grid of X0 (10 cells per position axis, 2 per velocity axis; the cells missing the ellipsoid dropped)
    ("unroll 30, grid 10/2", ["reach.unroll_steps=30", "reach.lower_slope=adaptive", "reach.cells=[10,10,10,2,2,2]"]),
]
# the lp code a `tighten` row was measured with (rows without "round" are round 2); round 3: the pad box's image
# carried as generators instead of re-boxed each step (2026-12-17); round 4: hidden-layer bounds by interval
# arithmetic first, CROWN back-substituting only the neurons it leaves unstable (2026-12-21); round 5: lp's
# unroll_steps, bounds back through the earlier steps of the closed loop (2026-12-22); round 6: lp's cells (a fixed grid,
# cells missing an ellipsoidal X0 dropped) and the unrolled pieces bounded in chunks (2026-12-23). The plot's bottom row
# shows the latest round.
ROUND = 6
HORIZONS = [10, 30, 100, 200, 300]
MISSIONS = range(1, 9)


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _bench(*overrides: str) -> dict[str, Any]:
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR)):
        return run(compose(config_name="bench", overrides=list(overrides)))


def _write(part: str, rows: list[dict[str, Any]], load_before: list[float]) -> None:
    (HERE / f"{part}.json").write_text(
        json.dumps({"load_before": load_before, "load_after": _load(), "rows": rows}, indent=1) + "\n"
    )


def size(runs: int, sizes: list[str]) -> None:
    """Width ratios and seconds per controller size and relaxation setting (X0: case I's ellipsoid, 30 steps)."""
    load, rows = _load(), []
    print("| controller | neurons | setting | seconds | max width ratio (step) | sound |\n|---|---|---|---|---|---|")
    for name in sizes:
        for label, overrides in SETTINGS:
            r = _bench(f"benchmark=size_xi2_{name}", "reach=lp", f"runs={runs}", "memory=false", *overrides)
            w = r["sampled_width_ratio"]
            row = {
                "controller": name,
                "neurons": sum(r["controller"]["hidden"]),
                "setting": label,
                "overrides": overrides,
                "runs": runs,
                "seconds": r["seconds"],
                "step_seconds": r["step_seconds"],
                "width_ratio": w,
                "sound": r["sound"],
                "load_before": load,
                "load_after": _load(),
            }
            rows.append(row)
            print(
                f"| {name} | {row['neurons']} | {label} | {r['seconds']:.3f} | {max(w):.4g} ({w.index(max(w)) + 1}) | "
                f"{'yes' if r['sound'] else 'NO'} |",
                flush=True,
            )
            load = _load()
    old = json.loads((HERE / "size.json").read_text())["rows"] if (HERE / "size.json").is_file() else []
    kept = [r for r in old if r["controller"] not in sizes]
    (HERE / "size.json").write_text(
        json.dumps({"rows": sorted(kept + rows, key=lambda r: SIZES.index(r["controller"]))}, indent=1) + "\n"
    )


def tighten(runs: int, sizes: list[str], skip: list[str]) -> None:
    """The TIGHTER settings side by side per size (one process, one after another); rows appended to size_tighten.json.
    skip: labels not run (e.g. the slowest on 4x128), or "+LABEL" entries: only those run."""
    rows = (
        json.loads((HERE / "size_tighten.json").read_text())["rows"] if (HERE / "size_tighten.json").is_file() else []
    )
    only = [label[1:] for label in skip if label.startswith("+")]
    unknown = sorted({label.lstrip("+") for label in skip} - {label for label, _ in TIGHTER})
    if unknown:
        sys.exit(f"tighten: unknown setting label(s) {unknown}; known: {[label for label, _ in TIGHTER]}")
    print(
        "| controller | neurons | setting | seconds | ratio at 10 / 20 | max width ratio (step) | sound | load |\n|---|---|---|---|---|---|---|---|"
    )
    for name in sizes:
        for label, overrides in TIGHTER:
            if label in skip or (only and label not in only):
                continue
            load = _load()
            r = _bench(f"benchmark=size_xi2_{name}", "reach=lp", f"runs={runs}", "memory=false", *overrides)
            w = r["sampled_width_ratio"]
            row = {
                "controller": name,
                "neurons": sum(r["controller"]["hidden"]),
                "setting": label,
                "round": ROUND,
                "overrides": overrides,
                "runs": runs,
                "seconds": r["seconds"],
                "step_seconds": r["step_seconds"],
                "width_ratio": w,
                "sound": r["sound"],
                "settings": r["settings"],
                "load_before": load,
                "load_after": _load(),
            }
            rows.append(row)
            print(
                f"| {name} | {row['neurons']} | {label} | {r['seconds']:.3g} | {w[9]:.3g} / {w[19]:.3g} | {max(w):.4g} ({w.index(max(w)) + 1}) | "
                f"{'yes' if r['sound'] else 'NO'} | {load[0]}-{row['load_after'][0]} |",
                flush=True,
            )
            (HERE / "size_tighten.json").write_text(json.dumps({"rows": rows}, indent=1) + "\n")


def horizon(runs: int) -> None:
    """Seconds and peak traced memory of one closed loop (horizon_xi2) at 10..300 steps."""
    load, rows = _load(), []
    print("| steps | seconds | seconds per step | peak MiB | max width at T | sound |\n|---|---|---|---|---|---|")
    for steps in HORIZONS:
        r = _bench("benchmark=horizon_xi2", "reach=lp", f"benchmark.steps={steps}", f"runs={runs}")
        last = r["steps"][-1]["reach"]
        width = max(h - lo for lo, h in zip(last["lo"][:3], last["hi"][:3], strict=True))
        row = {
            "steps": steps,
            "seconds": r["seconds"],
            "step_seconds": r["step_seconds"],
            "peak_mib": r["peak_mib"],
            "width_at_T": width,
            "width_ratio": r["sampled_width_ratio"],
            "sound": r["sound"],
        }
        rows.append(row)
        print(
            f"| {steps} | {r['seconds']:.3f} | {r['seconds'] / steps:.4f} | {r['peak_mib']:.2f} | {width:.3g} | "
            f"{'yes' if r['sound'] else 'NO'} |",
            flush=True,
        )
    _write("horizon", rows, load)


def mission() -> None:
    """The engine end to end on the sequence tasks k = 1..8 (tracking off); timings from result.json."""
    load, rows = _load(), []
    print(
        "| k | verdict | strategy | total horizon | search s | reach s | validation s | total s | validation |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    for k in MISSIONS:
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [
                sys.executable,
                "-m",
                "nnltl",
                f"+experiment=scaling_seq{k}",
                "tracking=none",
                f"hydra.run.dir={tmp}",
            ]
            subprocess.run(cmd, cwd=PROJECT_ROOT, capture_output=True, text=True)
            result = json.loads((Path(tmp) / "result.json").read_text())
        t, val = result["timings"], result.get("validation") or {}
        strategy = [(s["controller"], s["horizon"]) for s in result.get("strategy") or []]
        row = {
            "k": k,
            "verdict": result["verdict"],
            "strategy": strategy,
            "total_horizon": sum(h for _, h in strategy),
            "timings": t,
            "validation": val,
            "attempts": [(a["controller"], a["outcome"], a.get("step")) for a in result["attempts"]],
        }
        rows.append(row)
        bad = sum(val.get(key, 0) for key in ("rejected_words", "outside_reach_sets", "left_workspace"))
        print(
            f"| {k} | {result['verdict']} | {' '.join(f'{c}x{h}' for c, h in strategy)} | {row['total_horizon']} | "
            f"{t.get('search', 0):.2f} | {t.get('reach', 0):.2f} | {t.get('validation', 0):.2f} | {t['total']:.2f} | "
            f"{val.get('samples', 0)} samples, {bad} violations |",
            flush=True,
        )
    _write("mission", rows, load)


def plot() -> None:
    """scaling.png: controller size (width ratio per step, seconds against neurons) for the first round's lp
    settings and for the latest `tighten` round (each size's default and best setting; alpha-CROWN across all four
    sizes), mission
    time against k, horizon time and memory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(17, 8.6))
    ax = [axes[0, 0], axes[0, 1], axes[0, 2], axes[1, 2], axes[1, 0], axes[1, 1]]
    size_rows = json.loads((HERE / "size.json").read_text())["rows"]
    for r in size_rows:
        style = {label: ls for (label, _), ls in zip(SETTINGS, ("-", ":", "--"), strict=True)}[r["setting"]]
        ax[0].semilogy(
            range(1, len(r["width_ratio"]) + 1),
            r["width_ratio"],
            style,
            color=f"C{SIZES.index(r['controller'])}",
            label=f"{r['controller']}, {r['setting']}",
        )
    ax[0].axhline(1.5, color="k", lw=0.8, label="target 1.5")
    ax[0].set(
        xlabel="step",
        ylabel="reach / sampled width (max over positions)",
        title="controller size, round 1: width ratio",
    )
    ax[0].legend(fontsize=6)
    for label, _ in SETTINGS:
        rows = [r for r in size_rows if r["setting"] == label]
        ax[1].plot([r["neurons"] for r in rows], [r["seconds"] for r in rows], "o-", label=label)
    ax[1].set(
        xlabel="hidden neurons", ylabel="seconds (30 steps)", title="controller size, round 1: time", yscale="log"
    )
    ax[1].legend(fontsize=7)
    mission_rows = json.loads((HERE / "mission.json").read_text())["rows"]
    ks = [r["k"] for r in mission_rows]
    for key in ("total", "search", "validation"):
        ax[2].plot(ks, [r["timings"].get(key, 0) for r in mission_rows], "o-", label=key)
    ax[2].set(xlabel="regions in the sequence k", ylabel="seconds", title="mission length (end to end)")
    ax[2].legend(fontsize=7)
    horizon_rows = json.loads((HERE / "horizon.json").read_text())["rows"]
    longest = max(horizon_rows, key=lambda r: r["steps"])
    ax[3].plot(
        range(1, longest["steps"] + 1), longest["step_seconds"], label=f"cumulative, one {longest['steps']}-step run"
    )
    ax[3].plot([r["steps"] for r in horizon_rows], [r["seconds"] for r in horizon_rows], "o", label="separate runs")
    ax[3].set(xlabel="steps", ylabel="seconds", title="horizon: time (peak MiB on the right)")
    twin = ax[3].twinx()
    twin.plot(
        [r["steps"] for r in horizon_rows], [r["peak_mib"] for r in horizon_rows], "s--", color="gray", label="peak MiB"
    )
    twin.set_ylim(0, 1.2 * max(r["peak_mib"] for r in horizon_rows))
    twin.set_ylabel("peak traced MiB")
    ax[3].legend(fontsize=7, loc="upper left")
    latest_rows: dict[tuple[str, str], dict[str, Any]] = {}  # the latest measurement of each size and setting
    for r in json.loads((HERE / "size_tighten.json").read_text())["rows"]:
        if r.get("round", 2) >= latest_rows.get((r["controller"], r["setting"]), {}).get("round", 2):
            latest_rows[(r["controller"], r["setting"])] = {**r, "round": r.get("round", 2)}
    tighten_rows = list(latest_rows.values())
    sizes = [size for size in dict.fromkeys(r["controller"] for r in tighten_rows) if (size, "default") in latest_rows]
    for k, size_name in enumerate(sizes):
        rows = [r for r in tighten_rows if r["controller"] == size_name]
        best = min(rows, key=lambda r: max(r["width_ratio"]))
        for r, style in ((latest_rows[(size_name, "default")], ":"), (best, "-")):
            ax[4].semilogy(
                range(1, len(r["width_ratio"]) + 1),
                r["width_ratio"],
                style,
                color=f"C{k}",
                label=f"{size_name}, {r['setting']} (round {r['round']})",
            )
    ax[4].axhline(1.5, color="k", lw=0.8, label="target 1.5")
    ax[4].set(
        xlabel="step",
        ylabel="reach / sampled width (max over positions)",
        ylim=(0.9, 1e4),
        title="controller size: default (dotted) and best setting (cut at 10^4)",
    )
    ax[4].legend(fontsize=6, ncol=2)
    for setting, weight_decay in (
        ("default", False),
        ("unroll 30", False),
        ("unroll 30, budget 256", False),
        ("default", True),
        ("unroll 30", True),
    ):
        rows = sorted(
            (r for r in tighten_rows if r["setting"] == setting and r["controller"].endswith("_wd") == weight_decay),
            key=lambda r: r["neurons"],
        )
        ax[5].plot(
            [r["neurons"] for r in rows],
            [r["seconds"] for r in rows],
            "o-" if not weight_decay else "s--",
            label=setting + (", trained with weight decay" if weight_decay else ""),
        )
    ax[5].set(
        xlabel="hidden neurons",
        ylabel="seconds (30 steps)",
        title="controller size: time (latest measurement of each)",
        xscale="log",
        yscale="log",
    )
    ax[5].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "scaling.png", dpi=110)


if __name__ == "__main__":
    part = sys.argv[1] if len(sys.argv) > 1 else ""
    if part == "size":
        size(int(sys.argv[2]) if len(sys.argv) > 2 else 3, sys.argv[3:] or SIZES)
    elif part == "tighten":  # tighten RUNS SIZE [SKIP_LABEL ...]
        tighten(int(sys.argv[2]), [sys.argv[3]], sys.argv[4:])
    elif part == "horizon":
        horizon(int(sys.argv[2]) if len(sys.argv) > 2 else 3)
    elif part == "mission":
        mission()
    elif part == "plot":
        plot()
    else:
        sys.exit(__doc__)
