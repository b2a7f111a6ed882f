"""The README's table of robots, rendered from the registry (`vmscap.model.registry`).

    python scripts/robots_table.py            # print the table
    python scripts/robots_table.py --write    # refresh it in README.md (between the markers)

`tests/test_registry.py` checks that the README's table is the registry's.
"""

from __future__ import annotations

import sys
from pathlib import Path

from vmscap.model.registry import markdown_table

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- robots:start -->", "<!-- robots:end -->"


def main(argv: list[str]) -> int:
    table = markdown_table()
    if "--write" not in argv:
        print(table)
        return 0
    readme = ROOT / "README.md"
    text = readme.read_text()
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(f"{head}{START}\n{table}\n{END}{tail}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
