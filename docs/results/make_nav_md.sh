#!/usr/bin/env bash
# Assemble docs/results/nav.md from the records of the nav-results sweep:
#   oih sweep nav-results --scale full --out runs/nav-results
#   bash docs/results/export_records.sh runs/nav-results docs/results/nav-records
# Tables: `oih report table` (mean ± 95 % t-interval over seeds, the thesis' numbers beside
# ours, each claimed ordering tested) and `oih report nav` (per room type); figure 4.3 and
# its ordering: `oih report value-error`; curves: `oih report curves`. The page is built
# from the committed records (RECORDS), so it can be remade without the checkpoints.
# Hand-written notes: nav_notes.md, nav_frames_notes.md, nav_graph_notes.md,
# nav_savn_notes.md, nav_ablations_s2_notes.md.
set -euo pipefail
RECORDS=${RECORDS:-docs/results/nav-records}
# the nav-frames sweep (every learned run 600,000 frames), when its records are there:
#   oih sweep nav-frames --scale full --out runs/nav-frames
#   bash docs/results/export_records.sh runs/nav-frames docs/results/nav-records-frames
FRAMES=${FRAMES:-docs/results/nav-records-frames}
# the nav-graph sweep (A3C, A3C+Graph and GVE at 600,000 frames, on later caches):
#   oih sweep nav-graph --scale full --out runs/nav-graph
#   bash docs/results/export_records.sh runs/nav-graph docs/results/nav-records-graph
GRAPH=${GRAPH:-docs/results/nav-records-graph}
# the nav-savn sweep (SAVN, SAVN+GVE, SAVN+ForeSI, A3C, ForeSI and ForeSI's ablations at
# 300,000 frames, on later caches):
#   oih sweep nav-savn --scale full --out runs/nav-savn
#   bash docs/results/export_records.sh runs/nav-savn docs/results/nav-records-savn
SAVN=${SAVN:-docs/results/nav-records-savn}
# the nav-foresi-clean sweep (ForeSI with no noise on its sub-goal, 300,000 frames):
#   oih sweep nav-foresi-clean --scale full --out runs/nav-foresi-clean
#   bash docs/results/export_records.sh runs/nav-foresi-clean docs/results/nav-records-foresi-clean
CLEAN=${CLEAN:-docs/results/nav-records-foresi-clean}
# the nav-ablations-setup2 sweep (table 5.3 in setup 2: A3C, ForeSI and its ablations):
#   oih sweep nav-ablations-setup2 --scale full --out runs/nav-ablations-s2
#   bash docs/results/export_records.sh runs/nav-ablations-s2 docs/results/nav-records-ablations-s2
S2=${S2:-docs/results/nav-records-ablations-s2}
DOC=docs/results/nav.md
# a trial is method-b<budget>-s<seed>, or method-s<seed> in a sweep of one budget
evals_in() { root=$1; shift; for m in "$@"; do
  for d in "$root"/$m-b*-s[0-9]*/eval/test "$root"/$m-s[0-9]*/eval/test; do
  [ -f "$d/episodes.csv" ] && echo "$d"; done; done; return 0; }
trains_in() { root=$1; shift; for m in "$@"; do
  for d in "$root"/$m-b*-s[0-9]* "$root"/$m-s[0-9]*; do
  [ -f "$d/progress.csv" ] && echo "$d"; done; done; return 0; }
evals() { evals_in "$RECORDS" "$@"; }
trains() { trains_in "$RECORDS" "$@"; }
ve_lines=$(oih report value-error $(trains a3c gve) --out docs/results/nav_value_error.png | tail -n +2)
oih report curves $(trains a3c gve savn foresi) --metric sr --out docs/results/nav_curves.png >/dev/null
oih report curves $(trains a3c gve savn foresi) --metric val_sr --x frames \
  --out docs/results/nav_val_frames.png >/dev/null
if [ -d "$FRAMES" ]; then
  ve_frames=$(oih report value-error $(trains_in "$FRAMES" a3c gve) \
    --out docs/results/nav_value_error_frames.png | tail -n +2)
  oih report curves $(trains_in "$FRAMES" a3c gve savn foresi) --metric val_sr --x frames \
    --out docs/results/nav_val_frames_600k.png >/dev/null
fi
if [ -d "$GRAPH" ]; then
  ve_graph=$(oih report value-error $(trains_in "$GRAPH" a3c gve) \
    --out docs/results/nav_value_error_graph.png | tail -n +2)
  oih report curves $(trains_in "$GRAPH" a3c a3c-graph gve) --metric val_sr --x frames \
    --out docs/results/nav_val_frames_graph.png >/dev/null
fi
if [ -d "$SAVN" ]; then
  ve_savn=$(oih report value-error $(trains_in "$SAVN" savn savn-gve) \
    --out docs/results/nav_value_error_savn.png | tail -n +2)
  oih report curves $(trains_in "$SAVN" a3c foresi savn savn-gve savn-foresi) --metric val_sr \
    --x frames --out docs/results/nav_val_frames_savn.png >/dev/null
  oih report curves $(trains_in "$SAVN" a3c foresi foresi-att foresi-rnd foresi-int) --metric val_sr \
    --x frames --out docs/results/nav_val_frames_foresi.png >/dev/null
fi
if [ -d "$S2" ]; then
  oih report curves $(trains_in "$S2" a3c foresi foresi-att foresi-rnd foresi-int) --metric val_sr \
    --x frames --out docs/results/nav_val_frames_setup2.png >/dev/null
fi
# frames each run reached in its budget, its training episodes' length and SAVN's inner steps
# per episode at the end, and ForeSI's generator fits (loss before -> after)
frames_table() { python - "${1:-$RECORDS}" <<'PY'
import json, sys
from pathlib import Path

import pandas as pd

rows = []
root = Path(sys.argv[1])
for run in sorted({*root.glob("*-b*-s[0-9]*"), *root.glob("*-s[0-9]*")}):
    meta = json.loads((run / "run.json").read_text())
    prog = pd.read_csv(run / "progress.csv")
    fits = prog.dropna(subset=["generator_loss"]).drop_duplicates("generator_loss")
    tail = prog.tail(max(1, len(prog) // 10))  # SAVN's inner steps come every 6 steps
    ratio = (fits.generator_fit / fits.generator_loss) if len(fits) else pd.Series(dtype=float)
    rows.append({"run": run.name, "method": meta["config"]["method"], "seed": meta["seed"],
                 "frames": int(prog.frames.iloc[-1]), "episodes": int(prog.episodes.iloc[-1]),
                 "train s": round(float(prog.wall_s.iloc[-1])),
                 "frames/s": round(prog.frames.iloc[-1] / max(prog.wall_s.iloc[-1], 1e-9)),
                 "steps/episode, last 10 %": round(float(tail.steps.mean()), 1),
                 "inner steps/episode, last 10 %": round(float(tail.inner_steps.mean()), 2)
                 if "inner_steps" in tail and tail.inner_steps.notna().any() else "-",
                 "f_w fits": len(fits) or "-",
                 "f_w after / before (median)": round(float(ratio.median()), 2) if len(fits)
                 else "-"})
print(pd.DataFrame(rows).to_markdown(index=False))
PY
}
# a later sweep's frames, per room type, value error and val SR curves: its records, its
# name in the headings, the value-error lines, the PNGs' suffix, the methods per room type
sweep_tail() { dir=$1 what=$2 ve=$3 png=$4; shift 4
  echo "### Frames, episodes and wall time of the $what's runs"
  echo
  frames_table "$dir"
  echo
  echo "### Per room type, $what (mean ± std over seeds)"
  echo
  oih report nav $(evals_in "$dir" "$@")
  echo
  echo "### Value-estimation error, $what (figure 4.3)"
  echo
  echo "$ve"
  echo
  echo "![value error, $what](nav_value_error_$png.png)"
  echo
  echo "### Val SR against training frames, $what"
  echo
  echo "![val SR, $what](nav_val_frames_$png.png)"
}
tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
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
  echo "## Frames reached in the budget"
  echo
  echo "From each run's progress.csv. Steps and inner steps per episode: the mean length of"
  echo "the training episodes and, for SAVN's family, its inner steps per episode (one every 6"
  echo "steps, at most 4), over the last tenth of the progress rows."
  echo "f_w fits: ForeSI's generator trainings on a full buffer"
  echo "(5 epochs, one step per tuple); after / before is its loss on that buffer at the end of"
  echo "a fit against the start (below 1: it learned the tuples)."
  echo
  frames_table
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
  echo
  echo "The val SR of the same runs (200 val episodes every 2,500 training episodes, what"
  echo "picks best.pt) against training frames, where the methods meet at equal frames:"
  echo
  echo "![val SR against frames](nav_val_frames.png)"
  if [ -d "$FRAMES" ]; then
    echo
    cat docs/results/nav_frames_notes.md
    echo
    echo "### Table 4.1 at 600,000 frames"
    echo
    oih report table $(evals_in "$FRAMES" random a3c gve savn) --thesis table-4-1
    echo
    echo "### Table 5.1 at 600,000 frames"
    echo
    oih report table $(evals_in "$FRAMES" a3c savn foresi) --thesis table-5-1
    echo
    echo "### Frames, episodes and wall time of the 600,000-frame runs"
    echo
    frames_table "$FRAMES"
    echo
    echo "### Per room type at 600,000 frames (mean ± std over seeds)"
    echo
    oih report nav $(evals_in "$FRAMES" random a3c gve savn foresi)
    echo
    echo "### Value-estimation error at 600,000 frames (figure 4.3)"
    echo
    echo "$ve_frames"
    echo
    echo "![value error at 600k frames](nav_value_error_frames.png)"
    echo
    echo "### Val SR against training frames (600,000-frame runs)"
    echo
    echo "![val SR, 600k-frame runs](nav_val_frames_600k.png)"
  fi
  if [ -d "$GRAPH" ]; then
    echo
    cat docs/results/nav_graph_notes.md
    echo
    echo "### Table 4.1's A3C side at 600,000 frames: A3C, A3C+Graph, GVE"
    echo
    oih report table $(evals_in "$GRAPH" random a3c a3c-graph gve) --thesis table-4-1
    echo
    sweep_tail "$GRAPH" "A3C+Graph sweep" "$ve_graph" graph random a3c a3c-graph gve
  fi
  if [ -d "$SAVN" ]; then
    echo
    cat docs/results/nav_savn_notes.md
    echo
    echo "### Table 4.1's SAVN side at 300,000 frames: A3C, SAVN, SAVN+GVE"
    echo
    oih report table $(evals_in "$SAVN" random a3c savn savn-gve) --thesis table-4-1
    echo
    echo "### Table 5.1 at 300,000 frames: A3C, ForeSI, SAVN, SAVN+ForeSI"
    echo
    oih report table $(evals_in "$SAVN" a3c foresi savn savn-foresi) --thesis table-5-1
    echo
    echo "### Table 5.3 at 300,000 frames: ForeSI against its ablations, Ours-ATT, Ours-RND and Ours-INT"
    echo
    oih report table $(evals_in "$SAVN" a3c foresi foresi-att foresi-rnd foresi-int) --thesis table-5-3
    echo
    echo "![val SR, ForeSI and its ablations](nav_val_frames_foresi.png)"
    echo
    if [ -d "$CLEAN" ]; then
      echo "### ForeSI with a clean sub-goal (no eq. 5.7 noise) against A3C and ForeSI, 300,000 frames"
      echo
      oih report table $(evals_in "$SAVN" a3c foresi) $(evals_in "$CLEAN" foresi) --thesis table-5-1
      echo
      echo "Frames of the clean runs:"
      echo
      frames_table "$CLEAN"
      echo
    fi
    if [ -f docs/results/nav-foresi-reliance.csv ]; then
      echo "### Does the policy read its sub-goal? Test SR with the sub-goal as trained, clean or random"
      echo
      echo "\`python docs/results/foresi_reliance.py ROOT --out CSV\` on each sweep's ForeSI, Ours-ATT, Ours-INT and SAVN+ForeSI runs (best.pt, the"
      echo "same 1,000 test episodes; \"trained\" replays \`oih nav eval\` exactly):"
      echo
      python - docs/results/nav-foresi-reliance.csv docs/results/nav-foresi-clean-reliance.csv <<'PY'
import sys
from pathlib import Path

import pandas as pd

frames = [pd.read_csv(p) for p in sys.argv[1:] if Path(p).is_file()]
t = pd.concat(frames).pivot_table(index=["method", "seed"], columns="input", values="SR")
t = t[["trained", "noise-free", "random"]].round(1)
print(t.reset_index().to_markdown(index=False))
PY
      echo
    fi
    sweep_tail "$SAVN" "SAVN sweep" "$ve_savn" savn random a3c foresi savn savn-gve savn-foresi \
      foresi-att foresi-rnd foresi-int
  fi
  if [ -d "$S2" ]; then
    echo
    cat docs/results/nav_ablations_s2_notes.md
    echo
    echo "### Table 5.3 in setup 2 at 300,000 frames"
    echo
    oih report table $(evals_in "$S2" a3c foresi foresi-att foresi-rnd foresi-int) --thesis table-5-3
    echo
    echo "![val SR, table 5.3 in setup 2](nav_val_frames_setup2.png)"
    echo
    if [ -f docs/results/nav-ablations-s2-reliance.csv ]; then
      echo "Test SR with the sub-goal as trained, clean or random (\`python docs/results/foresi_reliance.py runs/nav-ablations-s2 --out docs/results/nav-ablations-s2-reliance.csv\`):"
      echo
      python - docs/results/nav-ablations-s2-reliance.csv <<'PY'
import sys

import pandas as pd

t = pd.read_csv(sys.argv[1]).pivot_table(index=["method", "seed"], columns="input", values="SR")
print(t[["trained", "noise-free", "random"]].round(1).reset_index().to_markdown(index=False))
PY
      echo
    fi
    echo "Frames of the setup-2 runs:"
    echo
    frames_table "$S2"
    echo
  fi
} > "$tmp"
mv "$tmp" "$DOC"
echo "wrote $DOC"
