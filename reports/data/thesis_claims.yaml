# The orderings the thesis claims in its tables, tested by `oih report table`
# (reports/claims.py) on the per-seed values of our evaluation runs: for each claim, is
# method `a`'s `metric` `less` or `greater` than method `b`'s? Welch's t-test, one-sided
# in the claimed direction, Holm-corrected across the claims of one table, alpha 0.05.
# `match`: the rows a table's claims are tested on (every other key but the method and,
# for `degradation`, the emotion must agree between the two sides: scenario, env settings
# and the training settings that differ between the table's runs). A method whose runs
# differ in its own settings is tested once per variant ("nepo (MI coef 0.2)").
# `degradation: obs` tests the change metric(obs) - metric(off) of each
# training run (its eval under noise minus its eval without), not the level.
# `context`: the columns both sides must share (default: scenario, env and training
# settings).

table-4-1:
  # Table 4.1's ordering, as its text ranks the rows: GVE+SAVN > SAVN > A3C+Graph > A3C >
  # Random, and GVE (A3C+Graph+GVE) above A3C+Graph and A3C. Each step of the chain is a
  # claim, and so are GVE and SAVN above A3C, so a sweep with some of the rows tests what it
  # has.
  source: "thesis table 4.1: GVE+SAVN > SAVN > A3C+Graph > A3C > Random; GVE > A3C+Graph"
  context: [split, setup, starts, rooms, training, evaluation]
  match: {split: test}
  claims:
    - {metric: SR, a: a3c, direction: greater, b: random}
    - {metric: SPL, a: a3c, direction: greater, b: random}
    - {metric: SR, a: a3c-graph, direction: greater, b: a3c}
    - {metric: SR, a: gve, direction: greater, b: a3c-graph}
    - {metric: SR, a: gve, direction: greater, b: a3c}
    - {metric: SPL, a: gve, direction: greater, b: a3c}
    - {metric: SR, a: savn, direction: greater, b: a3c-graph}
    - {metric: SR, a: savn, direction: greater, b: a3c}
    - {metric: SPL, a: savn, direction: greater, b: a3c}
    - {metric: SR, a: savn-gve, direction: greater, b: savn}

table-5-1:
  source: "thesis table 5.1: ForeSI lifts A3C and SAVN (A3C+MAML)"
  context: [split, setup, starts, rooms, training, evaluation]
  match: {split: test}
  claims:
    - {metric: SR, a: foresi, direction: greater, b: a3c}
    - {metric: SPL, a: foresi, direction: greater, b: a3c}
    - {metric: SR, a: savn-foresi, direction: greater, b: savn}
    - {metric: SPL, a: savn-foresi, direction: greater, b: savn}

table-5-3:
  # Table 5.3's ablations, as its text reads them: ForeSI's imagined sub-goal carries
  # information (above a random one, Ours-RND, which falls below the baseline) and a
  # single sub-goal beats the attended average of the states (Ours-ATT, itself a little
  # above the baseline). The thesis ran them on A3C+ORG in its second setup; here they are
  # tested on whatever setup and backbone the runs share (A3C's: foresi-rnd, foresi-att,
  # foresi-int). Sub-goals imagined at intervals (Ours-INT) "lead to a performance
  # degradation": below ForeSI in SR and SPL, and below the baseline in SR (63.8 against
  # 65.3; its SPL, 37.78, is above the baseline's 37.5, so that is not claimed).
  # The claims of ATT > baseline > RND are the text's, on gaps of 0.1 and 0.5 SR points in
  # the thesis (65.4 / 65.3 / 64.8): a replication that misses them says little.
  source: "thesis table 5.3: ForeSI > Ours-ATT > baseline > Ours-RND, and ForeSI and the baseline > Ours-INT (SR)"
  context: [split, setup, starts, rooms, training, evaluation]
  match: {split: test}
  claims:
    - {metric: SR, a: foresi, direction: greater, b: foresi-rnd}
    - {metric: SPL, a: foresi, direction: greater, b: foresi-rnd}
    - {metric: SR, a: foresi, direction: greater, b: foresi-att}
    - {metric: SPL, a: foresi, direction: greater, b: foresi-att}
    - {metric: SR, a: foresi-att, direction: greater, b: a3c}
    - {metric: SR, a: a3c, direction: greater, b: foresi-rnd}
    - {metric: SR, a: foresi, direction: greater, b: foresi-int}
    - {metric: SPL, a: foresi, direction: greater, b: foresi-int}
    - {metric: SR, a: a3c, direction: greater, b: foresi-int}

table-6-1:
  source: "thesis table 6.1: NePO's CV, success and safety better than IPPO's and CoPO's"
  match: {scenario: t-intersection, emotion: "off"}
  claims:
    - {metric: cv, a: nepo, direction: less, b: ippo}
    - {metric: success_rate, a: nepo, direction: greater, b: ippo}
    - {metric: safety, a: nepo, direction: less, b: ippo}
    - {metric: cv, a: nepo, direction: less, b: copo}
    - {metric: success_rate, a: nepo, direction: greater, b: copo}
    - {metric: safety, a: nepo, direction: less, b: copo}

table-6-2:
  # The thesis' text on table 6.2: careful reward tuning reduces the crash rate but the
  # CV rises. The unshaped baseline is IPPO (table 6.1's row); ippo-shaped stands in for
  # "Ours, Reward Shaping", and the table's own other row is NePO ("Ours, SA Variable").
  source: "thesis table 6.2: reward shaping reduces crashes but raises CV"
  match: {scenario: t-intersection, emotion: "off"}
  claims:
    - {metric: crash_rate, a: ippo-shaped, direction: less, b: ippo}
    - {metric: cv, a: ippo-shaped, direction: greater, b: ippo}
    - {metric: cv, a: ippo-shaped, direction: greater, b: nepo}

table-6-3:
  # "Degrades less": under noise NePO's safety rises less (change less) and its success
  # falls less (change greater) than IPPO's, each training run against its own eval
  # without noise.
  source: "thesis table 6.3: NePO degrades less than IPPO under obs and act noise"
  match: {scenario: t-intersection}
  claims:
    - {metric: safety, a: nepo, direction: less, b: ippo, degradation: obs}
    - {metric: success_rate, a: nepo, direction: greater, b: ippo, degradation: obs}
    - {metric: safety, a: nepo, direction: less, b: ippo, degradation: act}
    - {metric: success_rate, a: nepo, direction: greater, b: ippo, degradation: act}
