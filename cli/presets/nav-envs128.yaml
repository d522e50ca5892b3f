# The batched trainer at 128 envs per learner process against nav-results (32 envs):
# nav-results' protocol (setup 1, all four room types, one learner process per trial so
# that two trials share the two cores, best.pt by val SR, 250 fixed test episodes per room
# type) with --envs 128. Measured on 2026-12-24 (docs/nav.md, "More envs per process"):
# 1.3x the frames in 15 minutes, the same test SR, fewer updates and less learned per
# frame. Records: docs/results/nav-records-envs128.
# full: A3C, 3 seeds, and GVE seed 2, 15 minutes each (GVE's run predates GVE's readout
# of W1·Q without Q; its figure is not on the page).
description: A3C (and GVE) at 128 envs per process, nav-results' protocol, 15 minutes each
world: nav
thesis: table-4-1
grid:
  - {method: [a3c], seed: [0, 1], setup: [1], budget: [15minutes]}
  - {method: [a3c, gve], seed: [2], setup: [1], budget: [15minutes]}
split: [test]
value_error: 250
value_error_options: {min-trajectories: 1000}
value_error_methods: [a3c, gve]
train: {workers: 1, val-every: 2500, val-episodes: 50, envs: 128}
eval: {}
scales:
  mini:
    grid:
      - {method: [a3c], seed: [0], budget: [0.5minutes]}
    value_error: 5
    value_error_options: {min-trajectories: 20}
    train: {workers: 1, val-every: 100, val-episodes: 5, envs: 16}
    eval: {episodes: 10}
  full: {}
