"""Figures drawn from the simulator: the gait diagram."""

from agents.measuring import episodes
from agents.measuring import figures
from agents.measuring import metrics


def test_the_pure_tripods_diagram_shows_two_alternating_triples(tmp_path):
  policy = episodes.pure_cpg('flat_walk', 'tripod')
  trajectory = episodes.record_episode(policy, 50_000, 400)
  path = tmp_path / 'tripod.png'
  figures.gait_diagram(
      str(path), trajectory.contacts, 0.01, 'tripod', seconds=2.4
  )
  assert path.stat().st_size > 10_000
  contacts = trajectory.contacts[100:] > 0
  # The swinging legs are one triple or the other, never a mix.
  in_swing = ~contacts
  first, second = in_swing[:, [0, 2, 4]], in_swing[:, [1, 3, 5]]
  mixed = first.any(axis=1) & second.any(axis=1)
  assert mixed.mean() < 0.05
  # And the triples take turns: each stance of a right-front foot (in the
  # first triple) holds the left front (second) in the air for a while.
  for start, length in metrics.stance_runs(contacts[:, :1])[0][1:-1]:
    assert in_swing[start : start + length, 1].mean() > 0.6
  assert len(metrics.stance_runs(contacts[:, :1])[0]) >= 4
