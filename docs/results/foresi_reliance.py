"""Does a trained ForeSI policy read its imagined sub-goal? (ForeSI diagnostic)

The actor of `foresi` sees I = f_w([s_0 : g]) + η, η ~ N(0, σ² I) (eq 5.6), σ² = max(0.9 −
ρ, 0) from the training success rate ρ (eq 5.7). With ρ near 0.2–0.3 the noise has a
variance of 0.6–0.7, against f_w's output in (−1, 1): the policy may have learnt to ignore
I. This script evaluates each trained run's checkpoint (`foresi`, `foresi-att`, `foresi-int`,
`savn-foresi`) on the same fixed test episodes under three inputs:

- ``trained``: I as in training and in `oih nav eval` (f_w's output plus η of the
  checkpoint's σ²); it must give the committed evaluation's rows exactly;
- ``noise-free``: f_w's output alone (σ² = 0);
- ``random``: tanh(s), s ~ N(0, 0.5 I), plus η: table 5.3's Ours-RND input, put in f_w's
  place at test time only (the model's ``subgoal_rule`` set to "random").

If the policy relies on I, its success falls under ``random``. Output: one CSV row per
(run, input) and, per method, the mean change from ``trained`` over seeds with a 95 %
t-interval and a two-sided paired t-test (paired by seed; each evaluation plays the same
1,000 episodes, but the random input draws more normals per episode, so the actions are
sampled anew).

    python docs/results/foresi_reliance.py runs/nav-savn --out docs/results/nav-foresi-reliance.csv
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from algos.nav.config import A3CParams
from algos.nav.eval import evaluate_model, load_run_model

INPUTS = ("trained", "noise-free", "random")
METHODS = ("foresi", "foresi-att", "foresi-int", "savn-foresi")


def evaluate_inputs(run: Path) -> list[dict]:
    model, cfg, used = load_run_model(run, "best")
    options = {**cfg.env_options("test"), "scenes": None}  # `oih nav eval`'s: every scene
    out, rule = [], model.subgoal_rule
    for name in INPUTS:
        model.subgoal_rule = "random" if name == "random" else rule
        # the σ² the policy was trained with at its checkpoint, as `oih nav eval` uses
        sigma2 = 0.0 if name == "noise-free" else float(model.noise_sigma2)
        df = pd.DataFrame(evaluate_model(model, options, 250, seed=cfg.seed, hp=cfg.hp,
                                         sigma2=sigma2))
        if name == "trained":
            check_committed(run, df)
        label = cfg.method if cfg.hp.sigma2_max == A3CParams().sigma2_max else \
            f"{cfg.method} (sigma2 max {cfg.hp.sigma2_max:g})"
        out.append({"run": run.name, "method": label, "seed": cfg.seed, "input": name,
                    "checkpoint": used, "sigma2": round(sigma2, 4), "episodes": len(df),
                    "SR": 100 * df.success.mean(), "SPL": 100 * df.spl.mean()})
    return out


def check_committed(run: Path, df: pd.DataFrame) -> None:
    """The `trained` input replays `oih nav eval`: its rows must be the recorded ones."""
    path = run / "eval" / "test" / "episodes.csv"
    if not path.is_file():
        print(f"{run}: no recorded test evaluation to check the replay against")
        return
    rec = pd.read_csv(path)
    keys = ["episode", "success", "steps"]
    if not rec[keys].reset_index(drop=True).equals(df[keys].reset_index(drop=True)):
        sys.exit(f"{run}: the trained input does not replay its recorded evaluation")


def summary(table: pd.DataFrame) -> str:
    lines = []
    for method, part in table.groupby("method", sort=False):
        wide = part.pivot(index="seed", columns="input", values="SR")
        sig = part[part.input == "trained"].sigma2
        lines.append(f"{method}: {len(wide)} seeds, checkpoint sigma2 {sig.min():.2f}-"
                     f"{sig.max():.2f}; test SR trained {wide['trained'].mean():.1f}")
        for name in INPUTS[1:]:
            d = (wide[name] - wide["trained"]).to_numpy()
            per_seed = ", ".join(f"{x:+.1f}" for x in d)
            if not d.any():
                lines.append(f"  {name}: SR {wide[name].mean():.1f}, the same episodes as "
                             "trained (the checkpoint's sigma2 is 0)" if name == "noise-free"
                             else f"  {name}: no change on any seed")
                continue
            if len(d) < 2:
                lines.append(f"  {name}: SR {wide[name].mean():.1f}, change {d.mean():+.1f} "
                             "(one seed: no interval)")
                continue
            half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d))
            p = stats.ttest_rel(wide[name], wide["trained"]).pvalue
            lines.append(f"  {name}: SR {wide[name].mean():.1f}, change {d.mean():+.1f} ± "
                         f"{half:.1f} (95 % t, two-sided paired t-test p = {p:.3f}); "
                         f"per seed {per_seed}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="a sweep root holding ForeSI training runs")
    ap.add_argument("--out", type=Path, required=True, help="CSV of SR and SPL per run and input")
    ap.add_argument("--methods", default=",".join(METHODS),
                    help="comma-separated, of " + ", ".join(METHODS) + " (default: all)")
    args = ap.parse_args()
    methods = args.methods.split(",")
    if not set(methods) <= set(METHODS):
        sys.exit(f"unknown method in {args.methods!r}; valid: {', '.join(METHODS)}")
    # trials are named method-b<budget>-s<seed>, or method-s<seed> when one budget is swept
    runs = sorted(d for m in methods for pattern in (f"{m}-b*-s[0-9]*", f"{m}-s[0-9]*")
                  for d in args.root.glob(pattern) if (d / "checkpoints").is_dir())
    if not runs:
        sys.exit(f"no ForeSI runs with checkpoints under {args.root}")
    table = pd.DataFrame([r for run in runs for r in evaluate_inputs(run)])
    if table.duplicated(["method", "seed", "input"]).any():
        sys.exit(f"{args.root} holds two runs of one method and seed (other budgets?)")
    table.round(3).to_csv(args.out, index=False)
    print(summary(table))


if __name__ == "__main__":
    main()
