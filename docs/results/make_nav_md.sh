#!/usr/bin/env bash
# Assemble docs/results/nav.md from the records of the nav-results sweep:
#   oih sweep nav-results --scale full --out runs/nav-results
#   bash docs/results/export_records.sh runs/nav-results docs/results/nav-records
# Tables: `oih report table` (mean ± 95 % t-interval over seeds, the thesis' numbers beside
# ours, each claimed ordering tested) and `oih report nav` (per room type); figure 4.3 and
# its ordering: `oih report value-error`; curves: `oih report curves`. The page is built
# from the committed records (RECORDS), so it can be remade without the checkpoints.
# Hand-written notes: nav_notes.md.
set -euo pipefail
RECORDS=${RECORDS:-docs/results/nav-records}
DOC=docs/results/nav.md
evals() { for m in "$@"; do for d in "$RECORDS"/$m-b*-s[0-9]*/eval/test; do
  [ -f "$d/episodes.csv" ] && echo "$d"; done; done; return 0; }
trains() { for m in "$@"; do for d in "$RECORDS"/$m-b*-s[0-9]*; do
  [ -f "$d/progress.csv" ] && echo "$d"; done; done; return 0; }
ve_lines=$(oih report value-error $(trains a3c gve) --out docs/results/nav_value_error.png | tail -n +2)
oih report curves $(trains a3c gve savn foresi) --metric sr --out docs/results/nav_curves.png >/dev/null
{
  cat docs/results/nav_notes.md
  echo
  echo "## Table 4.1: random, A3C, GVE and SAVN (test split, setup 1, all four room types)"
  echo
  oih report table $(evals random a3c gve savn) --thesis table-4-1
  echo
  echo "## Table 5.1: ForeSI against A3C and SAVN"
  echo
  oih report table $(evals a3c savn foresi) --thesis table-5-1
  echo
  echo "## Per room type (mean ± std over seeds)"
  echo
  echo "Made by \`oih report nav\` (percent)."
  echo
  oih report nav $(evals random a3c gve savn foresi)
  echo
  echo "## Value-estimation error per step (figure 4.3): A3C against GVE"
  echo
  echo "$ve_lines"
  echo
  echo "![value error](nav_value_error.png)"
  echo
  echo "## Training curves (training-episode SR, mean ± std over seeds)"
  echo
  echo "![curves](nav_curves.png)"
} > "$DOC"
echo "wrote $DOC"
