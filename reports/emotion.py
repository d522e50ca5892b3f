"""The emotion of irrational drivers over time, from a drive run's trajectories.csv.

*Waiting* (the one definition the emotion tests and this figure use): at a decision an
agent waits when its mean speed over the last second is below `WAIT_SPEED` (0.5 m/s: it
moved less than half a metre in that second); an agent's longest wait is the longest run
of waiting decisions, in seconds. The mean over a second keeps the jitter of a crawling
queue (0.3 m/s with blips to 0.7 m/s) from splitting one wait into many.

`plot_emotion(run_dir, out)` draws, for the irrational agents of a run whose
trajectories.csv has the ``speed`` and ``emotion`` columns (written by `oih drive rollout`
and `oih drive eval`), the emotion over each agent's life for agents that waited at least
10 s and agents that never waited 2 s, and the distribution of emotion over the decisions
spent waiting and moving. ``python -m reports.emotion RUN_DIR OUT.png`` writes it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from reports.records import RunDirError
from reports.runs import open_run

WAIT_SPEED = 0.5
"""An agent waits while its mean speed over the last `WAIT_MEAN_S` is below this (m/s)."""
WAIT_MEAN_S = 1.0
"""The averaging time of the waiting test (s)."""
LONG_WAIT_S = 10.0
"""Agents that waited at least this long (s) should be emotional (e > 0.5)."""
SHORT_WAIT_S = 2.0
"""Agents that never waited this long (s) should stay calm."""


def waiting(speeds, dt: float) -> np.ndarray:
    """Per decision: whether the agent waits (mean speed over the last second below
    `WAIT_SPEED`; over the decisions it has had, early in its life). `dt`: seconds per
    sample."""
    v = np.asarray(speeds, dtype=float)
    n = max(1, round(WAIT_MEAN_S / dt))
    c = np.concatenate([[0.0], np.cumsum(v)])
    end = np.arange(1, len(v) + 1)
    start = np.maximum(end - n, 0)
    return (c[end] - c[start]) / (end - start) < WAIT_SPEED


def longest_wait(speeds, dt: float) -> float:
    """The longest run of waiting decisions (s)."""
    best = cur = 0
    for w in waiting(speeds, dt):
        cur = cur + 1 if w else 0
        best = max(best, cur)
    return best * dt


def plot_emotion(run_dir, out: str | Path) -> Path:
    """The emotion of the run's irrational agents over time, waiting vs moving (a PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = open_run(run_dir, "drive")
    traj = run.read_table("trajectories.csv")
    need = {"episode", "agent", "step", "speed", "emotion", "irrational"}
    if not need <= set(traj.columns):
        raise RunDirError(f"{run.path / 'trajectories.csv'} lacks column(s) "
                          f"{', '.join(sorted(need - set(traj.columns)))}; record it again "
                          f"with this version")
    cfg = {**run.config, **(run.config.get("env") or {})}  # eval: the env in force
    dt = cfg["step_length"] * cfg["decision_repeat"] * cfg.get("trajectory_every", 5)
    traj = traj[traj["irrational"] == 1]
    if traj.empty:
        raise RunDirError(f"{run.path} has no irrational agents (run with --emotion)")
    groups = {"waited ≥ 10 s": [], "never waited 2 s": [], "between": []}
    wait_e, move_e = [], []
    for _, g in traj.sort_values("step").groupby(["episode", "agent"]):
        v, e = g["speed"].to_numpy(), g["emotion"].to_numpy()
        w = waiting(v, dt)
        wait_e.append(e[w])
        move_e.append(e[~w])
        lw = longest_wait(v, dt)
        key = "waited ≥ 10 s" if lw >= LONG_WAIT_S else \
            "never waited 2 s" if lw < SHORT_WAIT_S else "between"
        groups[key].append(e)
    fig, (ax, hx) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [3, 2]})
    # drawn in this order: the calm agents' lines on top
    colours = {"waited ≥ 10 s": "#c53030", "between": "#a0aec0", "never waited 2 s": "#2b6cb0"}
    for key, colour in colours.items():
        series = groups[key]
        for e in series:
            ax.plot(np.arange(len(e)) * dt, e, color=colour, lw=0.8, alpha=0.5)
        angry = np.mean([e.max() > 0.5 for e in series]) if series else float("nan")
        ax.plot([], [], color=colour, lw=2,
                label=f"{key.replace('between', 'waited 2-10 s')}: {len(series)} agents, "
                      f"{100 * angry:.0f} % reach e > 0.5")
    longest = max(len(e) for es in groups.values() for e in es) * dt
    ax.set_xlim(0, min(longest, 120.0))
    ax.set_xlabel("time since spawn (s)" + (", first 120 s" if longest > 120 else ""))
    ax.set_ylabel("emotion e")
    ax.set_ylim(-0.03, 1.35)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title("irrational agents: emotion over their lives", fontsize=10)
    we, me = np.concatenate(wait_e), np.concatenate(move_e)
    bins = np.linspace(0, 1, 21)
    hx.hist([me, we], bins=bins, color=["#2b6cb0", "#c53030"], density=True,
            label=[f"moving ({len(me)} samples, mean e {me.mean():.2f})",
                   f"waiting ({len(we)} samples, mean e {we.mean() if len(we) else 0:.2f})"])
    hx.set_xlabel("emotion e (noise scale)")
    hx.set_ylabel("density")
    hx.set_yscale("log")
    hx.legend(fontsize=8)
    hx.set_title("emotion per decision, waiting vs moving", fontsize=10)
    fig.suptitle(f"{cfg.get('scenario', '')} · {cfg.get('policy', cfg.get('method', ''))} · "
                 f"emotion {cfg.get('emotion', '')} · model {cfg.get('emotion_model', '')}",
                 fontsize=10)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m reports.emotion RUN_DIR OUT.png")
    print(plot_emotion(sys.argv[1], sys.argv[2]))
