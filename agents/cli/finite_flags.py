"""Float flags that must be finite numbers.

absl's bounds compare, and every comparison with NaN is false, so
`--difficulty=nan` passes `lower_bound=0, upper_bound=1`; a NaN (or an
infinite) difficulty, timeout or step size would then reach the library.
"""

import math
from typing import Optional

from absl import flags


def define(
    name: str,
    default: Optional[float],
    help_: str,
    lower_bound: Optional[float] = None,
    upper_bound: Optional[float] = None,
) -> flags.FlagHolder:
  """flags.DEFINE_float, refusing NaN and infinities (None stays allowed
  where it is the default)."""
  holder = flags.DEFINE_float(
      name, default, help_, lower_bound=lower_bound, upper_bound=upper_bound
  )
  flags.register_validator(
      name,
      lambda value: value is None or math.isfinite(value),
      message=f'--{name} must be a finite number.',
  )
  return holder
