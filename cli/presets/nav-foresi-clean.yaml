# ForeSI without eq. 5.7's noise: does the policy use the imagined sub-goal when it sees it
# clean? At 300,000 frames the training success rate ρ is 0.14-0.23 at the end, so the
# thesis' schedule σ² = max(0.9 − ρ, 0) keeps a noise of variance 0.67-0.76 on a sub-goal
# in (−1, 1), and nav-savn's ForeSI policies barely read it (a random sub-goal in its place
# at test time moved their test SR by −1.5 ± 3.2 points over 5 seeds, the noise taken off
# by +1.2 ± 0.4: docs/results/foresi_reliance.py). This is not a thesis row: it is the
# thesis' ForeSI with `--sigma2-max 0`, the reports' variant "foresi (hp.sigma2_max 0)".
# Everything else is nav-savn's protocol and budget, on the same caches, so its runs
# compare with nav-savn's A3C and ForeSI (seeds 0-4).
# full: 5 seeds; 903 s on the 2-core machine (2026-12-25). It resumes.
description: ForeSI with no noise on its sub-goal (sigma2 max 0), 300k frames, setup 1, 5 seeds
world: nav
thesis: table-5-1
grid:
  - {method: [foresi], seed: [0, 1, 2, 3, 4], setup: [1], budget: [300000frames]}
split: [test]
train: {workers: 1, val-every: 2500, val-episodes: 50, sigma2-max: 0}
eval: {}
scales:
  mini:
    grid:
      - {method: [foresi], seed: [0], budget: [2000frames]}
    train: {workers: 1, val-every: 100, val-episodes: 5, envs: 8, sigma2-max: 0}
    eval: {episodes: 10}
  full: {}
