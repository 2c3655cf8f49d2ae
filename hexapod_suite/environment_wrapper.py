"""The base of the suite's dm_env wrappers: everything forwarded.

A wrapper overrides what it changes (`wrappers.CPGAction` the action,
`randomization.NoisyObservation` the observation); the rest, `.physics` and
`.task` included, is the wrapped environment's.
"""

import dm_env


class Wrapper(dm_env.Environment):
  """Forwards every call and attribute to the wrapped environment."""

  def __init__(self, env: dm_env.Environment):
    self._env = env

  def reset(self) -> dm_env.TimeStep:
    return self._env.reset()

  def step(self, action) -> dm_env.TimeStep:
    return self._env.step(action)

  def action_spec(self):
    return self._env.action_spec()

  def observation_spec(self):
    return self._env.observation_spec()

  def reward_spec(self):
    return self._env.reward_spec()

  def discount_spec(self):
    return self._env.discount_spec()

  def close(self):
    return self._env.close()

  def __getattr__(self, name):
    return getattr(self._env, name)
