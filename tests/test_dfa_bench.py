"""The DFA builder benchmark runs and every row agrees (same language and size)."""

import subprocess
import sys

from nnltl.config.paths import PROJECT_ROOT


def test_dfa_bench_small_run_prints_agreeing_rows():
    out = subprocess.run(
        [sys.executable, str(PROJECT_ROOT / "experiments" / "dfa_bench.py"), "--k-max", "2", "--runs", "1"],
        capture_output=True,
        text=True,
        timeout=1800,
        cwd=PROJECT_ROOT,
    )
    assert out.returncode == 0, out.stderr
    rows = [line for line in out.stdout.splitlines() if line.startswith("| ") and not line.startswith("| formula")]
    assert len(rows) == 5 + 3 * 2  # the paper's formulas, three families for k = 1, 2
    assert all(line.rstrip().endswith("| yes |") for line in rows), out.stdout
    assert any(line.startswith("| unordered k=2 | 2 | 4 | 4 | 4 |") for line in rows)
