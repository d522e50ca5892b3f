#!/usr/bin/env bash
# Assemble docs/results/drive.md from the records of the drive-results sweep:
#   oih sweep drive-results --scale full --out runs/drive-results
#   oih sweep drive-results-noise --scale full --out runs/drive-results
#   bash docs/results/export_records.sh runs/drive-results docs/results/drive-records  # the CSVs into docs/results/drive-records
# Tables: `oih report table` (mean ± 95 % t-interval over seeds, the thesis' numbers beside
# ours, and each claimed ordering tested); curves: `oih drive curves`. The page is built from
# the committed records (RECORDS), so it can be remade without the checkpoints.
# Hand-written notes: drive_notes.md; the emotion section: drive_emotion.md.
set -euo pipefail
RECORDS=${RECORDS:-docs/results/drive-records}
DOC=docs/results/drive.md
evals() { for d in "$RECORDS"/t-intersection-$1-s[0-9]*/eval/$2; do [ -f "$d/episodes.csv" ] && echo "$d"; done; return 0; }
# beside SUFFIX COMMAND...: COMMAND on eval/off and eval/off-SUFFIX of the runs that have both
beside() {
  local suffix=$1 pairs
  shift
  pairs=$(for m in ippo copo nepo ippo-shaped; do evals $m "off-$suffix"; done)
  if [ -z "$pairs" ]; then echo "(no eval/off-$suffix among the records)"; return 0; fi
  "$@" $(for d in $pairs; do echo "${d%-"$suffix"}"; done) $pairs
}
{
  cat docs/results/drive_notes.md
  echo
  echo "## Table 6.1: IPPO, CoPO and NePO, T-intersection, emotion off"
  echo
  oih report table $(evals ippo off) $(evals copo off) $(evals nepo off) --thesis table-6-1
  echo
  echo "## Sampled against mean actions (the same checkpoints)"
  echo
  echo "The tables above and below evaluate with sampled actions. Where a run was also"
  echo "evaluated with its mean action tanh(μ) (\`oih drive eval RUN --deterministic\`, in"
  echo "eval/off-mean), the two rows are shown side by side."
  echo
  beside mean oih report table
  echo
  echo "## Where the agents crash"
  echo
  echo "\`oih report crashes\`: each crash by SUMO's collision type, and how far the agent had"
  echo "driven when it crashed (the same evaluations as table 6.1 and ippo-shaped's)."
  echo
  oih report crashes $(for m in ippo copo nepo ippo-shaped; do evals $m off; done)
  echo
  echo "## The respawn rule: the same checkpoints with respawns at the entries only"
  echo
  echo "Runs trained under the old rule (respawns at any free slot) evaluated again with"
  echo "\`--respawn-slots entry\` (in eval/off-entry), beside their own evaluation."
  echo
  beside entry oih report drive
  echo
  beside entry oih report crashes
  echo
  echo "## Table 6.2: reward shaping (ippo-shaped, β = 10) against IPPO and NePO"
  echo
  echo "ippo-shaped trains with the shaped reward; its returns are on that scale."
  echo
  oih report table $(evals ippo-shaped off) $(evals ippo off) $(evals nepo off) --thesis table-6-2
  echo
  echo "## Table 6.3: irrational drivers (observation and action noise), IPPO against NePO"
  echo
  oih report table $(for m in ippo nepo; do for e in off obs act; do evals $m $e; done; done) \
    --thesis table-6-3
  echo
  cat docs/results/drive_emotion.md
  echo
  echo "## Training curves"
  echo
  echo "Mean episode return of the training episodes (emotion off), mean ± std over seeds;"
  echo "ippo-shaped is left out: its return is on the shaped reward's scale (β = 10)."
  echo
  echo "![training curves](drive_curves.png)"
} > "$DOC"
oih drive curves $(ls -d "$RECORDS"/t-intersection-{ippo,copo,nepo}-s[0-9]*) \
  --out docs/results/drive_curves.png
echo "wrote $DOC"
