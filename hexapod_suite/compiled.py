"""How the suite's per-step formulas run: compiled by numba, cached on disk.

A control step evaluates the observation, the CPG mapping and inverse
kinematics, the reward terms and the termination: over a hundred small array
operations, too many to dispatch one by one from numpy next to a batch's
physics (WORKSPACE.md, "The batched engine"). A compiled formula is one call for
one robot (the Composer task) or for a batch (the batched engine) alike, and
it is still the one implementation both use.

Compiled formulas take arrays and numbers, not lists; their arithmetic is
IEEE's, operation by operation as written (no fast-math), and their
transcendental functions are the C library's.
"""

from typing import Callable

import numba


def formula(function: Callable) -> Callable:
  """Compiles `function` (numpy code on arrays of any leading shape).

  Each argument type is compiled once per machine and kept in `__pycache__`
  (or numba's user cache), so a new process loads it instead of compiling.
  Division by zero gives inf or nan, as in numpy.
  """
  return numba.njit(cache=True, error_model='numpy')(function)
