# The small-budget navigation sweep behind docs/results/nav.md, as an `oih sweep`
# preset: bathroom and kitchen (their 40 training scenes, 10 val, 10 test), setup 1,
# 4 minutes of training per run on one A3C worker process (random: 300 episodes, it learns
# nothing), best.pt by val SR on 20 val episodes per room every 1000 episodes, evaluated on
# the first 100 fixed test episodes per room type; value error of a3c and gve over the 250
# test episodes per room type, sampled twice (1000 trajectories).
#   oih sweep docs/results/nav-small.yaml --out runs/nav-small --max-parallel 2
#   oih report nav runs/nav-small/*/eval/test
description: small-budget navigation sweep of docs/results/nav.md (bathroom + kitchen)
world: nav
grid:
  - method: [random]
    seed: [0, 1, 2]
    rooms: ["bathroom,kitchen"]
    budget: [300episodes]
  - method: [a3c, gve, a3c-graph, foresi, savn, savn-gve, savn-foresi]
    seed: [0, 1, 2]
    rooms: ["bathroom,kitchen"]
    budget: [4minutes]
split: [test]
value_error: 250
value_error_methods: [a3c, gve]
train: {workers: 1, val-every: 1000, val-episodes: 20}
eval: {episodes: 100}
