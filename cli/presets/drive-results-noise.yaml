# Table 6.3 on the policies of `drive-results` (run it first into the same ROOT): IPPO and
# NePO ("Ours") evaluated with observation noise and with action noise of the irrational
# drivers, beside their noise-free evaluation, on the same 10 episodes. The training trials
# are those of drive-results (same names and budget), so they are found complete and only
# the new evaluations run.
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
emotion: ["off", obs, act]
train: {workers: 1, overlap: true}
eval: {episodes: 10, workers: 1}
scales:
  mini:
    grid: {seed: [0]}
    budget: 20000
    train: {horizon: 100, end-factor: 11, batch: 1024}
    eval: {episodes: 2}
  full: {}
