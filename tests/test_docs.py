"""The user docs stand alone: no issue numbers, machine paths or words about how the work was organised.

Scanned: README.md, docs/**/*.md, conf/**/*.yaml, experiments/README.md, experiments/**/README.md and the
`--help` of every entry point (all patterns); the sources of nnltl/, plugins/, experiments/ and scripts/,
whose docstrings and help strings users read (every pattern but the machine paths: code may name /tmp).

Allowed generic paths: `/home/me/...` (docs/own_problem.md's example user), `/tmp/nnltl-<uid>` (the
tracking service's fallback folder, a place nnltl itself uses) and `/tmp/x_(y)` (docs/bad_input.md's
example of a path Hydra cannot parse unquoted).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from nnltl.config.paths import PROJECT_ROOT

REFERENCES = {
    "an issue number": r"\bissues? ?#?\d+",
    "a #N reference": r"(?<![\w&#/\[(])#\d+\b(?![0-9a-fA-F])",
    "an item number": r"\(items? \d+(?:, \d+)*\)",
    "the shared folder": r"\.\./shared|shared (?:\w+ )?folder|the team's",
    "who did the work": r"other engineers?|engineers'",
    "the brief": r"\bthe brief\b",
    "a working session": r"\b(?:this|last|previous|second|third|same|one) sessions?\b|the session's",
    "a stop of the work": r"\bthis stop\b",
}
MACHINE_PATHS = {
    "a machine path": r"/work/|/root/|/Users/\w|/home/(?!me/)\w|/tmp/(?!nnltl-<uid>|x_\(y\))|`/tmp`",
}
DOCS = ["README.md", "docs/**/*.md", "conf/**/*.yaml", "experiments/README.md", "experiments/**/README.md"]
SOURCES = ["nnltl/**/*.py", "plugins/**/*.py", "experiments/**/*.py", "scripts/*"]
ENTRY_POINTS = [
    "nnltl",
    "nnltl.training.train",
    "nnltl.reach.bench",
    "nnltl.deploy.export",
    "nnltl.track.service",
    "nnltl.training.evaluate",
]


def files(patterns: list[str]) -> list[Path]:
    return sorted({p for pattern in patterns for p in PROJECT_ROOT.glob(pattern) if p.is_file()})


def findings(text: str, patterns: dict[str, str]) -> list[str]:
    """Every line of `text` that matches a pattern, with what it names."""
    return [
        f"{n}: {what}: {line.strip()}"
        for n, line in enumerate(text.splitlines(), 1)
        for what, pattern in patterns.items()
        if re.search(pattern, line, re.IGNORECASE)
    ]


@pytest.mark.parametrize(
    "text, expected",
    [
        ("see issue 17, item 2", ["an issue number"]),
        ("fixed in #12", ["a #N reference"]),
        ("colour #1f77b4 and [#3](x)", []),
        ("## Deep formulas (item 6)", ["an item number"]),
        ("file not found: /work/main/no/such.onnx", ["a machine path"]),
        ("`--config-dir /home/me/my_conf`, `/tmp/nnltl-<uid>`", []),
        ("out_dir=/tmp/try", ["a machine path"]),
        ("while three other engineers' jobs ran", ["who did the work"]),
        ("copied from the team's shared benchmark folder", ["the shared folder"]),
        ("the previous commit in a `/tmp` worktree", ["a machine path"]),
        ("run this session at load 5", ["a working session"]),
        ("in its own session, so Ctrl-C", []),
    ],
)
def test_the_patterns_catch_what_they_name(text, expected):
    assert [f.split(": ")[1] for f in findings(text, REFERENCES | MACHINE_PATHS)] == expected


def test_the_docs_stand_alone():
    found = [
        f"{p.relative_to(PROJECT_ROOT)}:{f}"
        for p in files(DOCS)
        for f in findings(p.read_text(encoding="utf-8"), REFERENCES | MACHINE_PATHS)
    ]
    assert not found, "\n".join(found)


def test_the_sources_docstrings_and_comments_stand_alone():
    found = [
        f"{p.relative_to(PROJECT_ROOT)}:{f}"
        for p in files(SOURCES)
        for f in findings(p.read_text(encoding="utf-8", errors="replace"), REFERENCES)
    ]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("module", ENTRY_POINTS)
def test_the_help_stands_alone(module):
    out = subprocess.run(
        [sys.executable, "-m", module, "--help"], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0 and out.stdout.strip(), out.stderr
    found = findings(out.stdout, REFERENCES | MACHINE_PATHS)
    assert not found, "\n".join(found)
