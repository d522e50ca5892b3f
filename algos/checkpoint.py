"""Atomic training checkpoints: ``checkpoints/latest.pt``, ``best.pt`` (navigation) and
snapshots (driving).

A checkpoint holds the model, optimiser(s), counters, the config, every RNG state the
learner owns and the records' marks (``records``: what the run directory held, see
`reports.records.RunDir.marks`); it is written with `reports.records.atomic_write`, so a
reader (or a crash) never sees half a file.

The module holds `save_checkpoint`, `load_checkpoint`, `rng_states` / `set_rng_states`
and `CheckpointError`.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from reports.records import atomic_write


class CheckpointError(ValueError):
    """A checkpoint that is missing or unreadable (a user-fixable problem)."""


def rng_states(generator: torch.Generator | None = None) -> dict[str, Any]:
    """The CPU, numpy and Python RNG states, `generator`'s, and the CUDA devices' when a
    GPU is in use (a learner on cuda draws its dropout masks and noise there)."""
    state = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),
             "python": random.getstate()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    if generator is not None:
        state["generator"] = generator.get_state()
    return state


def set_rng_states(state: dict[str, Any], generator: torch.Generator | None = None) -> None:
    """Restore what `rng_states` saved; a CUDA state is restored where a GPU is present (a
    run resumed on a machine without one continues on the CPU streams only)."""
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    if generator is not None and "generator" in state:
        generator.set_state(state["generator"])


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """torch.save through `atomic_write`: a crash leaves the previous checkpoint whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: torch.save(payload, tmp))


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means corrupt
        raise CheckpointError(f"checkpoint {path} is corrupt: {exc}") from None
    if not isinstance(payload, dict) or "model" not in payload or "counters" not in payload:
        raise CheckpointError(f"checkpoint {path} is corrupt: no model or counters")
    return payload
