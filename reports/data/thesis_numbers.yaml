# The thesis' own numbers ("Towards Optimistic, Imaginative, and Harmonious Reinforcement
# Learning"), transcribed verbatim: cells are the thesis' text ("mean ± std" where it
# gives one). `oih report table` shows them beside ours, headed "(thesis)", for rows
# whose `match` keys equal a row of ours (the thesis' navigation numbers are test-split
# ones under SAVN's start protocol, so only our test-split rows with uniform starts
# match). Rows with `match: null` have no counterpart in oih and are listed under the table.
# `columns` maps the thesis' column names to our metric keys; `unit: percent` marks
# tables whose numbers are percentages where ours are fractions.
# `protocol` (nav) gives the thesis' values of the settings a method's variants can differ
# in (`reports.nav_settings`' own settings, as the variant's label says them): a variant
# row ("foresi (hp.sigma2_max 0.9)") matches its method's thesis row when every setting
# its label names has the thesis' value, and no other variant does. These are the
# trainer's defaults (ForeSI's noise ceiling, buffer and f_w schedule; SAVN's inner steps).

table-4-1:
  source: "thesis table 4.1 (chapter 4, test set, AI2-THOR, setup 1)"
  world: nav
  protocol: &nav_protocol {hp.sigma2_max: "0.9", hp.buffer_size: "32",
                           hp.generator_epochs: "5", hp.generator_lr: "0.001",
                           hp.savn_interval: "6", hp.savn_steps: "4", hp.savn_lr: "0.0001"}
  columns: {SPL: SPL, Success: SR, "SPL >5": "SPL>5", "Success >5": "SR>5"}
  rows:
    - {label: Random, match: {method: random, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "3.64", Success: "8.01", "SPL >5": "0.1", "Success >5": "0.28"}}
    - {label: A3C, match: {method: a3c, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "14.68 ± 1.8", Success: "33.04 ± 3.5", "SPL >5": "11.69 ± 1.9", "Success >5": "21.44 ± 3.0"}}
    - {label: "A3C+Graph [119]", match: {method: a3c-graph, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "15.47 ± 1.1", Success: "35.13 ± 1.3", "SPL >5": "11.37 ± 1.6", "Success >5": "22.25 ± 2.7"}}
    - {label: "A3C+MAML(SAVN) [115]", match: {method: savn, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "16.15 ± 0.5", Success: "40.86 ± 1.2", "SPL >5": "13.91 ± 0.5", "Success >5": "28.70 ± 1.5"}}
    - {label: "A3C+Graph+GVE-ours", match: {method: gve, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "16.02", Success: "38.22", "SPL >5": "13.23", "Success >5": "27.47"}}
    - {label: "A3C+Graph+MAML-SS-ours (w/o. GVE)", match: null,
       values: {SPL: "15.13", Success: "38.8", "SPL >5": "13.68", "Success >5": "29.64"}}
    - {label: "A3C+Graph+MAML-Action-ours (w/o. GVE)", match: null,
       values: {SPL: "13.88", Success: "43.3", "SPL >5": "12.93", "Success >5": "33.53"}}
    - {label: "A3C+Graph+MAML+GVE-ours", match: {method: savn-gve, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "17.27 ± 0.3", Success: "43.8 ± 1.1", "SPL >5": "15.39 ± 0.2", "Success >5": "33.68 ± 0.9"}}

table-5-1:
  source: "thesis table 5.1 (chapter 5, test set, AI2-THOR)"
  world: nav
  protocol: *nav_protocol
  columns: {SPL: SPL, SR: SR, "SPL>5": "SPL>5", "SR>5": "SR>5"}
  rows:
    - {label: "A3C [115] (first setup)", match: {method: a3c, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "14.68", SR: "33.04", "SPL>5": "11.69", "SR>5": "21.44"}}
    - {label: "A3C+MAML [115] (first setup)", match: {method: savn, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "16.15 ± 0.5", SR: "40.86 ± 1.2", "SPL>5": "13.91 ± 0.5", "SR>5": "28.70 ± 1.5"}}
    - {label: "A3C+ForeSI (first setup)", match: {method: foresi, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "15.23 ± 0.4", SR: "36.80 ± 1.1", "SPL>5": "13.14 ± 0.3", "SR>5": "27.55 ± 1.4"}}
    - {label: "A3C+MAML+ForeSI (first setup)", match: {method: savn-foresi, split: test, setup: "1", starts: uniform, rooms: all},
       values: {SPL: "16.75 ± 0.5", SR: "45.5 ± 1.0", "SPL>5": "15.8 ± 0.6", "SR>5": "34.7 ± 1.1"}}
    - {label: "A3C+ORG [23] (second setup)", match: null,
       values: {SPL: "37.5", SR: "65.3", "SPL>5": "36.1", "SR>5": "54.8"}}
    - {label: "A3C+ORG+ForeSI (second setup)", match: null,
       values: {SPL: "39.41 ± 0.3", SR: "68.0 ± 0.6", "SPL>5": "36.85 ± 0.4", "SR>5": "56.11 ± 0.8"}}

table-5-3:
  # All on A3C+ORG in the second setup: no run of ours is that backbone (A3C+ORG's object
  # detector graph is not built here), so every row stands alone
  source: "thesis table 5.3 (chapter 5, ablations on A3C+ORG, second setup, test set, AI2-THOR)"
  world: nav
  protocol: *nav_protocol
  columns: {SPL: SPL, SR: SR}
  rows:
    - {label: "A3C+ORG [23]", match: null, values: {SPL: "37.5", SR: "65.3"}}
    - {label: "Ours-RND", match: null, values: {SPL: "37.57", SR: "64.8"}}
    - {label: "Ours-INT", match: null, values: {SPL: "37.78", SR: "63.8"}}
    - {label: "Ours-ATT", match: null, values: {SPL: "37.76", SR: "65.4"}}
    - {label: "Ours-ForeSI", match: null, values: {SPL: "38.66", SR: "67.6"}}

table-6-1:
  source: "thesis table 6.1 (chapter 6, T-intersection, MetaDrive, 5 seeds)"
  world: drive
  columns: {"Episode Return": episode_return, CV: cv, "Success Rate": success_rate,
            Safety: safety, "Average Velocity": avg_velocity_kmh}
  rows:
    - {label: IPPO, match: {scenario: t-intersection, method: ippo, emotion: "off"},
       values: {"Episode Return": "14264.63 ± 1614.11", CV: "0.52 ± 0.05", "Success Rate": "0.41 ± 0.02", Safety: "0.26 ± 0.13", "Average Velocity": "31.67 ± 1.30"}}
    - {label: CoPO, match: {scenario: t-intersection, method: copo, emotion: "off"},
       values: {"Episode Return": "13732.91 ± 1132.24", CV: "0.49 ± 0.04", "Success Rate": "0.53 ± 0.01", Safety: "0.24 ± 0.19", "Average Velocity": "24.04 ± 2.11"}}
    - {label: Ours, match: {scenario: t-intersection, method: nepo, emotion: "off"},
       values: {"Episode Return": "16234.93 ± 810.98", CV: "0.45 ± 0.03", "Success Rate": "0.59 ± 0.05", Safety: "0.10 ± 0.05", "Average Velocity": "25.40 ± 3.59"}}

table-6-2:
  source: "thesis table 6.2 (chapter 6, T-intersection); ippo-shaped (beta = 10) stands in for 'Ours, Reward Shaping'"
  world: drive
  columns: {"Episode Return": episode_return, CV: cv, "Success Rate": success_rate,
            Safety: safety, "Average Velocity": avg_velocity_kmh}
  rows:
    - {label: "Ours, Reward Shaping", match: {scenario: t-intersection, method: ippo-shaped, emotion: "off"},
       values: {"Episode Return": "20920.94 ± 1049.99", CV: "0.54 ± 0.05", "Success Rate": "0.38 ± 0.03", Safety: "0.18 ± 0.09", "Average Velocity": "22.08 ± 3.01"}}
    - {label: "Ours, SA Variable", match: {scenario: t-intersection, method: nepo, emotion: "off"},
       values: {"Episode Return": "16234.93 ± 810.98", CV: "0.45 ± 0.03", "Success Rate": "0.59 ± 0.05", Safety: "0.10 ± 0.05", "Average Velocity": "25.40 ± 3.59"}}

table-6-3:
  source: "thesis table 6.3 (chapter 6, T-intersection, irrational drivers)"
  world: drive
  unit: percent
  columns: {Safety: safety, "Success Rate": success_rate}
  rows:
    - {label: "IPPO (Obs)", match: {scenario: t-intersection, method: ippo, emotion: obs},
       values: {Safety: "38.01 ± 0.11", "Success Rate": "29.28 ± 0.03"}}
    - {label: "Ours (Obs)", match: {scenario: t-intersection, method: nepo, emotion: obs},
       values: {Safety: "14.25 ± 0.06", "Success Rate": "52.08 ± 0.09"}}
    - {label: "IPPO (Act)", match: {scenario: t-intersection, method: ippo, emotion: act},
       values: {Safety: "27.56 ± 0.12", "Success Rate": "23.27 ± 0.04"}}
    - {label: "Ours (Act)", match: {scenario: t-intersection, method: nepo, emotion: act},
       values: {Safety: "18.32 ± 0.03", "Success Rate": "49.34 ± 0.07"}}

fig-6-2:
  source: "thesis figure 6.2 (training curves; the text gives no numbers)"
  world: drive
  columns: {}
  rows: []
