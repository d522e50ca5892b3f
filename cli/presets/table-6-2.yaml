# Thesis table 6.2: the reward-shaping ablation on the T-intersection. Our stand-in for
# "Ours, Reward Shaping" is ippo-shaped (distance coefficient beta = 10, as the thesis
# found best); "Ours, SA Variable" is nepo. Budgets as table-6-1.
# mini: horizon 100, episodes cut at 11 x 100 = 1100 decisions, so an agent spawned at the
# horizon still has the per-agent life cap of 1000 decisions (100 s) to finish.
description: Table 6.2 - reward shaping (ippo-shaped, beta = 10) against NePO, T-intersection
world: drive
thesis: table-6-2
grid:
  scenario: [t-intersection]
  method: [ippo-shaped, nepo]
  seed: [0, 1, 2, 3, 4]
budget: 1000000
emotion: ["off"]
train: {workers: 1, overlap: true, respawn-slots: entry, batch: 16384}
eval: {episodes: 20, workers: 1}
scales:
  mini:
    grid: {seed: [0, 1]}
    budget: 20000
    train: {horizon: 100, end-factor: 11, batch: 1024}
    eval: {episodes: 3}
  full: {}
