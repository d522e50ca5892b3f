"""RNG states in checkpoints: a resumed run continues every stream it drew from."""

from __future__ import annotations

import random

import numpy as np
import torch

from algos import checkpoint
from algos.checkpoint import rng_states, set_rng_states


def test_rng_states_round_trip_continues_every_stream():
    gen = torch.Generator().manual_seed(3)
    torch.manual_seed(1), np.random.seed(2), random.seed(4)
    state = rng_states(gen)
    first = (torch.rand(3), np.random.rand(3), random.random(), torch.rand(3, generator=gen))
    torch.manual_seed(9), np.random.seed(9), random.seed(9), gen.manual_seed(9)
    set_rng_states(state, gen)
    again = (torch.rand(3), np.random.rand(3), random.random(), torch.rand(3, generator=gen))
    assert torch.equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    assert first[2] == again[2] and torch.equal(first[3], again[3])


def test_the_cuda_streams_are_saved_and_restored_where_a_gpu_is_in_use(monkeypatch):
    """On a GPU learner the dropout masks and ForeSI's noise come from the CUDA RNG: its
    state is saved beside the CPU's and restored on resume (faked here: no GPU in CI);
    without a GPU nothing CUDA is saved, and a saved CUDA state is skipped on a CPU-only
    machine instead of failing the resume."""
    cuda = checkpoint.torch.cuda
    device_state = {"state": [torch.tensor([1, 2, 3], dtype=torch.uint8)]}
    monkeypatch.setattr(cuda, "is_available", lambda: True)
    monkeypatch.setattr(cuda, "is_initialized", lambda: True)
    monkeypatch.setattr(cuda, "get_rng_state_all", lambda: list(device_state["state"]))
    monkeypatch.setattr(cuda, "set_rng_state_all",
                        lambda states: device_state.update(state=list(states)))
    saved = rng_states()
    assert [t.tolist() for t in saved["cuda"]] == [[1, 2, 3]]
    device_state["state"] = [torch.tensor([7], dtype=torch.uint8)]
    set_rng_states(saved)
    assert [t.tolist() for t in device_state["state"]] == [[1, 2, 3]]
    monkeypatch.setattr(cuda, "is_available", lambda: False)
    assert "cuda" not in rng_states()
    set_rng_states(saved)  # a CPU-only machine: the CPU streams only, no error
