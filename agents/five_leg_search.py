r"""The search behind `cpg.FIVE_LEG_GAITS`, for each leg lost, and behind
`cpg.FOUR_LEG_GAITS`, for each pair of legs lost.

    python -m agents.five_leg_search --legs=right_middle
    python -m agents.five_leg_search --responses
    python -m agents.five_leg_search --four_legs

Prints, per leg, the finalists of both families (three and five phases),
best first, with their distances (the pure CPG, 8 validation terrains x
20 s; `agents/measuring/five_leg_gaits.py`), the shipped one marked.
--responses prints instead the shipped gaits' distances with a leg lost,
passive or locked at each stride scale, with and without the lift for a
locked leg and the heading held (6 validation terrains x 30 s).
--four_legs prints, per pair lost, the six crawls with their distances
(heading held, 8 validation terrains x 20 s;
`agents/measuring/four_leg_gaits.py`), then each winner at every stride
scale against the five-leg gaits without either leg (30 s).
"""

from absl import app
from absl import flags

from agents.measuring import five_leg_gaits
from agents.measuring import four_leg_gaits
from hexapod_suite import cpg
from hexapod_suite import kinematics

_LEGS = flags.DEFINE_list(
    'legs', list(kinematics.LEG_NAMES), 'The legs lost, one search each.'
)
_NUM_TERRAINS = flags.DEFINE_integer(
    'num_terrains', 8, 'Validation terrains.', lower_bound=1
)
_RESPONSES = flags.DEFINE_bool(
    'responses', False, "The reflex's stride and lift, not the search."
)
_FOUR_LEGS = flags.DEFINE_bool(
    'four_legs', False, 'The search for two legs lost, not for one.'
)


def _quarters(onsets) -> str:
  return ', '.join(f'{4 * o:.0f}/4' for o in onsets)


def _four_legs(num_terrains: int) -> None:
  winners = []
  for lost in four_leg_gaits.pairs():
    rows = four_leg_gaits.search(lost, num_terrains)
    stable = sum(row['static'] for row in rows)
    print(f"{' + '.join(rows[0]['legs'])}: {stable} of 6 pass the static test")
    for row in rows:
      unstable = '' if row['static'] else ' unstable'
      print(
          f"  ({_quarters(row['onsets'])}){unstable}: score "
          f"{row['score']:.3f} m; lost {row['paper']:.3f} / "
          f"{row['hard']:.3f} m (paper / hard)",
          flush=True,
      )
    best = rows[0]
    winners.append(
        (lost, cpg.Gait('winner', four_leg_gaits.DUTY, best['onsets']))
    )
  for row in four_leg_gaits.strides(winners, num_terrains):
    scales = ', '.join(
        f'x{scale:g} {row[scale]:.3f}' for scale in four_leg_gaits.STRIDE_SCALES
    )
    fives = ', '.join(
        f"without {name} {row[f'without_{name}']:.3f}" for name in row['legs']
    )
    print(
        f"{' + '.join(row['legs'])}: five-leg gaits {fives} m; crawl "
        f'{scales} m',
        flush=True,
    )


def main(argv):
  del argv  # Unused.
  if _FOUR_LEGS.value:
    _four_legs(_NUM_TERRAINS.value)
    return
  if _RESPONSES.value:
    for row in five_leg_gaits.responses(_NUM_TERRAINS.value):
      print(
          f"{row['kind']}: stride x{row['stride_scale']:g}, lift "
          f"{100 * row['lift']:g} cm, heading "
          f"{'held' if row['heading_held'] else 'free'}: mean "
          f"{row['mean']:.3f} m, lowest leg {row['lowest']:.3f} m, failed "
          f"{row['failed']} of {row['episodes']} (intact tripod "
          f"{row['intact_tripod']:.3f} m)",
          flush=True,
      )
    return
  for leg in _LEGS.value:
    rows = five_leg_gaits.search(leg, _NUM_TERRAINS.value)
    print(f'{leg}: {len(rows)} candidates pass the static test')
    for row in rows[:8]:
      shipped_gait = cpg.FIVE_LEG_GAITS[leg]
      shipped = (
          ' (shipped)'
          if tuple(row['onsets'])
          == tuple(round(o, 6) for o in shipped_gait.swing_onsets)
          and row['duty_factor'] == shipped_gait.duty_factor
          else ''
      )
      phases = 3 if row['duty_factor'] == five_leg_gaits.THREE_PHASE_DUTY else 5
      onsets = ', '.join(f'{phases * o:.0f}/{phases}' for o in row['onsets'])
      print(
          f"  duty {row['duty_factor']:.3g} ({onsets}): score "
          f"{row['score']:.3f} m; lost "
          f"{row['lost_paper']:.3f} / {row['lost_hard']:.3f}, passive "
          f"{row['passive_paper']:.3f} / {row['passive_hard']:.3f} m "
          f'(paper / hard){shipped}'
      )
    print(flush=True)


if __name__ == '__main__':
  app.run(main)
