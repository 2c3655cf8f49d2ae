"""The episode hash: equal on both engines, and moved by any change."""

from absl.testing import absltest

from agents.measuring import episode_hash

_STEPS = 40


class EpisodeHashTest(absltest.TestCase):

  def test_both_engines_give_the_same_hash(self):
    task, kwargs = episode_hash.CONFIGURATIONS[1]
    hashes = {
        episode_hash.episode_hash(task, kwargs, engine, steps=_STEPS)
        for engine in episode_hash.ENGINES
    }
    self.assertLen(hashes, 1)

  def test_another_terrain_or_length_changes_the_hash(self):
    task, kwargs = episode_hash.CONFIGURATIONS[0]
    hashes = {
        episode_hash.episode_hash(
            task, kwargs, 'composer', steps=steps, seed=seed
        )
        for steps, seed in ((_STEPS, 0), (_STEPS, 1), (_STEPS + 1, 0))
    }
    self.assertLen(hashes, 3)

  def test_the_physics_is_the_one_every_figure_was_measured_with(self):
    for (task, kwargs), recorded in zip(
        episode_hash.CONFIGURATIONS, episode_hash.RECORDED
    ):
      self.assertEqual(
          episode_hash.episode_hash(task, kwargs, 'composer'),
          recorded,
          f'{task} {kwargs}: another MuJoCo, or a change that moves the '
          'trajectories; every figure in docs/ needs measuring again.',
      )

  def test_an_unknown_engine_is_refused(self):
    with self.assertRaisesRegex(ValueError, 'batched'):
      episode_hash.episode_hash('rough_walk', {}, 'gpu', steps=1)


if __name__ == '__main__':
  absltest.main()
