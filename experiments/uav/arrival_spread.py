"""When do the trajectories from a UAV X0 enter the goal? Why the paper's edge rule cannot verify cases I and II.

The paper's edge rule (verify.rule=strict, docs/semantics.md) verifies an edge with ONE switching time
H: every R_t with t < H inside the stay set and R_H inside the goal. Even the EXACT reachable set can meet that only if every trajectory from
X0 enters the goal at the same step. This script measures each trajectory's first step inside
the goal, for the shipped networks and for the MPC expert they imitate (with its trained velocity
bound and with looser ones), and prints the spread of those entry steps.

Run: python experiments/uav/arrival_spread.py [--samples K] [--steps T] [--v-max 1 2 4 8]
Writes experiments/uav/arrival_spread.json and arrival_spread.png (fraction inside the goal per
step). Cases, regions and the system come from conf/train_eval.yaml, the expert from conf/train.yaml.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from hydra import compose, initialize_config_dir

from nnltl.config.stages import resolve_path
from nnltl.errors import run_command
from nnltl.problem.network import NNController
from nnltl.problem.plant import quadrotor
from nnltl.run.app import CONF_DIR
from nnltl.training.closed_loop import first_true_step, rollout, sample_ellipsoid
from nnltl.training.geometry import load_regions
from nnltl.training.run import build_expert

HERE = Path(__file__).resolve().parent
LEGS = [("I", "xi2"), ("II", "xi2")]  # the first (and for case II only) edge of the strategies the issue expects


def entry_steps(traj: np.ndarray, goal) -> np.ndarray:
    """Each trajectory's first step inside the goal (-1: never within the simulated steps)."""
    return first_true_step(np.stack([goal.contains_points(x) for x in traj]))


def record(label: str, case: str, entry: np.ndarray, steps: int) -> dict:
    entered = entry[entry >= 0]
    fraction = [float((entered <= t).sum() / entry.size) for t in range(steps + 1)]
    first, last = (int(entered.min()), int(entry.max())) if entered.size == entry.size else (None, None)
    return {
        "policy": label,
        "case": case,
        "first_entry": first,
        "last_entry": last,
        "spread_steps": None if first is None else last - first,
        "never": int((entry < 0).sum()),
        "fraction_inside_by_step": fraction,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000, help="samples of each X0 (half on its surface)")
    parser.add_argument("--steps", type=int, default=60, help="simulated steps")
    parser.add_argument(
        "--v-max", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0], help="velocity bounds of the MPC expert"
    )
    args = parser.parse_args()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        evaluation = compose(config_name="train_eval")
        experts = {
            v: compose(config_name="train", overrides=["train_controller=xi2", f"mpc.v_max={v}"]) for v in args.v_max
        }
    regions, _ = load_regions(evaluation.regions_file)
    system = quadrotor(dt=float(evaluation.system.dt), g=float(evaluation.system.g))
    results = []
    for case, name in LEGS:
        spec = evaluation.cases[case]
        rng = np.random.default_rng(int(evaluation.seed))
        x0 = sample_ellipsoid(
            rng, list(spec.centre), list(spec.semi_axes), args.samples, float(evaluation.surface_fraction)
        )
        goal = regions[evaluation.goals[name]]
        network = NNController.load(name, resolve_path(evaluation.controllers_dir) / f"{name}.onnx")
        policies = {f"network {name}": network}
        for v, cfg in experts.items():
            _, expert = build_expert(cfg)
            policies[f"MPC expert, v_max {v:g}"] = lambda x, e=expert: np.stack([e(p) for p in x])
        for label, policy in policies.items():
            traj = rollout(system, policy, x0, args.steps)
            results.append(record(label, case, entry_steps(traj, goal), args.steps))
            r = results[-1]
            print(
                f"case {case} -> {goal.name}, {label}: entry steps {r['first_entry']}..{r['last_entry']} "
                f"(spread {r['spread_steps']}, never {r['never']})",
                flush=True,
            )
    (HERE / "arrival_spread.json").write_text(
        json.dumps({"samples": args.samples, "seed": int(evaluation.seed), "results": results}, indent=2) + "\n"
    )
    plot(results, HERE / "arrival_spread.png")
    print("\n| case | policy | first entry | last entry | spread (steps) |\n|---|---|---|---|---|")
    for r in results:
        print(f"| {r['case']} | {r['policy']} | {r['first_entry']} | {r['last_entry']} | {r['spread_steps']} |")


def plot(results: list[dict], out: Path) -> None:
    """Fraction of trajectories inside the goal by step, one panel per case."""
    cases = sorted({r["case"] for r in results})
    fig, axes = plt.subplots(1, len(cases), figsize=(6 * len(cases), 4), squeeze=False)
    for ax, case in zip(axes[0], cases, strict=True):
        for r in (r for r in results if r["case"] == case):
            ax.plot(
                r["fraction_inside_by_step"],
                label=f"{r['policy']} (spread {r['spread_steps']})",
                linestyle="-" if r["policy"].startswith("network") else "--",
            )
        last = max((r["last_entry"] or len(r["fraction_inside_by_step"])) for r in results if r["case"] == case)
        ax.set_xlim(0, min(last + 8, len(results[0]["fraction_inside_by_step"]) - 1))
        ax.set_title(f"case {case}: trajectories from X0 inside l2 (first entry)")
        ax.set_xlabel("step t (dt = 0.1 s)")
        ax.set_ylabel("fraction of trajectories that have entered")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("One switching time H needs a jump from 0 to 1 within one step")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    print(f"wrote {out}")


if __name__ == "__main__":
    run_command(main)
