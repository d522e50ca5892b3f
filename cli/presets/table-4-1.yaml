# Thesis table 4.1 (and figure 4.3): Random, A3C, A3C+Graph, SAVN (A3C+MAML), GVE and
# SAVN+GVE, setup 1 (success within 1.0 m), all four room types, test split. The thesis
# trains "until convergence with the maximum seven million episodes"; full uses that cap.
# It does not state its seed count for table 4.1; we use 3. `value_error` runs
# `oih nav value-error` on the learned methods' trials (figure 4.3 compares the baseline's
# value error with GVE's; random has no value function).
# Needs the prepared house world first (oih nav prepare: the perception encoder, the
# offline view cache of every scene and the prior; docs/nav.md).
# eval/value-error episodes are per room type.
description: Table 4.1 / figure 4.3 - GVE against the navigation baselines (setup 1)
world: nav
thesis: table-4-1
grid:
  method: [random, a3c, a3c-graph, savn, gve, savn-gve]
  seed: [0, 1, 2]
  setup: [1]
budget: 7000000episodes
split: [test]
value_error: 250  # per room type: 1000 test trajectories, as figure 4.3
value_error_options: {min-trajectories: 1000}
value_error_methods: [a3c, a3c-graph, savn, gve, savn-gve]
train: {workers: 2}
eval: {}
scales:
  mini:
    grid: {seed: [0, 1]}
    budget: 200episodes
    value_error: 5
    value_error_options: {min-trajectories: 20}
    train: {workers: 1}
    eval: {episodes: 10}
  full: {}
