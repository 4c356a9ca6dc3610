"""`python -m nnltl.training.evaluate`: closed-loop simulation of the trained controllers (conf/train_eval.yaml)."""

from __future__ import annotations

import json
import sys
from typing import Any

import hydra
import numpy as np
from omegaconf import DictConfig

from nnltl.config.paths import CONF_DIR
from nnltl.config.stages import resolve_path
from nnltl.errors import ConfigError, NNLTLError
from nnltl.problem.network import NNController
from nnltl.problem.plant import quadrotor
from nnltl.training.closed_loop import rollout, sample_ellipsoid, summarise
from nnltl.training.geometry import load_regions


def evaluate(cfg: DictConfig) -> list[dict[str, Any]]:
    """One record per run and leg: measured horizon, contacts with other regions, final spread."""
    system = quadrotor(dt=cfg.system.dt, g=cfg.system.g)
    regions, _ = load_regions(cfg.regions_file)
    rng = np.random.default_rng(int(cfg.seed))
    controllers: dict[str, NNController] = {}
    results = []
    for run in cfg.runs:
        if run.case not in cfg.cases:
            raise ConfigError(f"run refers to unknown case {run.case!r}")
        case = cfg.cases[run.case]
        x = sample_ellipsoid(
            rng, list(case.centre), list(case.semi_axes), int(cfg.samples), float(cfg.surface_fraction)
        )
        legs = []
        for name in run.sequence:
            if name not in cfg.goals or cfg.goals[name] not in regions:
                raise ConfigError(
                    f"controller {name!r} needs a goal region in train_eval.goals that exists in {cfg.regions_file}"
                )
            if name not in controllers:
                controllers[name] = NNController.load(name, resolve_path(cfg.controllers_dir) / f"{name}.onnx")
            goal = regions[cfg.goals[name]]
            traj = rollout(system, controllers[name], x, int(cfg.steps))
            summary = summarise(traj, goal, {n: r for n, r in regions.items() if n != goal.name})
            legs.append({"controller": name, "goal": goal.name, **summary})
            if summary["steps_until_all_inside"] is None:
                break
            x = traj[summary["steps_until_all_inside"]]
        results.append({"case": run.case, "sequence": list(run.sequence), "legs": legs})
    return results


def table(results: list[dict[str, Any]]) -> str:
    """A markdown table of the results."""
    rows = [
        "| case | leg | H (all inside) | all in inner half | entry min/max | stays inside | clearance to other regions | final margin in goal | final max speed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        for leg in r["legs"]:
            e = leg["entry_step"]
            clear = ", ".join(
                f"{n}: {c['clearance']:.2f}"
                + (
                    f" ({c['trajectories_touching_before_entry']} touch)"
                    if c["trajectories_touching_before_entry"]
                    else ""
                )
                for n, c in leg["contacts"].items()
            )
            h = leg["steps_until_all_inside"]
            h_text = str(h) if h is not None else f"> {leg['steps_simulated']}"
            last = str(e["max"]) if e["max"] is not None else f"never for {e['never']}"
            rows.append(
                f"| {r['case']} | {leg['controller']} -> {leg['goal']} | {h_text} | {leg['steps_until_all_in_inner_half']} | {e['min']}/{last} | "
                f"{leg['all_stay_inside_after']} | {clear} | {leg['final_goal_margin_min']:.3f} | {leg['final_speed_max']:.3f} |"
            )
    return "\n".join(rows)


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="train_eval")
def main(cfg: DictConfig) -> None:
    """Hydra entry: writes cfg.out_file and prints the table."""
    try:
        results = evaluate(cfg)
    except NNLTLError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    out = resolve_path(cfg.out_file)
    out.write_text(json.dumps({"samples": int(cfg.samples), "seed": int(cfg.seed), "runs": results}, indent=2) + "\n")
    print(table(results))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
