"""experiments/event/replay.py: a verified event run, replayed in closed loop from its run dir and from its bundle."""

import re
import subprocess
import sys

import pytest

from nnltl.config.paths import PROJECT_ROOT

REPLAY = PROJECT_ROOT / "experiments" / "event" / "replay.py"


def command(*args: str) -> str:
    out = subprocess.run([sys.executable, *args], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=1800)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.parametrize(
    "experiment,changes",
    [
        ("waypoint", ["1 -> 2 (xi2)", "2 -> 3 (done: a good prefix)"]),
        pytest.param(
            "gate", ["1 -> 2 (xi2)", "2 -> 3 (done: a good prefix)"], marks=pytest.mark.slow
        ),  # about a minute
    ],
)
def test_replay_prints_the_dfa_changes_and_plots_the_runs(tmp_path, experiment, changes):
    run_dir, bundle = tmp_path / "run", tmp_path / "bundle"
    command(
        "-m",
        "nnltl",
        f"+experiment={experiment}",
        "composition=event",
        "tracking=none",
        "plots.enabled=false",
        "validation.samples=100",
        f"hydra.run.dir={run_dir}",
    )
    out = command(str(REPLAY), str(run_dir), "--runs", "3")
    assert out.count("done after reading") == 3  # every run reaches a good prefix, as verified
    for change in changes:
        assert out.count(change) == 3
    assert (run_dir / "replay.png").stat().st_size > 10_000
    command("-m", "nnltl.deploy.export", str(run_dir), str(bundle))
    x0 = [m.replace(" ", "") for m in re.findall(r"t=0: .* at x = \[(.*)\]", out)]  # as printed: rounded to 3 decimals
    from_bundle = command(str(REPLAY), str(bundle), *(f"--x0={x}" for x in x0), "--png", str(tmp_path / "b.png"))

    def switches(text: str) -> list[str]:
        return re.findall(r"t=\d+: DFA state [^(]*|done after reading x_\d+", text)

    assert switches(from_bundle) == switches(out)  # the bundle's supervisor runs the same way
    assert (tmp_path / "b.png").is_file()
