"""Rewrite the settings tables of the docs pages given (default: docs/*.md) from the stages' settings dataclasses:
python scripts/settings_tables.py [PAGE ...]"""

import sys
from pathlib import Path

from nnltl.config.settings import fill_tables, register_schemas

ROOT = Path(__file__).resolve().parents[1]


def main(pages: list[str]) -> None:
    register_schemas()
    for page in [Path(p) for p in pages] or sorted((ROOT / "docs").glob("*.md")):
        text = page.read_text()
        filled = fill_tables(text)
        if filled != text:
            page.write_text(filled)
            print(f"updated {page}")


if __name__ == "__main__":
    main(sys.argv[1:])
