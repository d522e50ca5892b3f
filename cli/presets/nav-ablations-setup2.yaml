# Table 5.3 in the thesis' own setting for it: the thesis ran ForeSI's ablations in its
# second setup (success within 1.5 m), where success comes more often. There the training
# success rate ρ is higher, so eq. 5.7's noise σ² = max(0.9 − ρ, 0) on the imagined
# sub-goal is lower than in setup 1, where nav-savn found it hides the sub-goal at 300,000
# frames. A3C, ForeSI and its three ablations (foresi-att: f_w imagines the attended
# average; foresi-rnd: a random sub-goal; foresi-int: a new sub-goal every 5 steps), the
# thesis' noise schedule, on A3C's backbone (the thesis': A3C+ORG, not built here).
# Everything else is nav-savn's protocol and budget (all room types, uniform starts, one
# learner process per trial, best.pt by val SR, the same 250 test episodes per room type).
# full: 5 seeds, seed by seed, so that a stopped sweep has whole seeds; it resumes.
description: Table 5.3 in setup 2 - A3C / ForeSI / Ours-ATT / Ours-RND / Ours-INT, 300k frames each, 5 seeds
world: nav
thesis: table-5-3
grid:
  - {method: [a3c, foresi, foresi-att, foresi-rnd, foresi-int], seed: [0], setup: [2], budget: [300000frames]}
  - {method: [a3c, foresi, foresi-att, foresi-rnd, foresi-int], seed: [1], setup: [2], budget: [300000frames]}
  - {method: [a3c, foresi, foresi-att, foresi-rnd, foresi-int], seed: [2], setup: [2], budget: [300000frames]}
  - {method: [a3c, foresi, foresi-att, foresi-rnd, foresi-int], seed: [3], setup: [2], budget: [300000frames]}
  - {method: [a3c, foresi, foresi-att, foresi-rnd, foresi-int], seed: [4], setup: [2], budget: [300000frames]}
split: [test]
train: {workers: 1, val-every: 2500, val-episodes: 50}
eval: {}
scales:
  mini:
    grid:
      - {method: [a3c, foresi, foresi-att, foresi-rnd, foresi-int], seed: [0], setup: [2],
         budget: [2000frames]}
    train: {workers: 1, val-every: 100, val-episodes: 5, envs: 8}
    eval: {episodes: 10}
  full: {}
