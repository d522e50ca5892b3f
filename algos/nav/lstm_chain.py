"""LSTM cell steps whose weight gradients are taken once per chain of steps, not per step.

In a rollout the cell runs once per step on the batch of a process's envs (32 rows). Through
`nn.LSTMCell`, autograd's backward of every step takes two weight-gradient products whose
inner dimension is those 32 rows, and adds each into a full-size gradient of the 2048 × 1034
gate weights: small, slow products and much memory traffic. A `Chain` records its steps
instead; each step's backward computes only what the recurrence needs (the gate gradients,
and from them the gradients of its input, h and c), and the chain's first step, whose
backward runs last (every later step depends on it), takes the weight and bias gradients
of all steps at once: Gᵀ X and Gᵀ H over the T · n rows. The sums are the same; the order
of the float additions is not, so the gradients agree with autograd's to rounding.

A chain holds the steps of one recurrence from a state without gradient (a rollout after
the truncated-BPTT cut, a replay from its snapshot); an episode reset inside it (h times
a mask) keeps it one chain. A backward of a loss that does not reach the chain's first
step would leave the weights without gradient, so only `acting.Agent` makes chains.

Under autocast (`--precision bf16`) the chain's products run in the autocast dtype, as
autocast would run them (inputs and weights cast, float32 accumulation, the product
rounded to the low dtype), the weights cast once per chain; the gates' nonlinearities,
the cell state and the gradients it returns are float32.
"""

from __future__ import annotations

import torch
from torch import Tensor

from algos.tanh import tanh


class Chain:
    """The steps of one recurrence (see the module docstring)."""

    def __init__(self):
        self.inputs: list[Tensor] = []
        self.states: list[Tensor] = []
        self.gate_grads: Tensor | None = None
        """[steps, n, 4H]: each step's backward writes its gate gradients in its row (the
        first backward is the last step's, which sizes it), so that the weight gradients
        multiply them without first concatenating them (a copy of them all)."""
        self.has_grad: list[bool] = []
        self.tables: tuple[Tensor, ...] | None = None
        """What the model computes once per chain (`NavNet`: the gates' share of every
        target and previous action, and the input columns of the rest)."""
        self.low: torch.dtype | None = None
        """The products' dtype under autocast (None: the inputs' own)."""
        self._casts: dict[int, tuple[Tensor, Tensor]] = {}

    @staticmethod
    def active(x: Tensor) -> bool:
        """Whether a step on `x` would be chained (in autograd)."""
        return torch.is_grad_enabled()

    def cast(self, w: Tensor) -> Tensor:
        """`w` in the products' dtype, cast once per chain (the weights do not change
        within one)."""
        if self.low is None or w.dtype == self.low:
            return w
        key = id(w)
        if key not in self._casts or self._casts[key][0] is not w:
            self._casts[key] = (w, w.detach().to(self.low))
        return self._casts[key][1]

    def mm(self, a: Tensor, b: Tensor) -> Tensor:
        """a @ b in the products' dtype, as float32."""
        if self.low is None:
            return a @ b
        return (a.to(self.low) @ b.to(self.low)).float()

    def step(self, x: Tensor, extra: Tensor, h: Tensor, c: Tensor, w_x: Tensor, w_hh: Tensor,
             b_ih: Tensor, b_hh: Tensor) -> tuple[Tensor, Tensor]:
        """(h, c) after one LSTM step whose gates are x w_xᵀ + extra + h w_hhᵀ + b_ih + b_hh
        (`extra`: the share of inputs the caller multiplied once per chain)."""
        device = x.device.type
        self.low = torch.get_autocast_dtype(device) if torch.is_autocast_enabled(device) \
            else None
        with torch.autocast(device, enabled=False):  # the step casts its products itself
            return _Step.apply(x, extra, h, c, w_x, w_hh, b_ih, b_hh, self)


class _Step(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, extra, h, c, w_x, w_hh, b_ih, b_hh, chain: Chain):
        if chain.low is None:
            gates = torch.addmm(torch.addmm(extra + b_ih + b_hh, x, w_x.t()), h, w_hh.t())
        else:
            gates = chain.mm(x, chain.cast(w_x).t()) + chain.mm(h, chain.cast(w_hh).t()) \
                + (extra.float() + b_ih + b_hh)
        i, f, g, o = gates.chunk(4, 1)  # torch's gate order
        i, f, g, o = i.sigmoid(), f.sigmoid(), tanh(g), o.sigmoid()
        c_new = f * c + i * g
        tanh_c = tanh(c_new)
        ctx.save_for_backward(c, i, f, g, o, tanh_c, w_x, w_hh)
        ctx.set_materialize_grads(False)  # an output without gradient arrives as None
        ctx.chain, ctx.index, ctx.x_dtype = chain, len(chain.inputs), x.dtype
        ctx.extra_dtype = extra.dtype
        chain.inputs.append(x.detach())
        chain.states.append(h.detach())
        chain.has_grad.append(False)
        return o * tanh_c, c_new

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, dh, dc):
        c, i, f, g, o, tanh_c, w_x, w_hh = ctx.saved_tensors
        dh = torch.zeros_like(c) if dh is None else dh
        dct = dh * o * (1 - tanh_c * tanh_c)
        if dc is not None:
            dct = dct + dc
        chain = ctx.chain
        if chain.gate_grads is None:
            chain.gate_grads = dct.new_empty(ctx.index + 1, dct.shape[0], 4 * dct.shape[1])
        dgates = chain.gate_grads[ctx.index]
        di, df, dg, do = dgates.chunk(4, 1)  # written in place, torch's gate order
        torch.mul(dct * g * i, 1 - i, out=di)
        torch.mul(dct * c * f, 1 - f, out=df)
        torch.mul(dct * i, 1 - g * g, out=dg)
        torch.mul(dh * tanh_c * o, 1 - o, out=do)
        chain.has_grad[ctx.index] = True
        need = ctx.needs_input_grad
        dx = chain.mm(dgates, chain.cast(w_x)).to(ctx.x_dtype) if need[0] else None
        dh_prev = chain.mm(dgates, chain.cast(w_hh)) if need[2] else None
        dc_prev = dct * f if need[3] else None
        weights = (None,) * 4
        if ctx.index == 0:  # the chain's first step: its backward comes last
            weights = _weight_grads(chain)
        dextra = dgates.to(ctx.extra_dtype) if need[1] else None
        return (dx, dextra, dh_prev, dc_prev, *weights, None)


def _weight_grads(chain: Chain) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Gradients of w_x, w_hh, b_ih and b_hh summed over the chain's steps."""
    grads = chain.gate_grads
    for k in range(len(grads)):
        if not chain.has_grad[k]:  # a step the loss does not reach adds nothing
            grads[k].zero_()
    steps = len(grads)
    grads = grads.flatten(0, 1)
    x = torch.cat(chain.inputs[:steps])
    h = torch.cat(chain.states[:steps])
    bias = grads.sum(0)
    chain.gate_grads, chain.has_grad = None, [False] * len(chain.has_grad)
    return chain.mm(grads.t(), x), chain.mm(grads.t(), h), bias, bias.clone()
