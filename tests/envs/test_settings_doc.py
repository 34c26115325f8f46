"""docs/settings.md: the table of settings names a source for every row and covers every algo config."""

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SOURCES = ("paper", "authors' code", "original", "corl", "jrlzoo", "rlpd", "our choice")


def _rows(text: str) -> list[dict[str, str]]:
    """Rows of every Markdown table as {header: cell}."""
    rows, header = [], None
    for line in text.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if header is None:
            header = [cell.lower() for cell in cells]
        elif not all(re.fullmatch(r"-+", cell) for cell in cells):
            rows.append(dict(zip(header, cells, strict=True)))
    return rows


def test_every_row_names_a_source_and_every_algo_config_has_rows():
    rows = _rows((REPO / "docs" / "settings.md").read_text())
    assert len(rows) > 50
    for row in rows:
        assert set(row) == {"algo", "setting", "value", "source"}
        assert row["value"] and row["setting"], row
        assert any(source in row["source"].lower() for source in SOURCES), row
    covered = {name.strip() for row in rows for name in row["algo"].split(",")}
    covered |= {f"esr_n{n}" for n in (2, 4, 6, 8)} if "esr_n2..n8" in covered else set()
    configs = {path.stem for path in (REPO / "recipes" / "config" / "algo").glob("*.yaml")} | {"esr_author"}
    assert configs <= covered, sorted(configs - covered)
