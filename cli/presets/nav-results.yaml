# The navigation results (docs/results/nav.md): random, A3C, GVE, SAVN and ForeSI at an
# equal wall-clock budget, setup 1 (success within 1.0 m), all four room types, SAVN's
# uniform starts, the batched trainer (synchronous A2C with A3C's loss, 32 envs, one
# learner process per trial so that two trials share the two cores). best.pt is chosen
# by val SR on 50 val episodes per room type every 2,500 training episodes; every run is
# evaluated on the same 250 fixed test episodes per room type, and A3C and GVE also on
# the value error of figure 4.3 (1,000 test trajectories).
# full: 15 minutes per learned run, 3 seeds. One grid block per seed, so a stopped sweep
# has whole seeds done. Random learns nothing: 1,000 episodes stand for its training.
# Needs the prepared house world (oih nav prepare).
description: Navigation results - random / A3C / GVE / SAVN / ForeSI, 15 minutes each, setup 1
world: nav
thesis: table-4-1
grid:
  - {method: [random], seed: [0, 1, 2], setup: [1], budget: [1000episodes]}
  - {method: [a3c, gve, savn, foresi], seed: [0], setup: [1], budget: [15minutes]}
  - {method: [a3c, gve, savn, foresi], seed: [1], setup: [1], budget: [15minutes]}
  - {method: [a3c, gve, savn, foresi], seed: [2], setup: [1], budget: [15minutes]}
split: [test]
value_error: 250
value_error_options: {min-trajectories: 1000}
value_error_methods: [a3c, gve]
train: {workers: 1, val-every: 2500, val-episodes: 50}
eval: {}
scales:
  mini:
    grid:
      - {method: [random], seed: [0], budget: [50episodes]}
      - {method: [a3c, gve, savn, foresi], seed: [0], budget: [0.5minutes]}
    value_error: 5
    value_error_options: {min-trajectories: 20}
    train: {workers: 1, val-every: 100, val-episodes: 5, envs: 8}
    eval: {episodes: 10}
  full: {}
