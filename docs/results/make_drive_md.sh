#!/usr/bin/env bash
# Assemble docs/results/drive.md from the sweep of run_drive.sh with `oih report drive`
# and `oih drive curves`. The hand-written notes live in drive_notes.md.
set -euo pipefail
RUNS=${RUNS:-runs/drive}
DOC=docs/results/drive.md
ti="$RUNS/t-intersection"
existing() { for d in "$@"; do [ -f "$d/episodes.csv" ] && echo "$d"; done; }
{
  cat docs/results/drive_notes.md
  echo
  echo "## Table 6.1: T-intersection, emotion off (3 seeds)"
  echo
  oih report drive $(existing $ti/{ippo,copo,nepo}/s*/eval/off)
  echo
  echo "## Bottleneck and roundabout, emotion off (1 seed)"
  echo
  oih report drive $(existing $RUNS/{bottleneck,roundabout}/{ippo,copo,nepo}/s0/eval/off)
  echo
  echo "## Table 6.2: reward-shaping ablation, T-intersection, emotion off"
  echo
  echo "ippo-shaped trains with β = 10 (distance_coef); its returns are on that scale."
  echo
  oih report drive $(existing $ti/{ippo-shaped,nepo,ippo}/s*/eval/off)
  echo
  echo "## Table 6.3: robustness to irrational drivers, T-intersection"
  echo
  oih report drive $(existing $ti/{ippo,nepo,copo}/s*/eval/{obs,act})
  echo
  cat docs/results/drive_emotion.md  # the emotion picture's section (how to remake it inside)
  echo
  echo "## Training curves"
  echo
  echo "Mean episode return of the training episodes (emotion off), mean ± std over seeds."
  echo
  echo "![training curves](drive_curves.png)"
} > "$DOC"
oih drive curves $(ls -d $RUNS/*/*/s* | grep -v ippo-shaped) --out docs/results/drive_curves.png
echo "wrote $DOC"
