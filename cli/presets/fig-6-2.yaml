# Thesis figure 6.2: training curves of IPPO, CoPO and NePO in the three scenarios, mean
# and std over 5 seeds (`oih report curves ROOT`). Budgets as table-6-1; each run is also
# evaluated with emotion off, which gives the trajectory maps of figure 2.2.
# mini: horizon 100, episodes cut at 11 x 100 = 1100 decisions, so an agent spawned at the
# horizon still has the per-agent life cap of 1000 decisions (100 s) to finish.
description: Figure 6.2 - training curves, bottleneck / T-intersection / roundabout
world: drive
thesis: fig-6-2
grid:
  scenario: [bottleneck, t-intersection, roundabout]
  method: [ippo, copo, nepo]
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
    eval: {episodes: 2}
  full: {}
