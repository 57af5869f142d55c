"""Benchmark output convention: a readable table on stdout and flat JSON (units in key names)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Mapping, Sequence


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--json PATH`` option every benchmark takes."""
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="also write the numbers as flat JSON to PATH")


def format_table(rows: Sequence[Mapping[str, object]], title: str = "") -> str:
    """Render rows (dicts with the same keys) as an aligned plain-text table."""
    if not rows:
        return f"{title}\n(no rows)" if title else "(no rows)"
    columns = list(rows[0].keys())
    cells = [[_fmt(row.get(c, "")) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) for c, w in zip(columns, widths))
    out = [title] if title else []
    out += [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(v.rjust(w) if _is_number(v) else v.ljust(w) for v, w in zip(r, widths)) for r in cells]
    return "\n".join(out)


def emit(rows: Sequence[Mapping[str, object]], flat: Mapping[str, object], json_path: Path | None,
         title: str = "") -> None:
    """Print the table; write ``flat`` (key -> number/string, units in key names) to ``json_path`` if given."""
    print(format_table(rows, title))
    if json_path is not None:
        write_json(json_path, flat)


def write_json(path: Path, flat: Mapping[str, object]) -> None:
    """A benchmark's flat results as sorted, indented JSON (folders made as needed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(dict(flat), indent=2, sort_keys=True) + "\n")
    print(f"wrote {path}")


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) < 1e5 else f"{value:.3e}"
    return str(value)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
