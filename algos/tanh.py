"""tanh through numpy's vectorised kernel on the CPU, with torch's derivatives.

torch's CPU tanh of this build (MKL's vector maths) is slow on the AMD CPU this toolkit
is measured on: 390–520 µs for 512 × 256 floats on one thread, against 29–47 µs for
numpy's and 42–71 µs for torch's own sigmoid (2026-12-24, timed by hand; exp, log and sin
took 1.9–3.3× numpy's time, tanh 13×). The policy and value MLPs of the driving PPO spent about a
sixth of a learner update in it (torch's profiler).
`tanh` computes the value with numpy and the derivatives with torch's fused
``tanh_backward`` (itself differentiable, so second-order gradients, as SAVN's
meta-gradient takes, are exact), autograd's forward mode too. Inside ``torch.func``'s
transforms (CoPO takes a forward-mode product through the actor) it is torch's own tanh,
which nests them all. numpy's tanh agrees with torch's to a few units in the last place.
The result is contiguous whatever the input's layout; numpy's kernel runs on one thread.

bfloat16 tensors (autocast's) are computed in float32 and rounded (torch's bfloat16 tanh
is as slow). Elsewhere it is ``torch.tanh``: on other devices, for half, and for tensors
below `MIN_NUMEL` elements, where the Python cost of the custom function outweighs the
kernel (a rollout step's batch of a few dozen agents).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

MIN_NUMEL = 4096
"""Fewer elements than this: ``torch.tanh`` (the custom function's overhead, ~10 µs, is
about what numpy saves on 4,096 floats)."""
_NUMPY_DTYPES = (torch.float32, torch.float64, torch.bfloat16)


def _numpy_tanh(x: Tensor) -> Tensor:
    if x.dtype == torch.bfloat16:  # numpy has no bfloat16: computed in float32, rounded
        return _numpy_tanh(x.float()).to(torch.bfloat16)
    # into torch's own (64-byte aligned) memory: products on numpy's buffers ran slower
    out = torch.empty(x.shape, dtype=x.dtype)
    np.tanh(x.detach().resolve_neg().numpy(), out=out.numpy())
    return out


class _Tanh(torch.autograd.Function):
    @staticmethod
    def forward(x):
        return _numpy_tanh(x)

    @staticmethod
    def setup_context(ctx, inputs, output):
        ctx.save_for_backward(output)
        ctx.save_for_forward(inputs[0])

    @staticmethod
    def backward(ctx, grad):
        (y,) = ctx.saved_tensors
        return torch.ops.aten.tanh_backward(grad, y)

    @staticmethod
    def jvp(ctx, tangent):  # autograd's forward mode (dual tensors)
        (x,) = ctx.saved_tensors
        return torch.ops.aten.tanh_backward(tangent, torch.tanh(x))


_WRAPPED = getattr(getattr(torch._C, "_functorch", None), "is_functorch_wrapped_tensor", None)


def _transformed(x: Tensor) -> bool:
    """Whether `x` is inside a ``torch.func`` transform (vmap, grad, jvp, ...), where
    torch's own tanh keeps every nesting of them right (a custom function's forward-mode
    rule does not nest: forward over forward came out zero). Without the check torch
    offers (it is private), every tensor counts as transformed: torch's tanh, slower."""
    return _WRAPPED is None or bool(_WRAPPED(x))


def uses_numpy(x: Tensor) -> bool:
    """Whether `tanh` computes `x`'s value with numpy (CPU, float32/64 or bfloat16, large
    enough)."""
    return (x.device.type == "cpu" and x.dtype in _NUMPY_DTYPES
            and x.numel() >= MIN_NUMEL and not _transformed(x))


def tanh(x: Tensor) -> Tensor:
    """tanh(x), as ``torch.tanh``; see the module docstring."""
    if not uses_numpy(x):
        return torch.tanh(x)
    return _Tanh.apply(x)


class Tanh(nn.Module):
    """``nn.Tanh`` through `tanh` (no parameters: a state dict is the same)."""

    def forward(self, x: Tensor) -> Tensor:
        return tanh(x)
