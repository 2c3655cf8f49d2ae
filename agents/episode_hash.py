r"""Prints the episode hash of each of `episode_hash.CONFIGURATIONS`.

    python -m agents.episode_hash

A change meant to move no bit (a refactor, a speed-up) leaves every line as
it was; each configuration's two engines print the same hash.
"""

from absl import app

from agents.measuring import episode_hash


def main(argv):
  del argv  # Unused.
  for task, kwargs in episode_hash.CONFIGURATIONS:
    for engine in episode_hash.ENGINES:
      digest = episode_hash.episode_hash(task, kwargs, engine)
      print(f'{task} {kwargs} {engine}: {digest}')


if __name__ == '__main__':
  app.run(main)
