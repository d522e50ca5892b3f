# An early small-budget driving sweep as an `oih sweep` preset, kept for quick looks (the
# results page is made by the drive-results and drive-results-noise presets, at 3M
# agent-steps and batches of 16,384): horizon 100, episodes cut at 1100 decisions (an agent
# spawned at the horizon keeps its 1000-decision life cap), 200k agent-steps,
# 1 rollout process with --overlap; each run evaluated on 20 episodes with emotion off,
# obs and act. 3 seeds on the T-intersection, 1 on the bottleneck and the roundabout.
#   oih sweep docs/results/drive-small.yaml --out runs/drive-small
#   oih report html runs/drive-small --out runs/drive-small-html
description: small-budget IPPO / CoPO / NePO / IPPO-shaped sweep of docs/results/drive.md
world: drive
grid:
  - scenario: [t-intersection]
    method: [ippo, copo, nepo, ippo-shaped]
    seed: [0, 1, 2]
  - scenario: [bottleneck, roundabout]
    method: [ippo, copo, nepo]
    seed: [0]
budget: 200000
emotion: ["off", obs, act]
train: {horizon: 100, end-factor: 11, workers: 1, overlap: true}
eval: {episodes: 20, workers: 2}
