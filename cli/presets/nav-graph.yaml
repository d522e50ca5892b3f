# The scene-prior graph at an equal number of training frames: table 4.1's A3C side,
# A3C < A3C+Graph < GVE (SR 33.0, 35.1 and 38.2 % in the thesis). nav-results and
# nav-frames ran A3C and GVE but not A3C+Graph (the prior through a GCN into the LSTM's
# input), so the two claims that name it were not tested. Here A3C, A3C+Graph and GVE
# train 600,000 frames each on the same caches, with nav-frames' protocol otherwise (setup
# 1, all room types, uniform starts, one learner process per trial, best.pt by val SR, the
# same 250 test episodes per room type, figure 4.3's value error for A3C and GVE).
# full: 3 seeds, about 6 minutes per learned trial on the 2-core machine (two at a time).
# Needs the prepared house world (oih nav prepare) and its prior.
description: The prior graph at equal frames - random / A3C / A3C+Graph / GVE, 600k frames each, setup 1
world: nav
thesis: table-4-1
grid:
  - {method: [random], seed: [0, 1, 2], setup: [1], budget: [1000episodes]}
  - {method: [a3c, a3c-graph, gve], seed: [0], setup: [1], budget: [600000frames]}
  - {method: [a3c, a3c-graph, gve], seed: [1], setup: [1], budget: [600000frames]}
  - {method: [a3c, a3c-graph, gve], seed: [2], setup: [1], budget: [600000frames]}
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
      - {method: [a3c, a3c-graph, gve], seed: [0], budget: [2000frames]}
    value_error: 5
    value_error_options: {min-trajectories: 20}
    train: {workers: 1, val-every: 100, val-episodes: 5, envs: 8}
    eval: {episodes: 10}
  full: {}
