# The driving results (docs/results/drive.md): IPPO, CoPO, NePO ("Ours") and ippo-shaped
# (the reward-shaping ablation, beta = 10) on the T-intersection, emotion off, so tables
# 6.1 and 6.2 come from one set of runs; `drive-results-noise` then evaluates the IPPO and
# NePO policies of the same ROOT under observation and action noise (table 6.3).
# full: 5 seeds, 3M agent-steps per run (3x the CoPO reference's 1M environment steps in
# agent-steps terms would be more; this is what the machine allows), horizon 1000, every
# policy evaluated on the same 10 episodes (env seeds 10000-10009).
# Respawns at each entry lane's first slot (MetaDrive's rule; runs before it respawned at any
# free slot: a fifth to a half of their crashes were rear-ends, most of them into a car put
# at rest in front of a moving one).
# PPO batches of 16,384 agent-steps (the CoPO reference's 2,000 environment steps are about
# 50,000 here): IPPO at 1M agent-steps, training success 0.78 against 0.73 with 2,048
# (seed 0, mean over 0.4M-1M; docs/results/drive-batch-records).
# One grid block per seed, so a stopped sweep has whole seeds done (all four methods).
description: Driving results - T-intersection, IPPO / CoPO / NePO / ippo-shaped, emotion off
world: drive
thesis: table-6-1
grid:
  - {scenario: [t-intersection], method: [ippo, copo, nepo, ippo-shaped], seed: [0]}
  - {scenario: [t-intersection], method: [ippo, copo, nepo, ippo-shaped], seed: [1]}
  - {scenario: [t-intersection], method: [ippo, copo, nepo, ippo-shaped], seed: [2]}
  - {scenario: [t-intersection], method: [ippo, copo, nepo, ippo-shaped], seed: [3]}
  - {scenario: [t-intersection], method: [ippo, copo, nepo, ippo-shaped], seed: [4]}
budget: 3000000
emotion: ["off"]
train: {workers: 1, overlap: true, respawn-slots: entry, batch: 16384}
eval: {episodes: 10, workers: 1}
scales:
  mini:
    grid: {seed: [0]}
    budget: 20000
    train: {horizon: 100, end-factor: 11, batch: 1024}
    eval: {episodes: 2}
  full: {}
