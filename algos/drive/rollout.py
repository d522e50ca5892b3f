"""Rollouts of the reference driving policies (`random`, `sumo`) into a run directory.

`sumo` hands every vehicle to SUMO's own driver model (car following, sublane lane
changing, right of way): the human-driver reference. `random` samples uniform actions from a
generator seeded by the run's seed. Episode k is reset with seed + k, so the same seed gives
the same records. With ``video`` the first episodes are also written as GIFs
(videos/episode_KKKK.gif) of the env's top-down frames; rendering leaves the records as
they are.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reports.records import RunDir
from sumo_nets import make_env, resolve_config

POLICIES = ("random", "sumo")
VIDEO_FRAME_MS = 100
"""GIF frame duration: frames every 5 decisions of 0.1 s then play 5 x faster than real
time."""


@dataclass
class RolloutConfig:
    """A reference-policy rollout."""

    scenario: str = "bottleneck"
    """Scenario name."""
    policy: str = "sumo"
    """random | sumo."""
    episodes: int = 1
    """Env episodes to run."""
    seed: int = 0
    """Seed of episode 0 (episode k uses seed + k) and of the random policy."""
    trajectory_every: int = 5
    """Record agent positions (trajectories.csv) and video frames every this many
    decisions."""
    video: int = 0
    """Write GIFs of the first this many episodes (videos/episode_KKKK.gif)."""


def _policy_actions(policy: str, agents: list[str], rng: np.random.Generator) -> dict:
    if policy == "random":
        acts = rng.uniform(-1.0, 1.0, size=(len(agents), 2)).astype(np.float32)
        return dict(zip(agents, acts, strict=True))
    return {}


def trajectory_row(agent: str, step: int, info: dict) -> dict:
    """An agent's trajectories.csv row at a decision: position, speed and emotion (the maps
    and `reports.emotion` read them)."""
    return {"agent": agent, "step": step, "x": round(info["x"], 2), "y": round(info["y"], 2),
            "speed": round(info["speed"], 3), "emotion": round(info["emotion"], 4),
            "irrational": int(info["irrational"])}


def ended_records(infos: dict) -> list[dict]:
    """The episodes.csv rows of the agents that ended in a step, in infos order."""
    return [i["record"] for i in infos.values() if "record" in i]


def run_drive_rollout(cfg: RolloutConfig, out, env_options: dict | None = None, *,
                      force: bool = False,
                      on_step: Callable[[int, int], None] | None = None) -> RunDir:
    """Run `cfg.episodes` episodes, appending records to the run directory `out`."""
    if cfg.policy not in POLICIES:
        raise ValueError(f"unknown policy {cfg.policy!r}; valid choices: {', '.join(POLICIES)}")
    options = dict(env_options or {})
    options["driver"] = "sumo" if cfg.policy == "sumo" else "learning"
    # validates scenario and options before writing
    env = make_env(cfg.scenario, render_mode="rgb_array" if cfg.video > 0 else None, **options)
    resolved = resolve_config(cfg.scenario, **options)
    config = {"scenario": cfg.scenario, "policy": cfg.policy, "episodes": cfg.episodes,
              "trajectory_every": cfg.trajectory_every, "video": cfg.video,
              # the life cap in force (the default is derived): what a table row says
              **resolved.to_dict(), "life_cap": resolved.agent_life}
    if cfg.seed < 0 or cfg.episodes <= 0 or cfg.video < 0:
        raise ValueError("seed and video must be >= 0 and episodes > 0")
    rng = np.random.default_rng(cfg.seed)
    run = RunDir.create(out, world="drive", command="drive rollout", config=config,
                        seed=cfg.seed, force=force)
    try:
        with run.tracking():
            for ep in range(cfg.episodes):
                _obs, infos = env.reset(seed=cfg.seed + ep)
                video = _Video() if ep < cfg.video else None
                traj, records, t = [], [], 0
                while env.agents:
                    if t % cfg.trajectory_every == 0:
                        traj += [{"episode": ep, **trajectory_row(a, t, infos[a])}
                                 for a in env.agents]
                        if video is not None:
                            video.add(env.render())
                    _obs, _r, _te, _tr, infos = env.step(
                        _policy_actions(cfg.policy, env.agents, rng))
                    t += 1
                    records += ended_records(infos)
                    if on_step is not None:
                        on_step(ep, t)
                run.append_rows("episodes.csv", [{"episode": ep, **rec} for rec in records])
                run.append_rows("trajectories.csv", traj)
                if video is not None:
                    video.add(env.render())  # the end: every agent gone
                    video.save(run.path / "videos" / f"episode_{ep:04d}.gif")
    finally:
        env.close()
    return run


class _Video:
    """Frames of one episode, kept as palette images (1 byte per pixel: a long episode's
    RGB frames would take hundreds of MB), written as one GIF."""

    def __init__(self) -> None:
        self.frames: list = []
        self.palette = None

    def add(self, frame: np.ndarray) -> None:
        from PIL import Image

        img = Image.fromarray(frame)
        if self.palette is None:
            # one palette for every frame (no flicker), from the first frame plus every
            # vehicle colour, which that frame may not show yet
            from PIL import ImageColor

            from sumo_nets import render

            swatch = [ImageColor.getrgb(c) for c in (render.AGENT, render.IRRATIONAL,
                                                     render.BACKGROUND, "#000000")]
            strip = np.repeat(np.array(swatch, np.uint8)[None], 8, axis=0).repeat(8, axis=1)
            both = np.zeros((frame.shape[0] + 8, max(frame.shape[1], strip.shape[1]), 3),
                            np.uint8)
            both[:frame.shape[0], :frame.shape[1]] = frame
            both[frame.shape[0]:, :strip.shape[1]] = strip
            self.palette = Image.fromarray(both).quantize(colors=64)
        self.frames.append(img.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def save(self, path: Path) -> None:
        path.parent.mkdir(exist_ok=True)
        self.frames[0].save(path, save_all=True, append_images=self.frames[1:],
                            duration=VIDEO_FRAME_MS, loop=0)
