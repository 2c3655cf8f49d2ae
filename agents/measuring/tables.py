"""Plain-text tables for the binaries' reports."""

from typing import Any, Callable, Sequence, Union

# Header, value (a row's key, or a function of the row), format spec.
Column = tuple[str, Union[str, Callable[[dict], Any]], str]


def format_table(rows: Sequence[dict], columns: Sequence[Column]) -> str:
  """A header line and one ' | '-separated line per row."""
  lines = [' | '.join(header for header, _, _ in columns)]
  for row in rows:
    lines.append(
        ' | '.join(
            format(row[value] if isinstance(value, str) else value(row), spec)
            for _, value, spec in columns
        )
    )
  return '\n'.join(lines)
