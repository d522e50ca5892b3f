# Thesis table 6.3: robustness to emotion-driven irrational drivers, T-intersection. Each
# trained policy is evaluated without noise (off), with observation noise (obs) and with
# action noise (act), so how much each degrades can be tested; the thesis compares IPPO
# and NePO ("Ours"). Budgets as table-6-1.
# mini: horizon 100, episodes cut at 11 x 100 = 1100 decisions, so an agent spawned at the
# horizon still has the per-agent life cap of 1000 decisions (100 s) to finish.
description: Table 6.3 - irrational drivers (obs / act noise), IPPO against NePO
world: drive
thesis: table-6-3
grid:
  scenario: [t-intersection]
  method: [ippo, nepo]
  seed: [0, 1, 2, 3, 4]
budget: 1000000
emotion: ["off", obs, act]
train: {workers: 1, overlap: true, respawn-slots: entry, batch: 16384}
eval: {episodes: 20, workers: 1}
scales:
  mini:
    grid: {seed: [0, 1]}
    budget: 20000
    train: {horizon: 100, end-factor: 11, batch: 1024}
    eval: {episodes: 3}
  full: {}
