"""The agents' measuring functions, on the real simulator."""

from agents import episodes
from agents import speed


def test_a_pure_cpg_episode_walks_and_is_measured():
  episode = episodes.measure_episode(episodes.pure_cpg('flat_walk', 'tripod'),
                                     seed=0, steps=300)
  assert episode['steps'] == 300
  assert episode['termination'] == 'step budget'
  assert not episode['failed']
  assert episode['forward_m'] > 0.2
  assert episode['mean_reward_terms']['forward'] > 0
  assert episode['control_steps_per_second'] > 0


def test_summary_of_episodes():
  policy = episodes.pure_cpg('flat_walk', 'tripod')
  measured = [episodes.measure_episode(policy, seed, 200) for seed in range(2)]
  (row,) = episodes.summarise(measured)
  assert row['controller'] == 'cpg'
  assert row['episodes'] == 2 and row['failures'] == 0
  assert row['speed_m_s'] > 0.05
  assert row['terminations'] == {'step budget': 2}


def test_speed_measures_both_environments():
  figures = speed.measure_task('flat_walk', steps=50, repeats=1)
  assert figures['substeps_per_control_step'] == 2
  for key in ('raw_physics_steps_per_second',
              'joints_env_control_steps_per_second',
              'cpg_env_control_steps_per_second'):
    assert figures[key] > 0
