# Thesis table 5.1: ForeSI on A3C and on SAVN (A3C+MAML), setup 1; and A3C / A3C+ForeSI
# in setup 2 (success within 1.5 m). The thesis' setup-2 rows use the ORG backbone, which
# oih does not have, so they are not matched to ours. The thesis does not state chapter
# 5's episode budget; full uses chapter 4's seven million episodes and 3 seeds.
# Needs the prepared house world first (oih nav prepare: the perception encoder, the
# offline view cache of every scene and the prior; docs/nav.md).
# eval/value-error episodes are per room type.
description: Table 5.1 - ForeSI on A3C and SAVN (setup 1), and in setup 2
world: nav
thesis: table-5-1
grid:
  - method: [a3c, savn, foresi, savn-foresi]
    seed: [0, 1, 2]
    setup: [1]
  - method: [a3c, foresi]
    seed: [0, 1, 2]
    setup: [2]
budget: 7000000episodes
split: [test]
train: {workers: 2}
eval: {}
scales:
  mini:
    grid: {seed: [0, 1]}
    budget: 200episodes
    train: {workers: 1}
    eval: {episodes: 10}
  full: {}
