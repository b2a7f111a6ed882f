"""The README's catalogue of bad inputs is what the tool says today (>= 20 cases, exit 2 or 3)."""

from __future__ import annotations

import importlib.util
import re

from conftest import ROOT


def _catalog():
    spec = importlib.util.spec_from_file_location("error_catalog", ROOT / "scripts" / "error_catalog.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_catalogue_is_current():
    catalog = _catalog()
    table = catalog.table()
    readme = (ROOT / "README.md").read_text()
    shown = readme[readme.index(catalog.START) + len(catalog.START):readme.index(catalog.END)].strip()
    assert shown == table, "run: python scripts/error_catalog.py --write"
    rows = [r for r in table.splitlines()[2:]]
    assert len(rows) >= 20
    for row in rows:
        message, code = re.match(r".*\| `(.*)` \| (\d) \|$", row).groups()
        assert code in ("2", "3")
        assert message.startswith("vmscap: error: ") and "\n" not in message
