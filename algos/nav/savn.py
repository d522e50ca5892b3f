"""SAVN parts (Wortsman et al. 2019) for the thesis's adaptation rule (eq 4.1), batched.

The inner step adapts θ_total = {θ, θ_π} with a learned loss L_Adapt(·; φ):
θ' = θ − α ∇_θ L_Adapt (first line of eq 4.1). The outer step back-propagates the policy
loss at θ' into θ (second order, through ∇_θ L_Adapt) and into φ (third line).

Batched form (`Deltas`): each env's adapted weights are the shared weights plus its own
inner-step updates. For a linear map y = x W + b used on the window's steps s, the
update is ΔW = −α Σ_s x_sᵀ g_s and Δb = −α Σ_s g_s with g_s = ∂L_Adapt/∂y_s: a sum of
outer products of vectors the forward pass already has. So the adapted map is
y' = x W + b + x ΔW + Δb, kept per env either as the factors of ΔW (rank ≤ inner steps ×
window, for the big maps: the LSTM, the visual and goal layers) or dense (small maps, and
the 1×1 convolution, which sees every cell of a feature map). This is exact, not an
approximation: `tests/nav/test_methods_parts.py` checks it against `inner_step` on the
dense parameters with `torch.func.functional_call`, one env at a time.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
import torch.nn.functional as F
from torch import Tensor, nn


class LearnedLoss(nn.Module):
    """L_Adapt(φ) of the SAVN reference: the window's rows [h_t ⊕ π(x_t)] stacked with the
    time steps as the channels of a temporal conv net that runs along the feature axis
    (channels steps → 10 → 1, kernel 2, dilations 1 and 2, causal padding, leaky ReLU after
    both layers), then the L2 norm of its output. The window is always `steps` long (the
    inner step comes every `steps` actions). The reference's TCN has no dropout (its
    dropout argument is 0); its 0.25 dropout is the backbone's (`A3CParams.dropout`)."""

    def __init__(self, hidden: int = 512, n_actions: int = 6, steps: int = 6,
                 channels: tuple[int, ...] = (10, 1), kernel: int = 2):
        super().__init__()
        self.kernel, self.steps, self.width = kernel, steps, hidden + n_actions
        sizes = [steps, *channels]
        self.convs = nn.ModuleList(
            nn.Conv1d(a, b, kernel, dilation=2 ** i)
            for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True))
        )

    def forward(self, hidden_seq: Tensor, probs_seq: Tensor) -> Tensor:
        """hidden_seq (B, steps, hidden), probs_seq (B, steps, n_actions) -> (B,) >= 0;
        one window without the batch axis gives a scalar."""
        x = torch.cat([hidden_seq, probs_seq], dim=-1)
        single = x.ndim == 2
        if single:
            x = x.unsqueeze(0)
        if x.shape[1:] != (self.steps, self.width):
            raise ValueError(f"learned loss needs windows of ({self.steps}, {self.width}), "
                             f"got {tuple(x.shape[1:])}")
        for conv in self.convs:
            x = F.leaky_relu(conv(F.pad(x, ((self.kernel - 1) * conv.dilation[0], 0))))
        out = torch.linalg.vector_norm(x.flatten(1), dim=1)
        return out[0] if single else out


def inner_step(loss: Tensor, params: dict[str, Tensor], adapted: Iterable[str], lr: float,
               create_graph: bool) -> dict[str, Tensor]:
    """One SGD step θ' = θ − lr ∇_θ loss on the ``adapted`` names (eq 4.1, first line), on
    dense parameters (one env; the reference `Deltas` is checked against).

    Other entries are passed through as the same tensor objects. With create_graph=True the
    gradient itself is differentiable, so θ' is a function of θ through ∇_θ loss (the
    second-order MAML term) and of the learned loss's parameters φ; with False only the
    identity path θ' ← θ remains (first-order MAML) and φ gets no meta-gradient.
    Parameters the loss does not use get a zero gradient (they stay as they are).
    """
    names = list(adapted)
    missing = [n for n in names if n not in params]
    if missing:
        raise KeyError(f"adapted names not in params: {missing[:3]}")
    grads = torch.autograd.grad(loss, [params[n] for n in names], create_graph=create_graph,
                                allow_unused=True)
    out = dict(params)
    for name, grad in zip(names, grads, strict=True):
        if grad is not None:
            out[name] = params[name] - lr * grad
    return out


def adapted_names(model: nn.Module, exclude_prefixes: tuple[str, ...]) -> list[str]:
    """Trainable parameter names the inner loop adapts: all but those starting with a prefix.

    Plain string prefixes, as SAVN's ``ll_`` / ``critic`` (include the dot, e.g.
    ``"critic."``, to match one submodule exactly).
    """
    return [name for name, p in model.named_parameters()
            if p.requires_grad and not name.startswith(tuple(exclude_prefixes))]


class Deltas:
    """The inner-step updates of E envs for every adapted map (see the module docstring).

    Each env has `steps` slots, one per inner step of its episode; slot k of a map holds
    that step's update for every env (low-rank factors A_k (E, in, w), B_k (E, w, out), or
    a dense ΔW_k, and Δb_k), and `alive` (E, steps) says which slots belong to the env's
    current episode. `apply(name, x, y)` adds row e's live updates to the shared map's
    output y = x W + b. A new episode only clears its `alive` row, and an inner step
    replaces one slot's rows: no per-step copy of every env's updates, which made the
    second-order graph a chain of full-size copies. Tensors are replaced, never written
    in place, so the graph of a second-order step survives. `recording` (a dict) collects
    each map's (input, output) pairs for `update`.
    """

    def __init__(self, maps: dict[str, tuple[int, int, bool]], n: int, steps: int,
                 window: int, device=None, dtype=torch.float32, *, _empty: bool = False):
        """maps: name -> (in, out, has_bias); steps: inner steps per episode; window: the
        steps one inner step adapts on (the rank of a low-rank slot)."""
        self.maps, self.n, self.steps, self.window = maps, n, steps, window
        self.recording: dict[str, list] | None = None
        self._fused: dict[str, dict[str, Tensor]] = {}
        self._live: tuple[int, ...] | None = None
        self.dense: dict[str, bool] = {}
        self.t: dict[str, list[dict[str, Tensor]]] = {}
        self.alive = torch.zeros(n, steps, device=device, dtype=dtype)
        if _empty:
            return

        def z(*shape):
            return torch.zeros(*shape, device=device, dtype=dtype)

        for name, (d_in, d_out, bias) in maps.items():
            # a per-cell map (the 1×1 conv) gets rank-(cells × window) updates: dense
            self.dense[name] = d_in * d_out <= window * (d_in + d_out) or name == "visual_conv"
            slots = []
            for _ in range(steps):
                t = ({"D": z(n, d_in, d_out)} if self.dense[name]
                     else {"A": z(n, d_in, window), "B": z(n, window, d_out)})
                if bias:
                    t["b"] = z(n, d_out)
                slots.append(t)
            self.t[name] = slots

    @classmethod
    def for_model(cls, model, n: int, steps: int, window: int,
                  exclude_prefixes: tuple[str, ...]) -> Deltas:
        """Zero updates for the maps whose weights the inner loop adapts (the production
        exclusion: `adapted_names` without `exclude_prefixes`)."""
        adapted = set(adapted_names(model, exclude_prefixes))
        maps = {name: (d_in, d_out, bias is not None)
                for name, (w, bias, d_in, d_out) in model.adapted_maps().items() if w in adapted}
        p = model.actor.weight
        return cls(maps, n, steps, window, p.device, p.dtype)

    # ---- use -----------------------------------------------------------------------
    def apply(self, name: str, x: Tensor, y: Tensor) -> Tensor:
        """y + Σ_k alive_k (x ΔW_k + Δb_k) for each row; x (E, in) or (E, cells, in)."""
        slots = self.t.get(name)
        if not slots:  # not adapted, or no inner steps at all (savn_steps 0)
            return y
        ks = self.live_slots()
        if ks:
            cells = x.ndim == 3
            f = self._fuse(name, ks)
            if "D" in f:
                corr = x @ f["D"] if cells else _RowTimes.apply(x, f["D"])
            else:  # alive weighs the rank axis: a reset changes no factor
                live = self.alive[:, list(ks)].to(y.dtype).repeat_interleave(self.window, 1)
                if cells:
                    corr = ((x @ f["A"]) * live.unsqueeze(1)) @ f["B"]
                else:
                    corr = _RowTimes.apply(_RowTimes.apply(x, f["A"]) * live, f["B"])
            if "b" in f:
                corr = corr + (f["b"].unsqueeze(1) if cells else f["b"])
            out = y + corr
        else:  # no env has an update yet: the shared map alone
            out = y
        if self.recording is not None:
            self.recording.setdefault(name, []).append((x, out))
        return out

    def live_slots(self) -> tuple[int, ...]:
        """The slots some env's current episode has written (the others add nothing to
        any row, so `apply` leaves them out: early in episodes most slots are empty)."""
        if self._live is None:
            self._live = tuple((self.alive != 0).any(0).nonzero().flatten().tolist())
        return self._live

    def _fuse(self, name: str, ks: tuple[int, ...]) -> dict[str, Tensor]:
        """The live slots `ks` of map `name` as one update, so `apply` takes one product
        per map instead of one per slot: the low-rank factors concatenated along the rank
        (alive is applied on that axis in `apply`), the dense ΔW and the Δb summed with
        their alive weights. The factors are kept until a slot changes (`write`,
        `detach`) or the live slots do, the alive-weighted sums also until `reset`: every
        change of `t` or `alive` must clear what depends on it in `_fused`, or steps
        would use a stale update. Gradients flow through it."""
        slots, f, live = self.t[name], self._fused.setdefault(name, {}), self.alive
        if "D" in slots[0]:
            if "D" not in f:
                f["D"] = sum(slots[k]["D"] * live[:, k].view(-1, 1, 1) for k in ks)
        elif f.get("slots") != ks:
            f["A"] = torch.cat([slots[k]["A"] for k in ks], dim=2)
            f["B"] = torch.cat([slots[k]["B"] for k in ks], dim=1)
            f["slots"] = ks
        if "b" in slots[0] and "b" not in f:
            f["b"] = sum(slots[k]["b"] * live[:, k].view(-1, 1) for k in ks)
        return f

    def weight_delta(self, name: str) -> Tensor:
        """ΔW of every env (E, in, out), materialised (for checks)."""
        out = 0
        for k, t in enumerate(self.t[name]):
            d = t["D"] if "D" in t else t["A"] @ t["B"]
            out = out + d * self.alive[:, k].view(-1, 1, 1)
        return out

    # ---- rows ------------------------------------------------------------------------
    def rows(self, index: Tensor) -> Deltas:
        """The updates of the envs `index` (a new object; gradients flow back)."""
        out = Deltas(self.maps, len(index), self.steps, self.window, _empty=True)
        out.dense = self.dense
        out.t = {m: [{k: v.index_select(0, index) for k, v in t.items()} for t in slots]
                 for m, slots in self.t.items()}
        out.alive = self.alive.index_select(0, index)
        return out

    def reset(self, mask: Tensor) -> None:
        """A new episode starts where `mask`: its updates no longer apply."""
        if bool(mask.any()):
            self.alive = self.alive * (~mask).to(self.alive.dtype).unsqueeze(1)
            # the factors do not depend on alive (but on the live slots, checked when
            # used); the alive-weighted sums do
            self._fused = {m: {k: v for k, v in f.items() if k in ("A", "B", "slots")}
                           for m, f in self._fused.items()}
            self._live = None

    def detach(self) -> None:
        self.t = {m: [{k: v.detach() for k, v in t.items()} for t in slots]
                  for m, slots in self.t.items()}
        self._fused = {}

    # ---- the inner step ----------------------------------------------------------------
    def update(self, loss: Tensor, lr: float, create_graph: bool,
               recording: dict[str, list] | None = None,
               rows: Tensor | None = None) -> dict[str, dict]:
        """One inner SGD step on `loss` over the maps' recorded window (w pairs each): the
        new slot of each map, ΔW = −lr Σ_s x_sᵀ g_s (as factors X = [x_s], G = [−lr g_s]
        or dense) and Δb = −lr Σ_s g_s, g_s = ∂loss/∂y_s. For `write`.

        `recording`: the window's (input, output) pairs of each map (None: this object's
        own, which it then forgets); `rows`: the rows of those tensors the step is for
        (None: all), when the pairs were recorded on more envs than take the step (the
        acting steps of every env, `acting.Agent`): the gradient is taken with respect to
        the whole outputs, then the rows are read from it."""
        rec = self.recording if recording is None else recording
        if recording is None:
            self.recording = None
        names = [m for m in self.t if rec.get(m)]
        outs = [y for m in names for _, y in rec[m]]
        grads = torch.autograd.grad(loss, outs, create_graph=create_graph, allow_unused=True)

        def pick(v: Tensor) -> Tensor:
            return v if rows is None else v.index_select(0, rows)

        new, i = {}, 0
        for m in names:
            pairs = rec[m]
            xs = [pick(x) for x, _ in pairs]
            gs = [pick(torch.zeros_like(y) if g is None else g)
                  for (_, y), g in zip(pairs, grads[i:i + len(pairs)], strict=True)]
            i += len(pairs)
            if len(xs) != self.window:
                raise ValueError(f"an inner step adapts on {self.window} steps, got {len(xs)}")
            slot = {}
            if "D" in self.t[m][0]:
                slot["D"] = -lr * sum(x.transpose(-1, -2) @ g if x.ndim == 3
                                      else x.unsqueeze(2) * g.unsqueeze(1)
                                      for x, g in zip(xs, gs, strict=True))
            else:
                slot["A"] = torch.stack(xs, dim=2)  # (E, in, w)
                slot["B"] = -lr * torch.stack(gs, dim=1)  # (E, w, out)
            if "b" in self.t[m][0]:
                slot["b"] = -lr * sum(g.sum(1) if g.ndim == 3 else g for g in gs)
            new[m] = slot
        return new

    def write(self, index: Tensor, slot: Tensor, new: dict[str, dict]) -> None:
        """Rows `index` take the inner step `new` (from `update`) into their slot `slot`."""
        for k in torch.unique(slot).tolist():
            sel = (slot == k).nonzero().squeeze(1)
            rows = index[sel]
            for m, parts in new.items():
                t = self.t[m][k]
                self.t[m][k] = {p: t[p].index_copy(0, rows, parts[p][sel].to(t[p].dtype))
                                for p in t}
            live = torch.zeros_like(self.alive)
            live[rows, k] = 1
            self.alive = torch.maximum(self.alive, live)
        self._fused, self._live = {}, None


class _RowTimes(torch.autograd.Function):
    """v (E, k) times M (E, k, n), row e by matrix e: (E, n). As a batched product of
    one-row matrices, but the gradient of M, an outer product per row, is a broadcast
    product: autograd's batched product with an inner dimension of one was several times
    slower here, and it runs for every adapted map at every step. The backward is made of
    differentiable operations, so second-order gradients flow through it."""

    @staticmethod
    def forward(ctx, v: Tensor, M: Tensor) -> Tensor:
        out = torch.bmm(v.unsqueeze(1), M).squeeze(1)
        # under autocast the product ran in its own dtype: the backward casts to it, so
        # that the casts stay in the graph of a second-order gradient
        ctx.save_for_backward(v, M)
        ctx.dtype = out.dtype
        return out

    @staticmethod
    def backward(ctx, g: Tensor):
        v, M = (t.to(ctx.dtype) for t in ctx.saved_tensors)
        g = g.to(ctx.dtype)
        need_v, need_m = ctx.needs_input_grad
        gv = torch.bmm(g.unsqueeze(1), M.transpose(1, 2)).squeeze(1) if need_v else None
        gm = v.unsqueeze(2) * g.unsqueeze(1) if need_m else None
        return gv, gm
