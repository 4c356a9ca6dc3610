"""A sweep's summary: every job's verdict and times as a table (markdown + CSV) and a picture.

Jobs are read back from the sweep dir (each job's result.json and the .hydra/ files Hydra writes
beside it), so the summary does not depend on where or in which process the jobs ran.
"""

from __future__ import annotations

import csv
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import OmegaConf

from nnltl.compose.record import RecordError, RunRecord
from nnltl.figures.style import DEFAULT_AXIS_NAMES
from nnltl.run.results import state_names, strategy_brief
from nnltl.run.run_names import outcome

if TYPE_CHECKING:
    from matplotlib.figure import Figure

log = logging.getLogger("nnltl.sweep")
VERDICT_COLOURS = {"verified": "tab:green", "not_verified": "tab:red", "error": "tab:gray", "missing": "black"}
# Why a job ended as it did (its verdict, or for not_verified what the simulations of its failed edges said).
OUTCOME_COLOURS = {
    "verified": "tab:green",
    "real failure": "tab:red",
    "no common H": "tab:orange",
    "conservatism": "tab:purple",
    "undecided": "tab:olive",
    "error": "tab:gray",
    "missing": "black",
}
# The same reasons as a mark in each map cell, so the map reads without colour (in print, for colour-blind readers).
OUTCOME_MARKS = {
    "verified": "\u2713",
    "real failure": "\u2717",
    "no common H": "H",
    "conservatism": "C",
    "undecided": "?",
    "error": "!",
    "missing": "\u2013",
}
REGION_STYLE = {
    "facecolor": "lightsteelblue",
    "edgecolor": "steelblue",
    "alpha": 0.35,
    "lw": 1.0,
}  # regions under the map's cells
TIMES = (
    "total",
    "setup",
    "dfa",
    "search",
    "reach",
    "validation",
    "plots",
    "tracking",
    "startup",
)  # startup: one-time imports, not in total


@dataclass
class Job:
    """One sweep job as read back from its run dir."""

    dir: str  # relative to the sweep dir
    overrides: dict[str, str]  # its command-line overrides (key -> value)
    record: RunRecord | None  # its result.json read back; None when it wrote none or one that cannot be read
    center: list[float] | None  # centre of its initial set, if the config gives one
    regions: dict[str, Region] = field(default_factory=dict)  # its spec's regions, drawn under the map
    axis_names: list[str] = field(default_factory=lambda: list(DEFAULT_AXIS_NAMES))  # its plots.axis_names
    unread: str | None = None  # why a result.json it wrote cannot be read

    def axis_name(self, d: int) -> str:
        return self.axis_names[d] if d < len(self.axis_names) else f"x{d}"

    @property
    def verdict(self) -> str:
        """Its verdict, or "missing"."""
        return self.record.verdict.value if self.record is not None else "missing"

    @property
    def outcome(self) -> str:
        """Why it ended as it did (nnltl.run.run_names.outcome), or "missing"."""
        return outcome(self.record) if self.record is not None else "missing"

    @property
    def timings(self) -> dict[str, float]:
        return self.record.timings if self.record is not None else {}

    @property
    def error(self) -> str:
        return (self.record.error if self.record is not None else self.unread) or ""

    def attempt_lines(self, at: str = "at step") -> list[str]:
        """Each attempt: its controller, where (as its own job's DFA names its states), outcome and step."""
        if self.record is None:
            return []
        names = state_names(self.record)
        return [f"{a.controller} {a.where(names)}: {a.outcome.value} {at} {a.step}" for a in self.record.attempts]


@dataclass(frozen=True)
class Region:
    """A region of a job's spec as the map draws it: the box lo..hi over the state dimensions dims."""

    lo: list[float]
    hi: list[float]
    dims: list[int]


def collect(sweep_dir: Path) -> list[Job]:
    """Every job dir under sweep_dir (one with a .hydra/ or a result.json), in job order."""
    dirs = {p.parent.parent for p in sweep_dir.rglob(".hydra/overrides.yaml")} | {
        p.parent for p in sweep_dir.rglob("result.json")
    }
    jobs = [_read_job(sweep_dir, d) for d in dirs if d != sweep_dir]
    return sorted(jobs, key=lambda j: [int(p) if p.isdigit() else p for p in Path(j.dir).parts])


def _read_job(sweep_dir: Path, job_dir: Path) -> Job:
    record, unread = _record(job_dir / "result.json")
    overrides: dict[str, str] = {}
    if (job_dir / ".hydra" / "overrides.yaml").exists():
        for line in OmegaConf.to_container(OmegaConf.load(job_dir / ".hydra" / "overrides.yaml")):
            key, _, value = str(line).partition("=")
            overrides[key.lstrip("+~")] = _unquote(value)
    config = _config(job_dir / ".hydra" / "config.yaml")
    spec = config.get("spec") or {}
    names = (config.get("plots") or {}).get("axis_names") or DEFAULT_AXIS_NAMES
    return Job(
        str(job_dir.relative_to(sweep_dir)),
        overrides,
        record,
        _center(spec),
        _regions(spec),
        [str(n) for n in names],
        unread,
    )


def _record(path: Path) -> tuple[RunRecord | None, str | None]:
    """A job's record; None when it wrote no result.json, or (with a warning and why) one that cannot be read back."""
    if not path.exists():
        return None, None
    try:
        return RunRecord.read(path), None
    except (
        RecordError
    ) as exc:  # a truncated, foreign or older file: the job counts as missing, the others are summarised
        log.warning("sweep: %s: the job counts as missing", exc)
        return None, str(exc)


def _config(config_path: Path) -> dict[str, Any]:
    """The job's resolved config ({} when it is missing or does not resolve)."""
    if not config_path.exists():
        return {}
    try:
        return OmegaConf.to_container(OmegaConf.load(config_path), resolve=True) or {}
    except Exception:  # noqa: BLE001 - a config that cannot be read just gives no centre, regions or axis names
        return {}


def _regions(spec: dict[str, Any]) -> dict[str, Region]:
    """The spec's regions (dims: their own, else spec.region_dims, else the first len(lo))."""
    out = {}
    for name, node in (spec.get("regions") or {}).items():
        try:
            lo, hi = [float(v) for v in node["lo"]], [float(v) for v in node["hi"]]
            dims = [int(d) for d in node.get("dims") or spec.get("region_dims") or range(len(lo))]
        except (KeyError, TypeError, ValueError):  # a region the map cannot read is not drawn
            continue
        out[str(name)] = Region(lo, hi, dims)
    return out


def _center(spec: dict[str, Any]) -> list[float] | None:
    """The centre of the job's spec.initial_set (`center`, or the middle of `lo`/`hi`)."""
    node = spec.get("initial_set") or {}
    try:
        if "center" in node:
            return [float(v) for v in node["center"]]
        if "lo" in node and "hi" in node:
            return [(float(a) + float(b)) / 2 for a, b in zip(node["lo"], node["hi"], strict=True)]
    except Exception:  # noqa: BLE001 - a centre that cannot be read is just not drawn
        return None
    return None


def _unquote(value: str) -> str:
    """An override value without the quotes the command line needed ('F l1' -> F l1)."""
    return value[1:-1] if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"" else value


def swept_keys(jobs: list[Job]) -> list[str]:
    """Override keys whose value differs between jobs, in command-line order."""
    keys: list[str] = []
    for job in jobs:
        keys += [k for k in job.overrides if k not in keys]
    return [k for k in keys if len({j.overrides.get(k) for j in jobs}) > 1]


def rows(jobs: list[Job]) -> tuple[list[str], list[list[str]]]:
    """The summary table: header and one row per job."""
    keys = swept_keys(jobs)
    header = [
        "job",
        *keys,
        "verdict",
        "why",
        "strategy",
        "attempts",
        "reach_calls",
        *(f"{t}_s" for t in TIMES),
        "error",
    ]
    body = []
    for job in jobs:
        strategy = strategy_brief(job.record) if job.record is not None else ""
        times = job.timings
        # the jobs' formulas may differ: each attempt names its states as its own job's DFA means them
        attempts = "; ".join(job.attempt_lines(at="at"))
        calls = job.record.search.get("reach_calls", "") if job.record is not None else ""
        body.append(
            [
                job.dir,
                *(job.overrides.get(k, "") for k in keys),
                job.verdict,
                job.outcome,
                strategy,
                attempts,
                str(calls),
                *(f"{times[t]:.3f}" if t in times else "" for t in TIMES),
                job.error,
            ]
        )
    return header, body


def markdown(jobs: list[Job]) -> str:
    """summary.md: a narrow table (job, swept values by their key's last part, verdict, why, strategy, seconds)
    that a markdown preview shows at a readable width, then each job's attempts, reach calls, stage times, error."""
    keys = swept_keys(jobs)
    lasts = [k.rpartition(".")[2] for k in keys]
    names = [last if lasts.count(last) == 1 else key for key, last in zip(keys, lasts, strict=True)]
    counts = {v: sum(j.verdict == v for j in jobs) for v in VERDICT_COLOURS}
    lines = [
        f"# Sweep summary: {len(jobs)} jobs, " + ", ".join(f"{n} {v}" for v, n in counts.items() if n),
        "",
        _md_row(["job", *names, "verdict", "why", "strategy", "total s"]),
        "|" + "---|" * (len(names) + 5),
    ]
    for job in jobs:
        total = job.timings.get("total")
        lines.append(
            _md_row(
                [
                    job.dir,
                    *(job.overrides.get(k, "") for k in keys),
                    job.verdict,
                    job.outcome,
                    strategy_brief(job.record) if job.record is not None else "",
                    f"{total:.2f}" if total is not None else "",
                ]
            )
        )
    lines += ["", "Every stage's seconds, one column each: summary.csv.", ""]
    for job in jobs:
        swept = ", ".join(f"{n}={job.overrides.get(k, '')}" for n, k in zip(names, keys, strict=True))
        lines += [f"## Job {job.dir}" + (f": {swept}" if swept else ""), ""]
        lines += [f"- {line}" for line in job.attempt_lines()]
        if job.record is not None and "reach_calls" in job.record.search:
            lines.append(f"- reach calls: {job.record.search['reach_calls']}")
        times = job.timings
        if times:
            lines.append("- seconds: " + ", ".join(f"{t} {times[t]:.3f}" for t in TIMES if t in times))
        if job.error:
            lines.append(f"- error: {job.error}")
        lines.append("")
    return "\n".join(lines)


def _md_row(cells: list[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def write_tables(jobs: list[Job], out_dir: Path, stem: str) -> list[Path]:
    """<stem>.md (markdown) and <stem>.csv (rows) in out_dir."""
    header, body = rows(jobs)
    md = out_dir / f"{stem}.md"
    md.write_text(markdown(jobs), encoding="utf-8")
    path = out_dir / f"{stem}.csv"
    with path.open("w", newline="", encoding="utf-8") as f:
        csv.writer(f).writerows([header, *body])
    return [md, path]


def plot_map(jobs: list[Job], path: Path) -> Path:
    """The verdict over the swept initial-set centres (one panel per value of the other swept keys).

    x, y: the first two centre coordinates that differ between jobs; with none differing, the
    picture is each job's total time instead, coloured by verdict. Each cell is coloured and marked
    by its outcome (`outcome`: why a job failed); the regions of the jobs' spec lie under the cells.
    """
    from matplotlib.patches import Patch

    centred = [j for j in jobs if j.center is not None]
    dims = [
        d for d in range(min((len(j.center) for j in centred), default=0)) if len({j.center[d] for j in centred}) > 1
    ][:2]
    fig = _plot_centres(centred, dims) if dims else _plot_times(jobs)
    present = [v for v in OUTCOME_COLOURS if any(j.outcome == v for j in jobs)]
    handles = [Patch(color=OUTCOME_COLOURS[v], label=f"{OUTCOME_MARKS[v]} {v}") for v in present]
    if dims and any(_drawn_regions(j, dims) for j in centred):
        handles.append(Patch(**REGION_STYLE, label="region (projected)"))
    ncol = min(len(handles), 3)
    fig.legend(handles=handles, loc="lower center", ncol=ncol, frameon=False)
    legend_rows = -(-len(handles) // ncol) if handles else 0
    fig.tight_layout(
        rect=(0, (0.3 * legend_rows + 0.1) / fig.get_figheight(), 1, 0.95)
    )  # the legend below, inside the figure
    fig.savefig(path, dpi=110)
    return path


def draw_map(path: Path, jobs: list[Job]) -> list[str]:
    """plot_map as a figure session draws it (nnltl.figures.worker): the path written, in a list."""
    return [str(plot_map(jobs, path))]


def _figure(figsize: tuple[float, float]) -> Figure:
    """A matplotlib Figure on its own Agg canvas: no pyplot, so the process's backend and figure registry are left alone."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return FigureCanvasAgg(Figure(figsize=figsize)).figure


def _plot_centres(jobs: list[Job], dims: list[int]) -> Figure:
    """Scatter of the centres, one panel per combination of the swept keys that are not the centre."""
    others = [k for k in swept_keys(jobs) if _varies_at_fixed_center(jobs, k)]
    groups: dict[str, list[Job]] = {}
    for job in jobs:
        groups.setdefault(", ".join(f"{k}={job.overrides.get(k, '')}" for k in others), []).append(job)
    n = len(groups)
    cols = min(n, 3)
    fig = _figure((max(6.0, 4.6 * cols), 4.2 * ((n + cols - 1) // cols) + 1.0))
    axes = fig.subplots((n + cols - 1) // cols, cols, squeeze=False)
    for ax, (label, group) in zip(axes.flat, groups.items(), strict=False):  # the grid's last row may have spare panels
        _draw_regions(ax, _drawn_regions(group[0], dims), dims)
        xs = [j.center[dims[0]] for j in group]
        ys = [j.center[dims[1]] if len(dims) > 1 else 0.0 for j in group]
        ax.scatter(xs, ys, c=[OUTCOME_COLOURS[j.outcome] for j in group], s=260, marker="s", edgecolors="k", zorder=3)
        for x, y, j in zip(xs, ys, group, strict=True):
            ax.text(
                x,
                y,
                OUTCOME_MARKS[j.outcome],
                ha="center",
                va="center",
                fontsize=10,
                weight="bold",
                color="white",
                zorder=4,
                gid="outcome mark",
            )
            total = j.timings.get("total")
            ax.annotate(
                f"{total:.1f}s" if total is not None else "",
                (x, y),
                textcoords="offset points",
                xytext=(0, -20),
                ha="center",
                fontsize=7,
                zorder=4,
            )
        ax.set_xlabel(f"X0 centre: {group[0].axis_name(dims[0])}")  # the state names the edge figures use
        ax.set_ylabel(f"X0 centre: {group[0].axis_name(dims[1])}" if len(dims) > 1 else "")
        ax.set_title(label or "verdict per X0 centre", fontsize=8)
        ax.margins(0.25)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle("Sweep: verdict over the initial-set centres")
    return fig


def _drawn_regions(job: Job, dims: list[int]) -> dict[str, Region]:
    """The job's regions over both map axes (with one map axis: over it)."""
    return {n: r for n, r in job.regions.items() if set(dims) <= set(r.dims)}


def _draw_regions(ax: Any, regions: dict[str, Region], dims: list[int]) -> None:
    """Each region's box projected on the map's axes (a band with one axis), named, under the cells."""
    from matplotlib.patches import Rectangle

    for name, r in regions.items():
        lo = [r.lo[r.dims.index(d)] for d in dims]
        hi = [r.hi[r.dims.index(d)] for d in dims]
        if len(dims) == 1:  # one swept coordinate: the map's y is 0, the region a band across it
            ax.axvspan(lo[0], hi[0], zorder=1, **REGION_STYLE)
            ax.text(
                (lo[0] + hi[0]) / 2, 1.0, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=8
            )
            continue
        ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], zorder=1, **REGION_STYLE))
        ax.annotate(
            name,
            (hi[0], hi[1]),
            textcoords="offset points",
            xytext=(2, 2),
            fontsize=8,
            color="steelblue",
            weight="bold",
            zorder=2,
        )


def _plot_times(jobs: list[Job]) -> Figure:
    """Bars: each job's total seconds, coloured and marked by outcome, labelled by its swept values."""
    keys = swept_keys(jobs)
    labels = [", ".join(j.overrides.get(k, "") for k in keys) or j.dir for j in jobs]
    fig = _figure((9, 0.45 * len(jobs) + 2.0))
    ax = fig.subplots()
    totals = [j.timings.get("total", 0.0) for j in jobs]
    ax.barh(range(len(jobs)), totals, color=[OUTCOME_COLOURS[j.outcome] for j in jobs])
    for k, (total, job) in enumerate(zip(totals, jobs, strict=True)):
        ax.text(total, k, f" {OUTCOME_MARKS[job.outcome]} {job.outcome}", va="center", fontsize=7, gid="outcome mark")
    ax.set_xlim(0, 1.35 * max(totals, default=0.0) or 1.0)  # room for the marks after the bars
    ax.set_yticks(range(len(jobs)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("total seconds")
    ax.set_title("Sweep: verdict and time per job" + (f" ({', '.join(keys)})" if keys else ""), fontsize=9)
    return fig


def _varies_at_fixed_center(jobs: list[Job], key: str) -> bool:
    """True when `key` takes several values among jobs with the same centre (it is not a centre key)."""
    seen: dict[tuple, set] = {}
    for job in jobs:
        seen.setdefault(tuple(job.center), set()).add(job.overrides.get(key))
    return any(len(values) > 1 for values in seen.values())
