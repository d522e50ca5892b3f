#!/usr/bin/env bash
# Copy the records a results page is made from out of a sweep root (drive or nav) into the
# repository: sweep.json, each training run's run.json and progress.csv (training curves;
# only the columns the page and a reader of the curves need, 5 significant digits), per
# evaluation its run.json, episodes.csv and validation.csv, and nav's value_error.csv. Checkpoints, TensorBoard
# events, training episodes and trajectories stay behind (large; the page does not need
# them). Trials whose training is not complete (an interrupted sweep) are left out.
set -euo pipefail
ROOT=${1:?usage: export_records.sh SWEEP_ROOT DEST}
DEST=${2:?usage: export_records.sh SWEEP_ROOT DEST}
python - "$ROOT" "$DEST" <<'PY'
import json, shutil, sys
from pathlib import Path

import pandas as pd

KEEP = ["update", "steps", "env_steps", "wall_s", "episodes", "episode_return",
        "agent_return", "success_rate", "crash_rate", "safety", "cv", "entropy", "mi",
        "mine_bound", "lcf_mean", "lcf_std", "approx_kl", "clip_fraction",
        "actor_grad_norm", "critic_grad_norm",
        # nav
        "frames", "sr", "spl", "return", "value_loss", "grad_norm", "inner_steps",
        "sigma2", "generator_loss", "generator_fit", "val_sr", "val_spl", "updates"]

root, dest = Path(sys.argv[1]), Path(sys.argv[2])


def complete(trial: Path) -> bool:
    try:
        return json.loads((trial / "run.json").read_text())["status"] == "complete"
    except (OSError, ValueError, KeyError):
        return False

patterns = ["sweep.json", "*/run.json", "*/progress.csv", "*/eval/*/run.json",
            "*/eval/*/episodes.csv", "*/eval/*/validation.csv", "*/value_error.csv"]
copied = 0
for pattern in patterns:
    for src in sorted(root.glob(pattern)):
        if src.name != "sweep.json" and not complete(root / src.relative_to(root).parts[0]):
            continue
        out = dest / src.relative_to(root)
        out.parent.mkdir(parents=True, exist_ok=True)
        if src.name == "progress.csv" and src.parent.parent == root:
            frame = pd.read_csv(src)
            frame[[c for c in KEEP if c in frame]].to_csv(out, index=False, float_format="%.5g")
        else:
            shutil.copy2(src, out)
        copied += 1
size = sum(p.stat().st_size for p in dest.rglob("*") if p.is_file())
print(f"copied {copied} files into {dest} ({size / 1e6:.1f} MB in all)")
PY
