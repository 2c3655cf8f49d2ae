"""--output_json: a binary's report as JSON, its path checked before the
measurement (which can take hours) and the file written whole after it."""

import sys
from typing import Any

from absl import flags

from hexapod_suite import atomic_files

OUTPUT_JSON = flags.DEFINE_string(
    'output_json',
    None,
    'Where to write the report as JSON (checked before '
    'measuring, written atomically).',
)


def check(program: str) -> None:
  """Exits with one line where --output_json's folder cannot take a file."""
  if OUTPUT_JSON.value is None:
    return
  try:
    atomic_files.check_writable(OUTPUT_JSON.value)
  except atomic_files.WriteFailed as error:
    sys.exit(f'{program}: --output_json: {error}')


def write(program: str, report: Any) -> None:
  """Writes `report` to --output_json, if given; a failure is one line."""
  if OUTPUT_JSON.value is None:
    return
  try:
    atomic_files.write_json(OUTPUT_JSON.value, report)
  except atomic_files.WriteFailed as error:
    sys.exit(f'{program}: --output_json: {error}')
