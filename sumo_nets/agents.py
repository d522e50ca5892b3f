"""One agent's life: its route, reward (eq. 6.7), mood, outcome and episode record."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sumo_nets.config import DriveConfig
from sumo_nets.emotion import Mood


@dataclass
class AgentRecord:
    """Book-keeping for one agent over its life."""

    aid: str
    """Agent id (``possible_agents``)."""
    entry: str
    """Entry edge of its movement."""
    exit: str
    """Exit edge of its movement."""
    route: tuple[str, ...]
    """Edge ids from entry to exit."""
    route_length: float
    """Length of the route (m)."""
    dest_xy: tuple[float, float]
    """Destination point: the end of the exit edge's centre."""
    spawn_step: int
    """Decision at which it was added."""
    irrational: bool
    """Whether emotion-driven noise applies to it."""
    mood: Mood
    """Its SA and emotion."""
    odometer0: float = float("nan")
    """SUMO odometer at departure (NaN until SUMO has inserted the vehicle)."""
    odometer: float = 0.0
    """SUMO odometer at the last decision (m)."""
    last_action: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """The action applied at the last decision, after noise and clipping."""
    last_view: np.ndarray | None = None
    """Its last observation with the nbr_sa features behind it, for when it is gone."""
    on_route: bool = True
    """Whether its current lane leads on along the route."""
    ret: float = 0.0
    """Return so far."""
    speed_sum: float = 0.0
    """Sum of its speeds over the decisions it drove (m/s)."""
    decisions: int = 0
    """Decisions it drove."""
    emotion_sum: float = 0.0
    """Sum of its emotion over the decisions it drove."""
    emotion_max: float = 0.0
    """Highest emotion so far."""
    speed: float = 0.0
    """Speed at the last decision it drove (m/s)."""
    xy: tuple[float, float] = (0.0, 0.0)
    """Vehicle centre at the last decision (m)."""
    neighbours: list[str] = field(default_factory=list)
    """Agents within the neighbour radius at the last decision it was seen."""
    outcome: str | None = None
    """None while driving; success | crash | off_route | timeout."""
    crash_with: str | None = None
    """Id of the other vehicle of a crash."""
    crash_kind: str | None = None
    """SUMO's collision type of a crash (collision, junction, ...)."""

    def step_reward(self, speed: float, odometer: float, cfg: DriveConfig) -> float:
        """Eq. 6.7 for one decision; also advances SA and emotion of a driving agent."""
        outcome = self.outcome
        if outcome is not None:
            if outcome == "success":
                return cfg.success_reward
            if outcome == "crash":
                return -cfg.crash_penalty
            if outcome == "off_route":
                return -cfg.off_route_penalty
        # runs for every agent at every decision: conditionals pick what max/min would,
        # without the calls
        progress = odometer - self.odometer
        if progress < 0.0:
            progress = 0.0
        self.odometer = odometer
        on = 1.0 if self.on_route else 0.0
        r_speed = speed / cfg.max_speed
        if r_speed > 1.0:
            r_speed = 1.0
        r_speed *= on
        self.speed = speed
        mood = self.mood
        mood.update(r_speed)
        emotion = mood.emotion
        self.speed_sum += speed
        self.decisions += 1
        self.emotion_sum += emotion
        if emotion > self.emotion_max:
            self.emotion_max = emotion
        return cfg.speed_coef * r_speed + cfg.distance_coef * progress * on

    def info(self, noise: dict) -> dict:
        """The per-agent part of ``infos[aid]`` (the env adds the fields it computes)."""
        return {"outcome": self.outcome, "crash_with": self.crash_with, "sa": self.mood.sa,
                "emotion": self.mood.emotion, "speed": self.speed,
                "irrational": self.irrational, "noise": noise,
                "x": self.xy[0], "y": self.xy[1], "neighbours": list(self.neighbours),
                "entry": self.entry, "exit": self.exit}

    def record(self, end_step: int) -> dict:
        """The agent's episodes.csv row (without the env-episode index)."""
        n = max(self.decisions, 1)
        driven = 0.0 if math.isnan(self.odometer0) else self.odometer - self.odometer0
        return {"agent": self.aid, "spawn_step": self.spawn_step, "end_step": end_step,
                "outcome": self.outcome, "return": round(self.ret, 6),
                "distance_m": round(driven, 3),
                "mean_speed_kmh": round(3.6 * self.speed_sum / n, 4),
                "irrational": int(self.irrational),
                "mean_emotion": round(self.emotion_sum / n, 6),
                "max_emotion": round(self.emotion_max, 6), "entry": self.entry,
                "exit": self.exit, "end_x": round(self.xy[0], 3), "end_y": round(self.xy[1], 3),
                "crash_with": self.crash_with or "", "crash_kind": self.crash_kind or ""}
