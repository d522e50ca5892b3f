#!/usr/bin/env bash
# Assemble docs/results/nav.md from the sweep of docs/results/nav-small.yaml
# (`oih sweep docs/results/nav-small.yaml --out runs/nav-small`) with `oih report nav`,
# `oih report value-error` and `oih report curves`. Hand-written notes: nav_notes.md.
set -euo pipefail
RUNS=${RUNS:-runs/nav-small}
DOC=docs/results/nav.md
oih report value-error "$RUNS"/a3c-* "$RUNS"/gve-* --out docs/results/nav_value_error.png >/dev/null
oih report curves "$RUNS"/{a3c,gve,a3c-graph,foresi,savn,savn-gve,savn-foresi}-* --metric sr \
  --out docs/results/nav_curves.png >/dev/null
{
  cat docs/results/nav_notes.md
  echo
  echo "## Tables 4.1 / 5.1 columns: test split, setup 1, bathroom + kitchen (3 seeds each)"
  echo
  echo "Made by \`oih report nav runs/nav-small/*/eval/test\` (percent; mean ± std over seeds)."
  echo
  oih report nav "$RUNS"/*/eval/test
  echo
  echo "## Value-estimation error per step (figure 4.3): a3c against gve"
  echo
  echo "![value error](nav_value_error.png)"
  echo
  echo "## Training curves (training-episode SR, mean ± std over seeds)"
  echo
  echo "![curves](nav_curves.png)"
} > "$DOC"
echo "wrote $DOC"
