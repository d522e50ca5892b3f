# SAVN's family at an equal number of training frames: table 4.1's claim SAVN+GVE > SAVN
# and table 5.1's ForeSI lifts SAVN (A3C+MAML), which nav-results and nav-frames could not
# test (they ran SAVN but neither SAVN+GVE nor SAVN+ForeSI). SAVN's second-order inner
# steps make it the slowest learner here (about 250-300 frames/s per trial, two trials
# at a time), so the budget is 300,000 frames, half of nav-frames': where nav-frames'
# SAVN curves were still ahead of A3C's per frame. A3C and random run beside them on the
# same caches for savn > a3c > random, and ForeSI for table 5.1's other claim (ForeSI lifts
# A3C), added after the first pass (a rerun trains only its trials), and then ForeSI's
# ablations of table 5.3 (foresi-att: f_w imagines the attended average of the states;
# foresi-rnd: a random sub-goal in f_w's place; foresi-int, added last: a new sub-goal
# every 5 steps), so that ForeSI is tested against them on the same caches. Everything else is nav-frames' protocol (setup 1,
# all room types, uniform starts, one learner process per trial, best.pt by val SR, the
# same 250 test episodes per room type), and figure 4.3's value error for SAVN and SAVN+GVE
# (the chapter's baseline and its method; 1,000 test trajectories).
# full: 3 seeds (5 for A3C, ForeSI and its ablations); about 2 hours 30 minutes in all on the
# 2-core machine (2026-12-25, in five passes: 5,364 + 165 + 629 + 1,795 + 1,096 s). It
# resumes.
# Needs the prepared house world (oih nav prepare) and its prior (savn-gve).
description: SAVN's family at equal frames - random / A3C / ForeSI / SAVN / SAVN+GVE / SAVN+ForeSI, and ForeSI's ablations (ATT, RND, INT), 300k frames each, setup 1
world: nav
thesis: table-4-1
grid:
  - {method: [random], seed: [0, 1, 2], setup: [1], budget: [1000episodes]}
  - {method: [a3c, foresi, savn, savn-gve, savn-foresi, foresi-att, foresi-rnd], seed: [0], setup: [1],
     budget: [300000frames]}
  - {method: [a3c, foresi, savn, savn-gve, savn-foresi, foresi-att, foresi-rnd], seed: [1], setup: [1],
     budget: [300000frames]}
  - {method: [a3c, foresi, savn, savn-gve, savn-foresi, foresi-att, foresi-rnd], seed: [2], setup: [1],
     budget: [300000frames]}
  # two more seeds for A3C, ForeSI and its ablations: their spread over 3 seeds (A3C's
  # test SR 14.9-24.0) hides differences of a few points
  - {method: [a3c, foresi, foresi-att, foresi-rnd], seed: [3, 4], setup: [1], budget: [300000frames]}
  # Ours-INT (table 5.3), five seeds at once
  - {method: [foresi-int], seed: [0, 1, 2, 3, 4], setup: [1], budget: [300000frames]}
split: [test]
value_error: 250
value_error_options: {min-trajectories: 1000}
value_error_methods: [savn, savn-gve]
train: {workers: 1, val-every: 2500, val-episodes: 50}
eval: {}
scales:
  mini:
    grid:
      - {method: [random], seed: [0], budget: [50episodes]}
      - {method: [a3c, foresi, savn, savn-gve, savn-foresi, foresi-att, foresi-rnd,
                  foresi-int], seed: [0], budget: [2000frames]}
    value_error: 5
    value_error_options: {min-trajectories: 20}
    train: {workers: 1, val-every: 100, val-episodes: 5, envs: 8}
    eval: {episodes: 10}
  full: {}
