"""Atomic training checkpoints: ``checkpoints/latest.pt`` and ``checkpoints/best.pt``.

A checkpoint holds the model, optimiser(s), counters, the config and every RNG state
the learner owns; it is written to a temp file in the same folder and renamed, so a
reader (or a crash) never sees half a file.
"""

from __future__ import annotations

import os
import random
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch


class CheckpointError(ValueError):
    """A checkpoint that is missing or unreadable (a user-fixable problem)."""


def rng_states(generator: torch.Generator | None = None) -> dict[str, Any]:
    state = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),
             "python": random.getstate()}
    if generator is not None:
        state["generator"] = generator.get_state()
    return state


def set_rng_states(state: dict[str, Any], generator: torch.Generator | None = None) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if generator is not None and "generator" in state:
        generator.set_state(state["generator"])


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """torch.save via a temp file + rename (atomic on POSIX)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save(payload, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
