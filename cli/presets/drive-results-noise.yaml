# Table 6.3 on the policies of `drive-results`: IPPO and NePO ("Ours") evaluated with
# observation noise and with action noise of the irrational drivers, beside their
# noise-free evaluation, on the same 10 episodes. A sweep root holds one preset, so link
# the trial folders of the drive-results ROOT into a new root and run this preset there:
#   mkdir ROOT-noise && ln -s "$PWD"/ROOT/t-intersection-{ippo,nepo}-s* ROOT-noise/
#   oih sweep drive-results-noise --scale full --out ROOT-noise
# The training trials (same names, budget and commands) are found complete and only the
# new evaluations run, into each training run's eval/obs and eval/act. obs-sa-level and
# act-sa-level: the same noise with the sa-level emotion model (e an inverse function of SA's
# level, the thesis' wording in 6.3.4), which fires on the learned drivers, where the
# default stall model waits for a stall that they do not make.
description: Driving results under emotion noise (table 6.3) - IPPO against NePO
world: drive
thesis: table-6-3
grid:
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [0]}
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [1]}
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [2]}
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [3]}
  - {scenario: [t-intersection], method: [ippo, nepo], seed: [4]}
budget: 3000000
emotion: ["off", obs, act, obs-sa-level, act-sa-level]
train: {workers: 1, overlap: true, respawn-slots: entry, batch: 16384}
eval: {episodes: 10, workers: 1}
scales:
  mini:
    grid: {seed: [0]}
    budget: 20000
    train: {horizon: 100, end-factor: 11, batch: 1024}
    eval: {episodes: 2}
  full: {}
