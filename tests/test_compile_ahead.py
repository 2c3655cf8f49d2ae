"""The shares compiled ahead are what the engines' steps compile."""

import json
import subprocess
import sys

import pytest

from hexapod_suite import compile_ahead

# In a fresh process (nothing compiled or loaded yet): the shares walked,
# then the engines' own episodes (both action spaces, random actions, one
# batched episode restarted while the others go on); which of the suite's
# formulas gained a signature in the second part. Each share in this process
# loads its code from the cache the test session filled (or compiles it).
_WALKS = """
import json, sys
import numpy as np
from numba.core import dispatcher
from hexapod_suite import batched, compile_ahead, suite

def signatures():
  return {
      f'{name}.{key}': set(map(str, value.signatures))
      for name, module in list(sys.modules.items())
      if name.startswith('hexapod_suite')
      for key, value in vars(module).items()
      if isinstance(value, dispatcher.Dispatcher)
  }

for share in compile_ahead.SHARES.values():
  share()
before = signatures()
rng = np.random.default_rng(0)
for space in ('cpg', 'joints'):
  engine = batched.BatchedWalk('rough_walk', {'action_space': space}, nthread=1)
  size = engine.action_spec().shape[0]
  engine.reset([1, 2, 1])
  for step in range(4):
    actions = rng.uniform(-1, 1, (len(engine.running), size))
    if space == 'joints':
      actions = actions * 0.1 + engine.standing_joint_angles
    engine.step(actions)
    if step == 1:
      engine.reset([5], ids=[0])
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'action_space': space})
  env.reset()
  for _ in range(3):
    env.step(np.zeros(env.action_spec().shape))
after = signatures()
print(json.dumps({
    name: sorted(signatures - before.get(name, set()))
    for name, signatures in after.items()
    if signatures - before.get(name, set())
}))
"""


def test_the_shares_compile_every_formula_the_steps_meet():
  output = subprocess.run(
      [sys.executable, '-c', _WALKS],
      capture_output=True,
      text=True,
      check=True,
      timeout=600,
  ).stdout
  compiled_later = json.loads(output.strip().splitlines()[-1])
  assert compiled_later == {}


def test_a_share_compiled_is_stamped_and_not_compiled_again():
  compile_ahead.compile_ahead(['batched_step'])
  assert compile_ahead.missing(['batched_step']) == ()
  assert compile_ahead.compile_ahead(['batched_step']) == ()


def test_an_unknown_share_is_refused():
  with pytest.raises(ValueError, match='No share'):
    compile_ahead.missing(['batched_walk'])
