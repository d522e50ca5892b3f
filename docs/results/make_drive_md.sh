#!/usr/bin/env bash
# Assemble docs/results/drive.md from the records of the drive-results sweep:
#   oih sweep drive-results --scale full --out runs/drive-results-5
#   oih drive eval RUN --emotion obs|act --episodes 10 --workers 1   # IPPO and NePO (table 6.3)
#   oih drive eval RUN --episodes 30 --workers 1 --out RUN/eval/off-e30   # IPPO, CoPO, NePO
#   oih drive eval RUN --emotion act --emotion-model peak-drop --episodes 10 --workers 1  # seed 0
#   mkdir runs/drive-noise-5 && ln -s "$PWD"/runs/drive-results-5/t-intersection-{ippo,nepo}-s* runs/drive-noise-5/
#   oih sweep drive-results-noise --scale full --out runs/drive-noise-5   # + eval/*-sa-level
#   bash docs/results/export_records.sh runs/drive-results-5 docs/results/drive-records
# Tables: `oih report table` (mean ± 95 % t-interval over seeds, the thesis' numbers beside
# ours, and each claimed ordering tested); curves: `oih drive curves`. The page is built from
# the committed records (RECORDS), so it can be remade without the checkpoints. OLD holds
# the records of the runs made under the earlier respawn rule (respawns at any free slot).
# Hand-written notes: drive_notes.md; the emotion section: drive_emotion.md.
set -euo pipefail
RECORDS=${RECORDS:-docs/results/drive-records}
OLD=${OLD:-docs/results/drive-records-any}
DOC=docs/results/drive.md
METHODS="ippo copo nepo ippo-shaped"
# evals ROOT METHOD EVAL: the eval folders of METHOD's runs under ROOT that hold episodes
evals() { for d in "$1"/t-intersection-$2-s[0-9]*/eval/$3; do [ -f "$d/episodes.csv" ] && echo "$d"; done; return 0; }
# beside ROOT EMOTION SUFFIX COMMAND...: COMMAND on eval/EMOTION and eval/EMOTION-SUFFIX of
# the runs under ROOT that have both; nothing when none has
beside() {
  local root=$1 emotion=$2 suffix=$3 pairs
  shift 3
  pairs=$(for m in $METHODS; do evals "$root" $m "$emotion-$suffix"; done)
  [ -z "$pairs" ] && return 0
  "$@" $(for d in $pairs; do echo "${d%-"$suffix"}"; done) $pairs
  echo
}
# records_table ROOT LINE...: the LINEs, then `oih report drive` of every eval under ROOT;
# nothing when ROOT holds none
records_table() {
  local root=$1
  shift
  ls "$root"/*/eval/*/episodes.csv > /dev/null 2>&1 || return 0
  printf '%s\n' "$@"
  echo
  oih report drive "$root"/*/eval/*
  echo
}
{
  cat docs/results/drive_notes.md
  echo
  echo "## Table 6.1: IPPO, CoPO and NePO, T-intersection, emotion off"
  echo
  oih report table $(evals "$RECORDS" ippo off) $(evals "$RECORDS" copo off) \
    $(evals "$RECORDS" nepo off) --thesis table-6-1
  echo
  E30=$(for m in ippo copo nepo; do evals "$RECORDS" $m off-e30; done)
  if [ -n "$E30" ]; then
    echo "### Table 6.1 on 30 episodes per evaluation"
    echo
    echo "The same checkpoints evaluated on 30 episodes (env seeds 10000–10029, the first 10 of"
    echo "them table 6.1's; in eval/off-e30), so that the evaluation's noise is small against"
    echo "the spread over seeds:"
    echo
    oih report table $E30 --thesis table-6-1
    echo
  fi
  echo "## Where the agents crash"
  echo
  echo "\`oih report crashes\`: each crash by SUMO's collision type, and how far the agent had"
  echo "driven when it crashed (the same evaluations as table 6.1 and ippo-shaped's)."
  echo
  oih report crashes $(for m in $METHODS; do evals "$RECORDS" $m off; done)
  echo
  echo "## Table 6.2: reward shaping (ippo-shaped, β = 10) against IPPO and NePO"
  echo
  echo "ippo-shaped trains with the shaped reward; its returns are on that scale."
  echo
  oih report table $(evals "$RECORDS" ippo-shaped off) $(evals "$RECORDS" ippo off) \
    $(evals "$RECORDS" nepo off) --thesis table-6-2
  echo
  echo "## Table 6.3: irrational drivers (observation and action noise), IPPO against NePO"
  echo
  oih report table $(for m in ippo nepo; do for e in off obs act; do evals "$RECORDS" $m $e; done; done) \
    --thesis table-6-3
  echo
  if ls "$RECORDS"/*/eval/act-sa-level/episodes.csv > /dev/null 2>&1; then
    echo "### Table 6.3 under the sa-level emotion model"
    echo
    echo "The same checkpoints and episodes with the noise as an inverse function of SA's level"
    echo "(\`--emotion-model sa-level\`: e = 2^(1 − SA/0.5) − 1 below SA 0.5; in"
    echo "eval/obs-sa-level and eval/act-sa-level, \`oih sweep drive-results-noise\`), beside the"
    echo "same emotion-off evaluations. The changes of table 6.3's claims pair each training"
    echo "run's noisy evaluation with its own emotion-off one."
    echo
    oih report table $(for m in ippo nepo; do for e in off obs-sa-level act-sa-level; do
      evals "$RECORDS" $m $e; done; done) --thesis table-6-3
    echo
  fi
  if ls "$RECORDS"/*/eval/act-peak-drop/episodes.csv > /dev/null 2>&1; then
    echo "The act noise under the ablation emotion model (\`--emotion-model peak-drop\`, in"
    echo "eval/act-peak-drop), beside the default model's (stall), for the runs evaluated both"
    echo "ways:"
    echo
    beside "$RECORDS" act peak-drop oih report drive
  fi
  BOTTLENECK=docs/results/drive-bottleneck-records
  records_table "$BOTTLENECK" "IPPO and NePO trained on the bottleneck (1M agent-steps, seed 0;" \
    "records in \`$BOTTLENECK\`), evaluated with emotion off and act:"
  echo "## Crashed cars left on the road (delay_done = 25, as MetaDrive)"
  echo
  echo "The same checkpoints evaluated with \`--delay-done 25\` (in eval/EMOTION-delay25): an"
  echo "agent that crashed, went off route or timed out stays stopped for 2.5 s, beside"
  echo "their own evaluations, where it leaves at once."
  echo
  beside "$RECORDS" off delay25 oih report drive
  beside "$RECORDS" act delay25 oih report drive
  beside "$RECORDS" off delay25 oih report crashes
  DELAYED=docs/results/drive-delay-records
  records_table "$DELAYED" "An IPPO trained with \`--delay-done 25\` (1M agent-steps, seed 0," \
    "otherwise the sweep's settings; records in \`$DELAYED\`), evaluated under the same rule:"
  SHUFFLED=docs/results/drive-nepo-shuffled-records
  if ls "$SHUFFLED"/*/eval/off/episodes.csv > /dev/null 2>&1; then
    echo "## NePO with shuffled MINE marginals (ablation)"
    echo
    echo "\`oih sweep drive-nepo-shuffled --scale full --out runs/drive-nepo-shuffled\` (records in"
    echo "\`$SHUFFLED\`): IPPO and NePO with \`--mi-marginal shuffled\` (MINE's marginal actions"
    echo "shuffled across the minibatch, so the term measures I(a; o, SA_j)), 1M agent-steps per"
    echo "run, seeds 0-4, otherwise table 6.1's settings (delay_done 0), evaluated on the same"
    echo "10 episodes. Beside them, NePO as in table 6.1 (conditional marginals) at the same"
    echo "budget and settings (\`oih drive train --method nepo --steps 1000000 ...\`, the sweep's"
    echo "commands without \`--mi-marginal\`; records in \`docs/results/drive-nepo-1m-records\`),"
    echo "when present. IPPO here trained 1M agent-steps, not the 3M of the tables above."
    echo
    CONDITIONAL=docs/results/drive-nepo-1m-records  # NePO as in table 6.1, at this budget
    oih report table $(evals "$SHUFFLED" ippo off) $(evals "$SHUFFLED" nepo off) \
      $(evals "$CONDITIONAL" nepo off) --thesis table-6-1
    echo
    [ -f docs/results/drive_shuffled.md ] && cat docs/results/drive_shuffled.md && echo
  fi
  cat docs/results/drive_emotion.md
  echo
  echo "## Training curves"
  echo
  echo "Mean episode return of the training episodes (emotion off), mean ± std over seeds;"
  echo "ippo-shaped is left out: its return is on the shaped reward's scale (β = 10)."
  echo
  echo "![training curves](drive_curves.png)"
  echo
  echo "## Earlier runs: respawns at any free slot"
  echo
  echo "Seeds 0 and 1 of each method trained under the earlier respawn rule (every free slot;"
  echo "PPO batches of 2,048), records in \`$OLD\`. Their own evaluations, then the same"
  echo "checkpoints evaluated with \`--respawn-slots entry\` (in eval/off-entry)."
  echo
  oih report table $(for m in $METHODS; do evals "$OLD" $m off; done)
  echo
  oih report crashes $(for m in $METHODS; do evals "$OLD" $m off; done)
  echo
  beside "$OLD" off entry oih report drive
  beside "$OLD" off entry oih report crashes
} > "$DOC"
oih drive curves $(ls -d "$RECORDS"/t-intersection-{ippo,copo,nepo}-s[0-9]*) \
  --out docs/results/drive_curves.png
echo "wrote $DOC"
