"""Each method is the thesis row docs/nav.md maps it to: where the prior graph enters.

Thesis table 4.1: A3C+Graph [119] puts the (fixed) graph into the state, so policy and
critic both read it; A3C+Graph+GVE and A3C+Graph+MAML+GVE feed the graph to the critic
only (eq. 4.5: V = W1·Q + W2·h, the LSTM sees the view and the target alone; the thesis'
A3C is "the overall framework" without GVE and adaptation); every other row has no graph.
Checked by what the outputs depend on: two networks with the same weights and two
different priors act and value the same episode.
"""

import numpy as np
import pytest
import torch

from algos.nav.model import METHODS, NavNet

GRAPH_IN_STATE = {"a3c-graph"}  # A3C+Graph [119] (scene priors)
GRAPH_IN_CRITIC = {"gve", "savn-gve"}  # A3C+Graph+GVE, A3C+Graph+MAML+GVE
N_NODES, CHANNELS, T = 12, 5, 7


def prior(seed):
    """A random co-location prior: 4 symmetric room channels and the identity channel."""
    rng = np.random.default_rng(seed)
    A = (rng.random((N_NODES, N_NODES, CHANNELS)) < 0.3).astype(np.float32)
    A = np.maximum(A, A.transpose(1, 0, 2))
    A[:, :, -1] = np.eye(N_NODES)
    return A, list(range(N_NODES))


def act_and_value(method, graph):
    """Action probabilities and values of one fixed episode, weights from seed 0, stepped
    as the batched agent steps (one env)."""
    torch.manual_seed(0)
    net = NavNet(method, graph).eval()
    g = torch.Generator().manual_seed(1)
    feats = torch.randn(T, 512, generator=g).relu()
    target = torch.full((T,), 3, dtype=torch.long)
    prev = torch.randint(0, 7, (T,), generator=g)
    with torch.no_grad():
        h, c = net.initial_state(1)
        hs = []
        for t in range(T):
            h, c = net.step(feats[t:t + 1], target[t:t + 1], prev[t:t + 1], h, c)
            hs.append(h)
        H = torch.cat(hs)
        sub = torch.randn(T, 512, generator=g) if "foresi" in net.parts else None
        probs = torch.softmax(net.logits(H, sub), dim=1)
        if "foresi" in net.parts:  # its critic attends over the episode (eqs 5.3-5.4)
            values = net.attention.forward_all(H)[0]
        else:
            values = net.values(H, feats)
    params = {k: v.clone() for k, v in net.named_parameters()}
    return probs, values, params


@pytest.mark.parametrize("method", [m for m in METHODS if m != "random"])
def test_the_prior_graph_enters_where_the_method_row_says(method):
    p1, v1, w1 = act_and_value(method, prior(0))
    p2, v2, w2 = act_and_value(method, prior(1))
    assert all(torch.equal(w1[k], w2[k]) for k in w1)  # the same weights: only the graph differs
    policy_reads_graph = not torch.allclose(p1, p2, atol=1e-6)
    critic_reads_graph = not torch.allclose(v1, v2, atol=1e-6)
    assert policy_reads_graph == (method in GRAPH_IN_STATE), (p1 - p2).abs().max()
    assert critic_reads_graph == (method in GRAPH_IN_STATE | GRAPH_IN_CRITIC), \
        (v1 - v2).abs().max()


def test_methods_that_read_the_graph_refuse_to_run_without_one():
    for method in GRAPH_IN_STATE | GRAPH_IN_CRITIC:
        with pytest.raises(ValueError, match="needs the prior"):
            NavNet(method, None)
