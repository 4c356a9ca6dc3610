"""Rewrite the settings tables of the docs pages and the key lists of the stage YAMLs given (default: docs/*.md and
conf/**/*.yaml) from the stages' settings dataclasses: python scripts/settings_tables.py [FILE ...]"""

import sys
from pathlib import Path

from nnltl.config.settings import fill_key_lists, fill_tables, register_schemas

ROOT = Path(__file__).resolve().parents[1]


def main(pages: list[str]) -> None:
    register_schemas()
    for page in [Path(p) for p in pages] or [
        *sorted((ROOT / "docs").glob("*.md")),
        *sorted(ROOT.glob("conf/**/*.yaml")),
    ]:
        text = page.read_text()
        filled = fill_key_lists(text) if page.suffix == ".yaml" else fill_tables(text)
        if filled != text:
            page.write_text(filled)
            print(f"updated {page}")


if __name__ == "__main__":
    main(sys.argv[1:])
