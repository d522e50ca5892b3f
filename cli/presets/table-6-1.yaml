# Thesis table 6.1: IPPO, CoPO and NePO ("Ours") on the T-intersection, emotion off.
# full: the thesis' setting (5 seeds, horizon 1000). The thesis trains "1 M episodes"; the
# drive trainer counts agent-steps, so full uses 1M agent-steps (MetaDrive/CoPO's 1M
# environment steps); raise `budget` for longer training.
# mini: horizon 100, episodes cut at 11 x 100 = 1100 decisions, so an agent spawned at the
# horizon still has the per-agent life cap of 1000 decisions (100 s) to finish.
description: Table 6.1 - T-intersection, IPPO / CoPO / NePO, emotion off
world: drive
thesis: table-6-1
grid:
  scenario: [t-intersection]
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
    eval: {episodes: 3}
  full: {}
