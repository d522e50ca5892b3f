# The navigation methods at an equal number of training frames, beside `nav-results`'
# equal wall clock: there (2026-12-24) GVE, ForeSI and SAVN saw about two thirds, two
# fifths and an eighth of A3C's 2.0-2.4 M frames in the same 15 minutes, so the thesis'
# orderings are tested there against a budget the slower methods lose on speed. Here
# every learned run trains 600,000 frames; everything else (setup 1, all room types,
# uniform starts, one learner process per trial, best.pt by val SR, the same 250 test
# episodes per room type, figure 4.3's value error for A3C and GVE) is nav-results'.
# full: 3 seeds. On the 2-core machine (2026-12-24, two trials at a time) a seed took
# about 6 (A3C), 6 (GVE), 15 (ForeSI) and 50 (SAVN) minutes, so the sweep runs for hours;
# it resumes.
# Needs the prepared house world (oih nav prepare).
description: Navigation at equal frames - random / A3C / GVE / SAVN / ForeSI, 600k frames each, setup 1
world: nav
thesis: table-4-1
grid:
  - {method: [random], seed: [0, 1, 2], setup: [1], budget: [1000episodes]}
  - {method: [a3c, gve, savn, foresi], seed: [0], setup: [1], budget: [600000frames]}
  - {method: [a3c, gve, savn, foresi], seed: [1], setup: [1], budget: [600000frames]}
  - {method: [a3c, gve, savn, foresi], seed: [2], setup: [1], budget: [600000frames]}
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
      - {method: [a3c, gve, savn, foresi], seed: [0], budget: [2000frames]}
    value_error: 5
    value_error_options: {min-trajectories: 20}
    train: {workers: 1, val-every: 100, val-episodes: 5, envs: 8}
    eval: {episodes: 10}
  full: {}
