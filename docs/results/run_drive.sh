#!/usr/bin/env bash
# Small-preset driving sweep behind docs/results/drive.md.
# Preset: horizon 100 decisions, episodes cut at 200 decisions (--end-factor 2), the
# scenarios' default populations (20 / 30 / 40 agents), 200k agent-steps per run,
# 1 rollout process with --overlap, batch 2048. Each run is evaluated on 20 episodes
# with emotion off, obs and act (irrational fraction 0.3, the env default).
set -euo pipefail
RUNS=${RUNS:-runs/drive}
STEPS=${STEPS:-200000}
COMMON="--horizon 100 --end-factor 2 --steps $STEPS --workers 1 --overlap"

run() {  # scenario method seed
  local dir="$RUNS/$1/$2/s$3"
  if [ ! -f "$dir/eval/act/run.json" ] || ! grep -q '"complete"' "$dir/eval/act/run.json"; then
    oih drive train --scenario "$1" --method "$2" --seed "$3" $COMMON --out "$dir" --force \
      | tail -n 1
    for emo in off obs act; do
      oih drive eval "$dir" --episodes 20 --emotion "$emo" --workers 2 --force | tail -n 2
    done
  fi
}

for seed in 0 1 2; do
  for method in ippo copo nepo ippo-shaped; do run t-intersection "$method" "$seed"; done
done
for scenario in bottleneck roundabout; do
  for method in ippo copo nepo; do run "$scenario" "$method" 0; done
done
