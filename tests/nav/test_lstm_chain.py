"""The chained LSTM steps give autograd's gradients of `nn.LSTMCell`."""

import numpy as np
import pytest
import torch

from algos.nav.acting import Agent
from algos.nav.config import A3CParams
from algos.nav.lstm_chain import Chain
from algos.nav.model import NavNet


def _grads(model, chain, features, targets, resets, weights, precision=None):
    """Gradients of every parameter and of the features for a loss over the steps' h
    (c only through the recurrence: the last step's c gets no gradient); `precision`: an
    autocast dtype for the forward."""
    model.zero_grad(set_to_none=True)
    features = features.clone().requires_grad_()
    n = features.shape[1]
    h, c = model.initial_state(n)
    prev = torch.full((n,), 6, dtype=torch.long)
    loss = 0
    with torch.autocast("cpu", dtype=precision or torch.bfloat16, enabled=precision is not None):
        for t in range(features.shape[0]):
            keep = (~resets[t]).float().unsqueeze(1)
            h, c = h * keep, c * keep
            h, c = model.step(features[t], targets[t], prev, h, c, None, None, None, chain)
            assert h.dtype == c.dtype == torch.float32
            loss = loss + (h * weights[t]).sum()
            prev = torch.full((n,), t % 6, dtype=torch.long)
    loss.backward()
    out = {name: p.grad.clone() for name, p in model.named_parameters() if p.grad is not None}
    out["features"] = features.grad
    return out


@pytest.mark.parametrize("method,shape", [("a3c", (16,)), ("a3c", (8, 2, 2)),
                                          ("a3c-graph", (8, 2, 2))])
def test_chained_steps_give_the_gradients_of_the_lstm_cell(method, shape):
    """Also with the graph branch, whose input columns follow the target's and the
    previous action's (the per-step columns are not one block)."""
    torch.manual_seed(0)
    prior = None
    if method == "a3c-graph":
        adjacency = (np.random.default_rng(0).random((6, 6, 3)) < 0.4).astype(np.float32)
        prior = (adjacency, [0, 3, 7, 11, 20, 30])
    model = NavNet(method, prior, shape)
    T, n = 7, 5
    features = torch.randn(T, n, *shape)
    targets = torch.randint(0, 40, (T, n))
    resets = torch.zeros(T, n, dtype=torch.bool)
    resets[3, 1] = resets[5, 4] = True  # episodes start inside the chain
    weights = torch.randn(T, n, 512)
    plain = _grads(model, None, features, targets, resets, weights)
    chain = Chain()
    chained = _grads(model, chain, features, targets, resets, weights)
    assert len(chain.inputs) == T and chain.tables is not None  # the chain took the steps
    assert set(chained) == set(plain) and "lstm.weight_ih" in plain
    for name, g in plain.items():
        # float sums in another order: rounding of the gradients' scale, no more
        torch.testing.assert_close(chained[name], g, rtol=1e-4, atol=1e-5, msg=name)


def test_a_training_agent_chains_its_steps_and_starts_a_chain_at_each_cut():
    torch.manual_seed(0)
    model = NavNet("a3c", None, (16,))
    agent = Agent(model, 3, A3CParams(), train=True)
    first = agent.chain
    for _ in range(4):
        agent.step(torch.randn(3, 16), torch.zeros(3, dtype=torch.long),
                   torch.zeros(3, dtype=torch.bool))
    assert len(first.inputs) == 4
    agent.detach()
    assert agent.chain is not first and not agent.chain.inputs
    with torch.no_grad():  # evaluation: the plain cell, nothing recorded
        agent.step(torch.randn(3, 16), torch.zeros(3, dtype=torch.long),
                   torch.zeros(3, dtype=torch.bool))
    assert not agent.chain.inputs


@pytest.mark.parametrize("method", ["a3c", "a3c-graph"])
def test_chained_steps_under_bf16_autocast_follow_the_float32_gradients(method):
    """`--precision bf16`: the chain multiplies in bfloat16 (as autocast's plain cell
    does) and returns float32 gradients close to float32's, and the plain cell under
    autocast agrees with it as closely."""
    torch.manual_seed(1)
    prior = None
    if method == "a3c-graph":
        adjacency = (np.random.default_rng(0).random((6, 6, 3)) < 0.4).astype(np.float32)
        prior = (adjacency, [0, 3, 7, 11, 20, 30])
    model = NavNet(method, prior, (8, 2, 2))
    T, n = 6, 8
    args = (torch.randn(T, n, 8, 2, 2), torch.randint(0, 40, (T, n)),
            torch.zeros(T, n, dtype=torch.bool), torch.randn(T, n, 512))
    exact = _grads(model, None, *args)
    chain = Chain()
    low = _grads(model, chain, *args, precision=torch.bfloat16)
    assert len(chain.inputs) == T and chain.low == torch.bfloat16
    # the two gate weights, cast to bfloat16 once for the whole chain
    assert [w.dtype for _, w in chain._casts.values()] == [torch.bfloat16] * 2
    plain_low = _grads(model, None, *args, precision=torch.bfloat16)
    assert set(low) == set(exact) == set(plain_low)
    for name, g in exact.items():
        assert low[name].dtype == g.dtype, name
        for other in (low[name], plain_low[name]):
            cos = torch.nn.functional.cosine_similarity(other.flatten(), g.flatten(), dim=0)
            assert cos > 0.995, name
        # the chain is no further from float32 than autocast's own cell, give or take
        err, err_plain = (low[name] - g).norm(), (plain_low[name] - g).norm()
        assert err <= 2 * err_plain + 1e-6 * g.norm(), name
