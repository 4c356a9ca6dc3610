"""The dashboard in a real browser: experiments/dashboard/screenshots.py into tmp_path, every PNG non-blank.

The script runs a 4-job tracked sweep and one run into a fresh SQLite store, starts `mlflow ui`
and takes its screenshots with headless Chromium, waiting on each page for its own content (a run
name, an artifact's text, a loaded image); it exits 1 if a page never shows it. Needs
/usr/bin/chromium, which `.ci/run` installs (`make setup` does not: only this test needs it); the
test is skipped where it is absent. Takes 1-5 minutes on 2 cores.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
SHOTS = [
    "runs_table.png",
    "runs_view.png",
    "runs_filtered.png",
    "child_run.png",
    "parent_summary.png",
    "parent_verdict_map.png",
    "run_plot.png",
]
# Distinct colours: a blank page has 1, MLflow's sidebar over an empty page about 480 (measured), the
# six pages 1200-3100 (measured at 1400x900).
MIN_COLOURS = 900


@pytest.mark.slow
@pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="no /usr/bin/chromium (Debian: apt-get install chromium); "
    "the dashboard screenshots need a real headless browser",
)
def test_dashboard_screenshots(tmp_path: Path) -> None:
    from PIL import Image

    out = tmp_path / "images"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "dashboard" / "screenshots.py"),
            "--out",
            str(out),
            "--work",
            str(tmp_path / "work"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    for name in SHOTS:
        path = out / name
        assert path.exists(), f"{name} missing\n{proc.stdout[-2000:]}"
        with Image.open(path) as image:
            assert image.size == (1400, 900), (name, image.size)
            colours = image.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is not None and len(colours) > MIN_COLOURS, f"{name} looks blank: {len(colours or [])} colours"
