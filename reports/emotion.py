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
from dataclasses import dataclass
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


GROUPS = ("waited ≥ 10 s", "between", "never waited 2 s")
"""Agents by their longest wait: at least `LONG_WAIT_S`, in between, under `SHORT_WAIT_S`."""


@dataclass
class EmotionSummary:
    """The emotion of a run's irrational agents, by how long they waited."""

    dt: float
    """Seconds between trajectory samples."""
    series: dict[str, list[np.ndarray]]
    """Per group (`GROUPS`): each agent's emotion over its life, one value per sample."""
    waiting_e: np.ndarray
    """Emotion at every sample at which an agent waited."""
    moving_e: np.ndarray
    """Emotion at every other sample."""

    def angry_share(self, group: str) -> float:
        """Share of the group's agents whose emotion exceeded 0.5 (nan for no agents)."""
        series = self.series[group]
        return float(np.mean([e.max() > 0.5 for e in series])) if series else float("nan")

    def lines(self) -> list[str]:
        """One line per group and one for waiting against moving (for pages and logs)."""
        out = [_group_line(g, len(self.series[g]), self.angry_share(g)) for g in GROUPS]
        out.append(f"emotion per sample: mean {_mean(self.waiting_e):.2f} while waiting "
                   f"({self.waiting_e.size} samples), {_mean(self.moving_e):.2f} while moving "
                   f"({self.moving_e.size} samples)")
        return out


def _mean(values: np.ndarray) -> float:
    return float(values.mean()) if values.size else 0.0


def _group_line(group: str, agents: int, angry: float) -> str:
    share = f"{100 * angry:.0f} % reach e > 0.5" if agents else "none to measure"
    return f"{group.replace('between', 'waited 2-10 s')}: {agents} agents, {share}"


def _run_config(run) -> dict:
    return {**run.config, **(run.config.get("env") or {})}  # eval: the env in force


def summarise_emotion(run_dir) -> EmotionSummary:
    """The irrational agents of a run whose trajectories.csv has ``speed`` and ``emotion``,
    grouped by their longest wait."""
    run = open_run(run_dir, "drive")
    traj = run.read_table("trajectories.csv")
    need = {"episode", "agent", "step", "speed", "emotion", "irrational"}
    if not need <= set(traj.columns):
        raise RunDirError(f"{run.path / 'trajectories.csv'} lacks column(s) "
                          f"{', '.join(sorted(need - set(traj.columns)))}; record it again "
                          f"with this version")
    cfg = _run_config(run)
    dt = cfg["step_length"] * cfg["decision_repeat"] * cfg.get("trajectory_every", 5)
    traj = traj[traj["irrational"] == 1]
    if traj.empty:
        raise RunDirError(f"{run.path} has no irrational agents (run with --emotion)")
    series: dict[str, list[np.ndarray]] = {g: [] for g in GROUPS}
    wait_e, move_e = [], []
    for _, g in traj.sort_values("step").groupby(["episode", "agent"]):
        v, e = g["speed"].to_numpy(), g["emotion"].to_numpy()
        w = waiting(v, dt)
        wait_e.append(e[w])
        move_e.append(e[~w])
        lw = longest_wait(v, dt)
        key = GROUPS[0] if lw >= LONG_WAIT_S else GROUPS[2] if lw < SHORT_WAIT_S else GROUPS[1]
        series[key].append(e)
    return EmotionSummary(dt, series, np.concatenate(wait_e), np.concatenate(move_e))


def plot_emotion(run_dir, out: str | Path) -> EmotionSummary:
    """The emotion of the run's irrational agents over time, waiting vs moving (a PNG at
    `out`); returns the summary it drew."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = summarise_emotion(run_dir)
    cfg = _run_config(open_run(run_dir, "drive"))
    dt, groups = summary.dt, summary.series
    fig, (ax, hx) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [3, 2]})
    # drawn in this order: the calm agents' lines on top
    colours = {"waited ≥ 10 s": "#c53030", "between": "#a0aec0", "never waited 2 s": "#2b6cb0"}
    for key, colour in colours.items():
        series = groups[key]
        for e in series:
            ax.plot(np.arange(len(e)) * dt, e, color=colour, lw=0.8, alpha=0.5)
        ax.plot([], [], color=colour, lw=2,
                label=_group_line(key, len(series), summary.angry_share(key)))
    longest = max(len(e) for es in groups.values() for e in es) * dt
    ax.set_xlim(0, min(longest, 120.0))
    ax.set_xlabel("time since spawn (s)" + (", first 120 s" if longest > 120 else ""))
    ax.set_ylabel("emotion e")
    ax.set_ylim(-0.03, 1.35)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title("irrational agents: emotion over their lives", fontsize=10)
    we, me = summary.waiting_e, summary.moving_e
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
                 f"emotion {cfg.get('emotion', '')}"
                 + (f" · model {cfg['emotion_model']}" if cfg.get("emotion_model") else ""),
                 fontsize=10)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return summary


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m reports.emotion RUN_DIR OUT.png")
    print("\n".join(plot_emotion(sys.argv[1], sys.argv[2]).lines()))
