"""Checks of the numbers a user hands the suite, in one place.

Every number argument (a terrain's size, a time limit, a filter's time
constant, ARS's step size) is refused where it enters, in words that name
it: a bool or a string is no number (TypeError), NaN, an infinity or a value
out of its range is a ValueError. Left to numpy and MuJoCo they overflowed,
divided by zero, or crashed the process.
"""

import math
import numbers
from typing import Callable, Optional

import numpy as np

_ERR_BOUND = '{name} must be {bound}, got {value!r}.'
_ERR_NOT_REAL = '{name} must be a real number, {bound}; got {value!r}.'
_ERR_INTEGER = '{name} must be an integer >= {low}, got {value!r}.'


def checked_real(
    value, name: str, bound: str, within: Callable[[float], bool]
) -> float:
  """`value` as a float: TypeError unless it is a real number (a bool or a
  string is not), ValueError unless it is finite and `within(value)`.

  The suite's one check of a number argument; `bound` says in words what
  `within` allows, for the message, which names the argument.
  """
  number = real_or_none(value)
  if number is None:
    raise TypeError(_ERR_NOT_REAL.format(name=name, bound=bound, value=value))
  if not (math.isfinite(number) and within(number)):
    raise ValueError(_ERR_BOUND.format(name=name, bound=bound, value=value))
  return number


def checked_integer(value, name: str, low: int) -> int:
  """`value` as a Python int: ValueError naming `name` unless it is an
  integer (not a bool) of at least `low`."""
  if (
      not isinstance(value, numbers.Integral)
      or isinstance(value, bool)
      or value < low
  ):
    raise ValueError(_ERR_INTEGER.format(name=name, low=low, value=value))
  return int(value)


def real_or_none(value) -> Optional[float]:
  """`value` as a float if it is a real number (a Python or numpy number,
  or a 0-d array of one; not a bool), else None. Beyond a float's range it
  is infinite."""
  if isinstance(value, np.ndarray) and value.ndim == 0:
    if value.dtype.kind not in 'iuf':
      return None
    value = value[()]
  if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
    return None
  try:
    return float(value)
  except OverflowError:  # An int beyond 1.8e308.
    return -math.inf if value < 0 else math.inf
