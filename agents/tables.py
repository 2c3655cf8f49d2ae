"""Plain-text tables for the binaries' reports."""

from typing import Any, Callable, Sequence

Column = tuple[str, Callable[[dict], Any], str]  # Header, value, format spec.


def format_table(rows: Sequence[dict], columns: Sequence[Column]) -> str:
  """A header line and one ' | '-separated line per row."""
  lines = [' | '.join(header for header, _, _ in columns)]
  for row in rows:
    lines.append(' | '.join(format(value(row), spec)
                            for _, value, spec in columns))
  return '\n'.join(lines)
