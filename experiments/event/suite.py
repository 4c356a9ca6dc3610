"""Verification power of the time-triggered, event-triggered and automatic compositions on a suite of UAV tasks.

    python experiments/event/suite.py [--quick] [--only NAME ...] [--fresh]

Tasks: FORMULAS x (start, X0 radius) on the quadrotor of UAV cases I-III (`+experiment=case1`: its
system, controllers xi1 and xi2, regions, workspace, horizon cap 60); X0 is an ellipsoid about the
start with position radius r and velocity radius r / 10 (the cases' proportions). Per task, in this
process: the engine (nnltl.run.app.execute, tracking and plots off, VALIDATION Monte-Carlo samples)
with composition=time (the default search, counterexamples and refinement included), with
composition=event and with composition=auto (time, then event; the default), then the simulation oracle
(sim_oracle.py: every mode map, ORACLE_SAMPLES runs of the event-triggered supervisor from X0). A
verified verdict is false when the oracle finds the task infeasible or its own validation is not clean;
that would be a soundness bug.

Progress is printed per task; experiments/event/suite.json is rewritten after each task (a rerun
skips the tasks already in it; --fresh runs the selected ones again), then suite.md gets the tables and suite.png the
figure (formulas x places, coloured by the compositions that verify). --quick runs the QUICK tasks only and writes
suite_quick.json / .md / .png.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from hydra import compose, initialize_config_dir
from sim_oracle import simulation_oracle

from nnltl.config.paths import CONF_DIR
from nnltl.config.settings import register_schemas
from nnltl.config.stages import instantiate_stage
from nnltl.problem.automaton import DFABuilder
from nnltl.run.app import execute
from nnltl.run.orchestrator import build_problem, task_automaton

HERE = Path(__file__).resolve().parent
FORMULAS = {
    "I": "F l1 & F l2 & (!(l3 | l4) U l1) & (!(l3 | l4) U l2)",  # case I
    "II": "F (l1 | l2) & (!(l3 | l4) U (l1 | l2))",  # case II
    "III": "F l2 & (!l2 U l1)",  # case III
    "F1": "F l1",
    "F2": "F l2",
    "F12": "F (l1 & F l2)",
    "F21": "F (l2 & F l1)",
    "U2": "!(l3 | l4) U l2",
}
STARTS = {"A": [3.5, 3.5, 2.9], "B": [0.4, 0.4, 0.3]}  # case I's X0 centre, case II's
# (start, radius): each centre at three radii (0.5: the cases' own X0); every formula at each
PLACES = [("A", 0.05), ("A", 0.2), ("A", 0.5), ("B", 0.05), ("B", 0.2), ("B", 0.5)]
QUICK = ["F2-A-0.05", "III-A-0.05", "II-B-0.05"]
VALIDATION = 2000
ORACLE_SAMPLES = 2000


def tasks() -> list[dict[str, Any]]:
    """Every task, cheapest radius first (a partial run has the small ones)."""
    out = [
        {"name": f"{key}-{start}-{radius}", "formula": formula, "start": start, "radius": radius}
        for start, radius in sorted(PLACES, key=lambda p: p[1])
        for key, formula in FORMULAS.items()
    ]
    return out


def overrides(task: dict[str, Any]) -> list[str]:
    r, centre = task["radius"], STARTS[task["start"]]
    shape = [r**2] * 3 + [(r / 10) ** 2] * 3
    return [
        "+experiment=case1",
        f"spec.formula='{task['formula']}'",
        f"spec.initial_set.center={[*centre, 0.0, 0.0, 0.0]}",
        f"spec.initial_set.shape={shape}",
        "tracking=none",
        "plots.enabled=false",
        f"validation.samples={VALIDATION}",
    ]


def config(task: dict[str, Any], *extra: str):
    register_schemas()  # the stages' settings schemas, as `python -m nnltl` registers them
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[*overrides(task), *extra])


def engine(task: dict[str, Any], composition: str) -> dict[str, Any]:
    """One run of the engine: verdict, strategy, validation, the failure on record, times."""
    with tempfile.TemporaryDirectory() as tmp:
        code, s = execute(config(task, f"composition={composition}"), Path(tmp))
    t = s.get("timings", {})
    row = {
        "verdict": s["verdict"],
        "code": code,
        "strategy": s.get("strategy"),
        "validation": s.get("validation"),
        "search_s": t.get("search"),
        "reach_s": t.get("reach"),
        "validation_s": t.get("validation"),
        "total_s": t.get("total"),
        "reason": s.get("reason"),
    }
    row["decided_by"] = s.get("composition")
    row["compositions"] = s.get("compositions")
    row["reach_calls"] = sum(int(c.get("reach_calls", 0)) for c in s.get("compositions") or [])
    if s.get("composition") == "event":
        row["failure"] = (s.get("search") or {}).get("failure")
    else:
        row["attempts"] = [
            {
                **{k: a.get(k) for k in ("from", "to", "controller", "outcome", "step", "detail")},
                "explanation": (a.get("counterexample") or {}).get("explanation"),
            }
            for a in s.get("attempts", [])
        ]
    return row


def oracle(task: dict[str, Any]) -> dict[str, Any]:
    cfg = config(task, "composition=event")
    problem = build_problem(cfg)
    builder: DFABuilder = instantiate_stage(cfg.dfa, "dfa")
    automaton = task_automaton(builder, problem, instantiate_stage(cfg.composition, "composition"))
    x0 = problem.initial_set.sample(ORACLE_SAMPLES, np.random.default_rng(int(cfg.seed)))
    return simulation_oracle(problem, automaton.dfa, int(cfg.horizon_cap), x0).to_dict()


def clean(run: dict[str, Any]) -> bool:
    """The run's own Monte-Carlo validation found nothing (time: nnltl.compose.validation; event: nnltl.compose.event_validation)."""
    v = run.get("validation") or {}
    if "rejected_words" in v:
        return v["rejected_words"] == v["outside_reach_sets"] == v["left_workspace"] == 0
    return bool(v) and v["done"] == v["samples"] and v["outside_tube"] == 0


def false_verified(row: dict[str, Any], composition: str) -> bool:
    run = row[composition]
    return run["verdict"] != "not_verified" and (
        not row["oracle"]["feasible"] or not clean(run) or run["verdict"] != "verified"
    )


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    row = {**task, "load_before": load()}
    tick = time.perf_counter()
    row["time"] = engine(task, "time")
    row["event"] = engine(task, "event")
    row["auto"] = engine(task, "auto")
    row["oracle"] = oracle(task)
    row["seconds"] = round(time.perf_counter() - tick, 3)
    row["load_after"] = load()
    return row


COMPOSITIONS = ("time", "event", "auto")


def describe(run: dict[str, Any], composition: str) -> str:
    kind = run.get("decided_by") or composition
    by = f" by {kind}" if composition == "auto" else ""
    if run["verdict"] == "verified":
        if kind == "event":
            return f"verified{by} (" + ", ".join(f"{q}: {c}" for q, c in run["strategy"]["mode"].items()) + ")"
        return f"verified{by} (" + ", ".join(f"{p['controller']} x{p['horizon']}" for p in run["strategy"]) + ")"
    if run["verdict"] != "not_verified":
        return f"{run['verdict']}: {run.get('reason')}"
    if kind == "event" and run.get("failure"):
        f = run["failure"]
        return f"no{by}: {f['outcome']} at {f['step']} in {f['state']}" + (" (undecided)" if f.get("undecided") else "")
    last = (run.get("attempts") or [{}])[-1]
    skipped = [c["kind"] for c in run.get("compositions") or [] if c.get("verdict") == "skipped"]
    return (
        f"no{by}: {last.get('outcome', '-')}"
        + (f" ({last['explanation']})" if last.get("explanation") else "")
        + (f"; {', '.join(skipped)} skipped" if skipped else "")
    )


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| task | formula | X0 centre, r | sim-feasible (good maps) | time-triggered | event-triggered | auto | "
        "time s | event s | auto s | oracle s | load |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        o = r["oracle"]
        maps = "; ".join(", ".join(f"{q}: {c}" for q, c in m.items()) for m in o["good_maps"])
        formula = r["formula"].replace("|", "\\|")  # a bar inside a table cell
        lines.append(
            f"| {r['name']} | `{formula}` | {STARTS[r['start']]}, {r['radius']} | "
            f"{'yes (' + maps + ')' if o['feasible'] else 'no'} | "
            + " | ".join(describe(r[c], c) for c in COMPOSITIONS)
            + " | "
            + " | ".join(f"{r[c]['total_s']:.1f}" for c in COMPOSITIONS)
            + f" | {o['seconds']:.1f} | {r['load_before'][0]}-{r['load_after'][0]} |"
        )
    feasible = [r for r in rows if r["oracle"]["feasible"]]
    lines.append("")
    lines.append(f"{len(rows)} tasks, {len(feasible)} simulation-feasible ({ORACLE_SAMPLES} runs per mode map).")
    for comp in COMPOSITIONS:
        hit = sum(r[comp]["verdict"] == "verified" for r in feasible)
        share = f"{100 * hit / len(feasible):.0f} %" if feasible else "-"
        secs = sorted(r[comp]["total_s"] for r in rows)
        by = ""
        if comp == "auto":
            kinds = [r["auto"].get("decided_by") for r in feasible if r["auto"]["verdict"] == "verified"]
            by = " (" + ", ".join(f"{kinds.count(k)} by {k}" for k in ("time", "event")) + ")"
        lines.append(
            f"- {comp}: verifies {hit} of {len(feasible)} simulation-feasible tasks ({share}){by}; false "
            f"verified {sum(false_verified(r, comp) for r in rows)}; run time per task median "
            f"{secs[len(secs) // 2]:.1f} ({secs[0]:.1f}-{secs[-1]:.1f}) s, {sum(secs):.0f} s in all."
        )
    return "\n".join(lines) + "\n"


# A cell's category (formulas x places): which compositions verify the task, or none, or infeasible in simulation.
CATEGORIES = {
    "time and event": (0.106, 0.620, 0.467),
    "time only": (0.459, 0.439, 0.702),
    "event only": (0.851, 0.373, 0.008),
    "auto only": (0.906, 0.161, 0.541),
    "none": (0.741, 0.741, 0.741),
    "infeasible": (0.251, 0.251, 0.251),
}


def category(row: dict[str, Any]) -> str:
    verified = {c for c in COMPOSITIONS if row[c]["verdict"] == "verified"}
    if not row["oracle"]["feasible"]:
        return "infeasible"
    if {"time", "event"} <= verified:
        return "time and event"
    if "time" in verified:
        return "time only"
    if "event" in verified:
        return "event only"
    return "auto only" if "auto" in verified else "none"


def cell(row: dict[str, Any]) -> str:
    """T time, E event, A auto (with the composition that decided it) verify; '-' none; 'infeasible' (! if any verifies)."""
    marks = " ".join(m for m, c in (("T", "time"), ("E", "event")) if row[c]["verdict"] == "verified")
    auto = f"A:{row['auto'].get('decided_by', '?')[0].upper()}" if row["auto"]["verdict"] == "verified" else ""
    text = " ".join(x for x in (marks, auto) if x) or "-"
    if not row["oracle"]["feasible"]:
        return "infeasible" + ("" if text == "-" else " (!)")
    return text


def places_of(rows: list[dict[str, Any]]) -> list[tuple[str, float]]:
    return [p for p in PLACES if any((r["start"], r["radius"]) == p for r in rows)]


def row_at(rows: list[dict[str, Any]], key: str, place: tuple[str, float]) -> dict[str, Any] | None:
    return next((r for r in rows if r["name"] == f"{key}-{place[0]}-{place[1]}"), None)


def matrix(rows: list[dict[str, Any]]) -> str:
    """Formulas x places: which compositions verify (T time, E event, A:T / A:E auto by time / event)."""
    places = places_of(rows)
    lines = [
        "| formula | " + " | ".join(f"{s} {STARTS[s]}, r {radius}" for s, radius in places) + " |",
        "|---|" + "---|" * len(places),
    ]
    for key, formula in FORMULAS.items():
        cells = [cell(r) if (r := row_at(rows, key, p)) is not None else "" for p in places]
        lines.append(f"| {key}: `{formula.replace('|', chr(92) + '|')}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict[str, Any]], path: Path) -> None:
    """suite.png: formulas (rows) x places (columns), each cell coloured by category() and labelled by cell()."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    places = places_of(rows)
    keys = [k for k in FORMULAS if any(row_at(rows, k, p) is not None for p in places)]
    fig, ax = plt.subplots(figsize=(1.6 * len(places) + 2.5, 0.55 * len(keys) + 2.0), dpi=110)
    for i, key in enumerate(keys):
        for j, place in enumerate(places):
            r = row_at(rows, key, place)
            colour = CATEGORIES[category(r)] if r is not None else "white"
            ax.add_patch(plt.Rectangle((j, i), 1, 1, facecolor=colour, edgecolor="white", linewidth=2))
            if r is not None:
                ink = "black" if category(r) == "none" else "white"
                ax.text(j + 0.5, i + 0.5, cell(r), ha="center", va="center", fontsize=8, color=ink)
    ax.set_xlim(0, len(places))
    ax.set_ylim(len(keys), 0)
    ax.set_xticks([j + 0.5 for j in range(len(places))])
    ax.set_xticklabels([f"{s} r {radius}" for s, radius in places], fontsize=8)
    ax.set_yticks([i + 0.5 for i in range(len(keys))])
    ax.set_yticklabels(keys, fontsize=8)
    ax.set_xlabel("X0: centre (A case I's, B case II's) and position radius")
    ax.set_ylabel("formula")
    ax.tick_params(length=0)
    for side in ax.spines.values():
        side.set_visible(False)
    ax.set_title("Which composition verifies each task", fontsize=10)
    ax.legend(
        handles=[Patch(facecolor=c, label=name) for name, c in CATEGORIES.items()],
        title="T time, E event verify;\nA:T / A:E auto does,\nby time / by event",
        title_fontsize=8,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        frameon=False,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    parser.add_argument("--only", nargs="*", default=None, help="run only these task names")
    parser.add_argument(
        "--fresh", action="store_true", help="run the selected tasks again (others stay in the json file)"
    )
    args = parser.parse_args()
    stem = "suite_quick" if args.quick else "suite"
    out = HERE / f"{stem}.json"
    todo = [
        t for t in tasks() if (not args.quick or t["name"] in QUICK) and (args.only is None or t["name"] in args.only)
    ]
    done = {r["name"]: r for r in json.loads(out.read_text())["rows"]} if out.is_file() else {}
    if args.fresh:
        done = {name: r for name, r in done.items() if name not in {t["name"] for t in todo}}
    for i, task in enumerate(todo, 1):
        if task["name"] in done:
            continue
        print(
            f"[{i}/{len(todo)}] {task['name']}: {task['formula']} from {STARTS[task['start']]}, r = {task['radius']} "
            f"(load {load()[0]})",
            flush=True,
        )
        row = run_task(task)
        done[task["name"]] = row
        print(
            f"    sim-feasible: {row['oracle']['feasible']}; "
            + "; ".join(f"{c}: {describe(row[c], c)} ({row[c]['total_s']:.1f} s)" for c in COMPOSITIONS),
            flush=True,
        )
        for comp in COMPOSITIONS:
            if false_verified(row, comp):
                print(
                    f"    FALSE VERIFIED ({comp}): {row[comp]['validation']}, oracle feasible "
                    f"{row['oracle']['feasible']}",
                    flush=True,
                )
        rows = [done[t["name"]] for t in tasks() if t["name"] in done]
        out.write_text(
            json.dumps({"validation_samples": VALIDATION, "oracle_samples": ORACLE_SAMPLES, "rows": rows}, indent=1)
            + "\n"
        )
    rows = [done[t["name"]] for t in tasks() if t["name"] in done]
    text = matrix(rows) + "\n" + table(rows)
    (HERE / f"{stem}.md").write_text(text)
    figure(rows, HERE / f"{stem}.png")
    print(text)
    print(f"figure: {HERE / f'{stem}.png'}")


if __name__ == "__main__":
    main()
