"""`python -m nnltl --help`: the tool's own help, with the experiments and stage choices found in conf/."""

import subprocess
import sys

from nnltl.config.paths import PROJECT_ROOT
from nnltl.run.app import CONF_DIR
from nnltl.run.help import help_text


def test_help_lists_every_experiment_and_stage_choice():
    text = help_text(CONF_DIR)
    for path in (CONF_DIR / "experiment").glob("*.yaml"):
        assert f"  {path.stem} " in text
    for stage in ("reach", "search", "composition", "dfa", "tracking"):
        for path in (CONF_DIR / stage).glob("*.yaml"):
            assert f"{stage}={path.stem} " in text
    assert "+experiment=NAME" in text and "verify.rule" in text and "Hydra" not in text.splitlines()[0]


def test_the_command_prints_it_and_exits_0():
    out = subprocess.run(
        [sys.executable, "-m", "nnltl", "--help"], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=1800
    )
    assert (
        out.returncode == 0
        and out.stdout.startswith("nnltl: verified compositions")
        and "powered by Hydra" not in out.stdout
    )
