"""Method-specific navigation modules: GVE/PriorGCN graphs, ForeSI parts, SAVN inner loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn
from torch.func import functional_call

from algos.nav.config import A3CParams
from algos.nav.foresi import (
    AttentionCritic,
    SubgoalBuffer,
    SubgoalGenerator,
    SuccessTracker,
    imagine,
    noise_variance,
    select_subgoal,
    train_generator,
)
from algos.nav.graph import GVEHead, PriorGCN, binary_graph, row_normalise
from algos.nav.savn import LearnedLoss, adapted_names, inner_step


def random_prior(n: int = 7, rooms: int = 4, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    A = np.zeros((n, n, rooms + 1), np.uint8)
    for c in range(rooms):
        upper = np.triu(rng.random((n, n)) < 0.3, 1)
        A[:, :, c] = upper | upper.T
    A[:, :, rooms] = np.eye(n, dtype=np.uint8)
    return A


# ---------------------------------------------------------------- graphs (eqs 4.2–4.4)

def test_channel_weights_are_softmax_and_adjacency_is_product():
    torch.manual_seed(0)
    A = random_prior()
    head = GVEHead(A, feat_dim=8, word_dim=6, node_dim=4, out_dim=5, n_maps=2)
    with torch.no_grad():
        head.channel_logits.normal_()  # away from uniform, so the check means something
    w = head.channel_weights()
    assert w.shape == (2, 5)
    torch.testing.assert_close(w.sum(1), torch.ones(2))
    At = torch.as_tensor(A, dtype=torch.float32)
    H1 = sum(w[0, c] * At[:, :, c] for c in range(5))
    H2 = sum(w[1, c] * At[:, :, c] for c in range(5))
    A_new = head.learned_adjacency()
    assert A_new.shape == (7, 7)
    torch.testing.assert_close(A_new, H1 @ H2)
    P = head.propagation()
    torch.testing.assert_close(P.sum(1), torch.ones(7))
    torch.testing.assert_close(P, row_normalise(H1 @ H2 + torch.eye(7)))


def node_embedding_explicit(head: GVEHead, features, node_words):
    """Eq. 4.4 as written, ReLU(P N W_N) with the concatenation N built explicitly: the
    reference the fast ``GVEHead.node_embedding`` must equal."""
    B = features.shape[0]
    gated = torch.sigmoid(head.scores(features)).unsqueeze(2) * features.unsqueeze(1)
    N = torch.cat([gated, node_words.unsqueeze(0).expand(B, -1, -1)], dim=-1)
    W_N = torch.cat([head.W_a.weight, head.W_b.weight], dim=1)  # (node_dim, feat+word)
    return F.relu(head.propagation() @ (N @ W_N.T + head.W_a.bias))


def test_broadcast_split_equals_explicit_concatenation():
    torch.manual_seed(1)
    head = GVEHead(random_prior(), feat_dim=8, word_dim=6, node_dim=4, out_dim=5)
    with torch.no_grad():
        head.channel_logits.normal_()
    f, words = torch.randn(3, 8), torch.randn(7, 6)
    fast = head.node_embedding(f, words)
    assert fast.shape == (3, 7, 4)
    torch.testing.assert_close(fast, node_embedding_explicit(head, f, words))
    assert (fast > 0).any()  # not all clipped by the ReLU: the comparison is not trivial


def test_gve_readout_is_w1_times_q_with_the_same_gradients():
    """The critic's V_gve = W1·Q (eq 4.5), taken without Q (`GVEHead.readout`), equals W1
    applied to the encoder's Q, and so do the gradients of every parameter and of W1."""
    torch.manual_seed(3)
    head = GVEHead(random_prior(n=9), feat_dim=16, word_dim=12, node_dim=8, out_dim=10)
    head.double()
    with torch.no_grad():
        head.channel_logits.normal_()
    f = torch.randn(5, 16, dtype=torch.float64)
    words = torch.randn(9, 12, dtype=torch.float64)
    w1 = torch.randn(1, 10, dtype=torch.float64, requires_grad=True)
    weights = torch.rand(5, dtype=torch.float64)  # a loss that weighs the samples apart

    def grads(v):
        params = [*head.parameters(), w1]
        return v, torch.autograd.grad((weights * v.reshape(-1)).sum(), params)

    v_fast, g_fast = grads(head.readout(f, words, w1))
    v_ref, g_ref = grads(head(f, words) @ w1.t())
    assert v_fast.shape == (5, 1)
    torch.testing.assert_close(v_fast, v_ref)
    for a, b in zip(g_fast, g_ref, strict=True):
        torch.testing.assert_close(a, b)
    assert v_ref.std() > 0  # the samples' values differ: the comparison is not of constants


def test_gve_shapes_finite_and_gradients_reach_channels_and_words(
        assert_gradient_matches_central_differences):
    """d ‖Q‖² / d (channel logits, words) equals the central difference (float64), and the
    logits' gradient sums to 0 over the channels (softmax is invariant to a shift)."""
    torch.manual_seed(2)
    head = GVEHead(random_prior(n=9), feat_dim=16, word_dim=12, node_dim=8, out_dim=10)
    head.double()
    f = torch.randn(4, 16, dtype=torch.float64)
    words = torch.randn(9, 12, dtype=torch.float64, requires_grad=True)
    Q = head(f, words)
    assert Q.shape == (4, 10) and torch.isfinite(Q).all()
    Q.pow(2).sum().backward()
    assert_gradient_matches_central_differences(
        lambda: head(f, words).pow(2).sum(),
        {"channel_logits": head.channel_logits, "words": words},
        [("channel_logits", (0, 1)), ("channel_logits", (1, 4)), ("words", (0, 0)),
         ("words", (5, 7))])
    torch.testing.assert_close(head.channel_logits.grad.sum(1),
                               torch.zeros(2, dtype=torch.float64), rtol=0, atol=1e-12)
    # Batched: each row depends only on its own features.
    torch.testing.assert_close(head(f[1:2], words)[0], Q[1].detach())


def test_prior_gcn_shapes_graph_and_gradients(
        assert_gradient_matches_central_differences):
    torch.manual_seed(3)
    A = random_prior(n=9)
    G = binary_graph(A)
    assert torch.equal(G, G.T) and torch.equal(G.diagonal(), torch.ones(9))
    expected = torch.as_tensor(A[:, :, :4].any(2) | np.eye(9, dtype=bool), dtype=torch.float32)
    assert torch.equal(G, expected)
    gcn = PriorGCN(A, feat_dim=16, word_dim=12, hidden=8, node_out=4, out_dim=6).double()
    assert not any(b.requires_grad for b in gcn.buffers())
    words = torch.randn(9, 12, dtype=torch.float64, requires_grad=True)
    features = torch.randn(5, 16, dtype=torch.float64)

    def objective():
        out = gcn(features, words)
        return out.sum() + 0.1 * out.pow(2).sum()

    out = gcn(features, words)
    assert out.shape == (5, 6) and torch.isfinite(out).all()
    objective().backward()
    # the gradient to the words and the detection scores is the central difference's
    assert_gradient_matches_central_differences(
        objective, {"words": words, "score.weight": gcn.score.weight},
        [("words", (0, 0)), ("words", (4, 9)), ("score.weight", (2, 3)),
         ("score.weight", (8, 15))])


# ---------------------------------------------------------------- ForeSI (eqs 5.3–5.7)

def test_attention_critic_by_hand_and_alpha_is_a_distribution():
    torch.manual_seed(4)
    critic = AttentionCritic(dim=4, max_len=16, hidden=8)
    h = torch.randn(5, 4)
    value, s_star, alpha = critic(h)
    assert value.shape == (1,) and s_star.shape == (4,) and alpha.shape == (5,)
    torch.testing.assert_close(alpha.sum(), torch.tensor(1.0))
    x = h + critic.positions[:5]
    a = torch.softmax(critic.k(x) @ critic.q(x[-1]) / math.sqrt(5), 0)  # √(t+1), t = 4
    by_hand = sum(a[j] * critic.v(x[j]) for j in range(5)) + h[-1]
    torch.testing.assert_close(alpha, a)
    torch.testing.assert_close(s_star, by_hand)
    torch.testing.assert_close(value, critic.value(by_hand))


def test_forward_all_equals_each_prefix():
    torch.manual_seed(5)
    critic = AttentionCritic(dim=8, max_len=32, hidden=16)
    h = torch.randn(7, 8)
    values, alphas = critic.forward_all(h)
    assert values.shape == (7,) and alphas.shape == (7, 7)
    for t in range(7):
        v, _, a = critic(h[: t + 1])
        torch.testing.assert_close(values[t], v[0])
        torch.testing.assert_close(alphas[t, : t + 1], a)
        assert (alphas[t, t + 1:] == 0).all()
    with pytest.raises(ValueError):
        critic.forward_all(torch.randn(33, 8))


def test_attend_equals_eqs_5_3_and_5_4_by_hand_with_their_gradients():
    """The batched form (keys and values left unprojected: q·k(x_j) up to a per-query
    constant, v of the attended average) against the equations written per query, over
    rows holding two episodes and an unplayed slot: values, α and every gradient (states
    and parameters; k's bias has none, as softmax cancels it) agree in float64."""
    torch.manual_seed(8)
    critic = AttentionCritic(dim=6, max_len=16, hidden=8).double()
    states = torch.randn(2, 7, 6, dtype=torch.float64, requires_grad=True)
    pos = torch.tensor([[3, 4, 5, 0, 1, 2, 3], [0, 1, 2, 3, 4, 0, 1]])
    episode = torch.tensor([[0, 0, 0, 1, 1, 1, 1], [0, 0, 0, 0, 0, 1, 1]])
    valid = torch.ones(2, 7, dtype=torch.bool)
    valid[1, 3] = False  # a waiting slot: no state to attend to
    first = 2
    values, alpha = critic.attend(states, pos, episode, valid, first)
    by_hand_v, by_hand_a = [], torch.zeros_like(alpha)
    x = states + critic.positions[pos]
    for e in range(2):
        row = []
        for qi in range(first, 7):
            keys = [j for j in range(qi + 1)
                    if episode[e, j] == episode[e, qi] and (valid[e, j] or j == qi)]
            scores = torch.stack([critic.q(x[e, qi]) @ critic.k(x[e, j]) for j in keys])
            a = torch.softmax(scores / math.sqrt(pos[e, qi] + 1), 0)
            by_hand_a[e, qi - first, keys] = a
            s_star = sum(a[m] * critic.v(x[e, j]) for m, j in enumerate(keys)) + states[e, qi]
            row.append(critic.value(s_star)[0])
        by_hand_v.append(torch.stack(row))
    by_hand_v = torch.stack(by_hand_v)
    torch.testing.assert_close(values, by_hand_v)
    torch.testing.assert_close(alpha, by_hand_a)
    w = torch.randn_like(alpha)
    params = dict(critic.named_parameters())
    fast = torch.autograd.grad(values.sum() + (w * alpha).sum(), [states, *params.values()],
                               allow_unused=True)
    slow = torch.autograd.grad(by_hand_v.sum() + (w * by_hand_a).sum(),
                               [states, *params.values()])
    for name, f, s in zip(["states", *params], fast, slow, strict=True):
        if name == "k.bias":
            assert f is None
            torch.testing.assert_close(s, torch.zeros_like(s))
        else:
            torch.testing.assert_close(f, s, msg=name)


def test_positions_make_the_critic_order_dependent():
    torch.manual_seed(6)
    critic = AttentionCritic(dim=8, max_len=16, hidden=16)
    h = torch.randn(4, 8)
    swapped = h[[1, 0, 2, 3]]  # same last state, same set of states, different order
    v1, s1, _ = critic(h)
    v2, s2, _ = critic(swapped)
    assert not torch.allclose(s1, s2, atol=1e-4)
    assert not torch.allclose(v1, v2, atol=1e-4)  # the value V(s*) too, not only s*
    critic.positions.zero_()  # without positions, attention is permutation invariant
    (v1, s1, _), (v2, s2, _) = critic(h), critic(swapped)
    torch.testing.assert_close(s1, s2)
    torch.testing.assert_close(v1, v2)


@pytest.mark.usefixtures("one_thread")
def test_generator_learns_under_algorithm_1s_schedule():
    """f_w trained as production trains it (`train_generator`: buffers of 32 tuples, 5 epochs
    of one Adam step per tuple, the default β) on sub-goals that are a fixed function of
    (s_0, g): its loss on a fresh buffer, before training on it, falls by half within 20
    buffers (it generalises to tuples it has not seen, not only fits each buffer)."""
    torch.manual_seed(7)
    hp = A3CParams()
    gen = SubgoalGenerator(dim=16, goal_dim=8)
    assert sum(isinstance(m, nn.Linear) for m in gen.modules()) == 6
    teacher = nn.Sequential(nn.Linear(24, 16), nn.Tanh())  # LSTM-like states in (−1, 1)
    opt = torch.optim.Adam(gen.parameters(), lr=hp.generator_lr)
    befores = []
    for _ in range(20):
        buf = SubgoalBuffer(hp.buffer_size)
        while not buf.full:
            s0, g = torch.tanh(torch.randn(16)), torch.randn(8)
            buf.add(s0, g, teacher(torch.cat([s0, g])))
        before, after = train_generator(gen, opt, buf.drain(), hp.generator_epochs)
        assert after < before  # it fits the buffer it trained on
        befores.append(before)
    assert np.mean(befores[-3:]) < 0.5 * np.mean(befores[:3]), befores


def test_generator_takes_one_step_per_tuple_and_epoch():
    gen = SubgoalGenerator(dim=4, goal_dim=2, widths=(4, 4, 2, 4, 4))
    opt = torch.optim.SGD(gen.parameters(), lr=0.1)
    steps = []
    opt.step = (lambda real: lambda *a, **k: steps.append(1) or real(*a, **k))(opt.step)
    batch = (torch.randn(7, 4), torch.randn(7, 2), torch.randn(7, 4))
    train_generator(gen, opt, batch, epochs=3)
    assert len(steps) == 21


def test_buffer_fills_and_drains():
    buf = SubgoalBuffer(capacity=32)
    assert len(buf) == 0 and not buf.full
    x = torch.randn(4, requires_grad=True)
    for i in range(32):
        buf.add(x * i, torch.full((3,), float(i)), x + i)
    assert buf.full and len(buf) == 32
    with pytest.raises(RuntimeError):
        buf.add(x, x, x)
    S0, G, SUB = buf.drain()
    assert S0.shape == (32, 4) and G.shape == (32, 3) and SUB.shape == (32, 4)
    assert not S0.requires_grad and G[5, 0] == 5
    assert len(buf) == 0 and not buf.full


def test_success_tracker_window():
    tr = SuccessTracker()
    assert tr.rate == 0.0
    for _ in range(100):
        tr.add(False)
    for _ in range(50):
        tr.add(True)
    assert len(tr) == 100 and tr.rate == pytest.approx(0.5)


@pytest.mark.parametrize("rho, expected", [(0.0, 0.9), (0.5, 0.4), (0.9, 0.0), (1.0, 0.0)])
def test_noise_variance_eq_5_7(rho, expected):
    assert noise_variance(rho) == pytest.approx(expected, abs=1e-12)


def test_imagine_noise_and_no_gradient():
    torch.manual_seed(8)
    gen = SubgoalGenerator(dim=16, goal_dim=8, widths=(16, 16, 4, 16, 16))
    s0, g = torch.randn(2000, 16), torch.randn(2000, 8)
    clean = imagine(gen, s0, g, 0.0)
    torch.testing.assert_close(clean, gen(s0, g).detach())
    rng = torch.Generator().manual_seed(0)
    noisy = imagine(gen, s0, g, 0.4, rng)
    assert not noisy.requires_grad
    assert (noisy - clean).var().item() == pytest.approx(0.4, rel=0.03)
    again = imagine(gen, s0, g, 0.4, torch.Generator().manual_seed(0))
    torch.testing.assert_close(noisy, again)


def test_select_subgoal_is_argmax():
    h = torch.arange(12.0).reshape(4, 3)
    assert torch.equal(select_subgoal(h, torch.tensor([0.1, 0.6, 0.2, 0.1])), h[1])
    assert torch.equal(select_subgoal(h, torch.tensor([0.1, 0.1, 0.2, 0.6])), h[3])


def test_select_subgoal_attended_is_the_attention_weighted_average():
    """Table 5.3's Ours-ATT: Σ_t α_t s_t instead of the state of maximal attention."""
    h = torch.tensor([[0.0, 4.0], [2.0, 0.0], [4.0, 8.0]])
    alpha = torch.tensor([0.5, 0.25, 0.25])
    assert torch.equal(select_subgoal(h, alpha, "attended"), torch.tensor([1.5, 4.0]))
    assert torch.equal(select_subgoal(h, alpha), h[0])
    with pytest.raises(ValueError, match="no sub-goal target under rule 'random'"):
        select_subgoal(h, alpha, "random")


# ---------------------------------------------------------------- SAVN (eq 4.1)

def _reference_tcn(ll: LearnedLoss, H: torch.Tensor) -> torch.Tensor:
    """The SAVN reference's learned loss, written as it is there: the window (steps,
    features) as (1, steps, features), each TemporalBlock a Conv1d padded by (k−1)·d on
    both sides then chomped at the end, leaky ReLU, and ‖x‖₂ of the output."""
    x = H.unsqueeze(0)
    for conv in ll.convs:
        pad = (conv.kernel_size[0] - 1) * conv.dilation[0]
        x = F.conv1d(x, conv.weight, conv.bias, padding=pad, dilation=conv.dilation[0])
        x = F.leaky_relu(x[:, :, :-pad])
    return x.pow(2).sum(2).pow(0.5)[0, 0]


def test_learned_loss_is_the_reference_tcn_with_time_steps_as_channels():
    torch.manual_seed(9)
    ll = LearnedLoss(hidden=8, n_actions=6, steps=6)
    assert [c.in_channels for c in ll.convs] == [6, 10] and ll.convs[1].dilation == (2,)
    h, p = torch.randn(3, 6, 8), torch.softmax(torch.randn(3, 6, 6), -1)
    out = ll(h, p)
    for b in range(3):
        torch.testing.assert_close(out[b], _reference_tcn(ll, torch.cat([h[b], p[b]], 1)))
        torch.testing.assert_close(ll(h[b], p[b]), out[b])
    # time is the channel axis: swapping two steps changes the loss
    assert not torch.allclose(ll(h[:, [1, 0, 2, 3, 4, 5]], p[:, [1, 0, 2, 3, 4, 5]]), out)
    with pytest.raises(ValueError, match="windows"):
        ll(torch.randn(5, 8), torch.randn(5, 6))


class Tiny(nn.Module):
    def __init__(self):
        super().__init__()
        self.body = nn.Linear(3, 4)
        self.actor = nn.Linear(4, 6)
        self.critic = nn.Linear(4, 1)

    def forward(self, x):
        h = torch.tanh(self.body(x))
        return h, torch.softmax(self.actor(h), -1), self.critic(h)


def test_inner_step_adapts_and_meta_gradient_reaches_theta_and_phi(
        assert_gradient_matches_central_differences):
    torch.manual_seed(10)
    model, ll = Tiny().double(), LearnedLoss(hidden=4, n_actions=6, steps=5).double()
    names = adapted_names(model, ("critic",))
    assert names == ["body.weight", "body.bias", "actor.weight", "actor.bias"]
    params = dict(model.named_parameters())
    x = torch.randn(5, 3, dtype=torch.float64)
    h, probs, _ = functional_call(model, params, (x,))
    new = inner_step(ll(h, probs), params, names, lr=0.1, create_graph=True)
    for n in names:
        assert not torch.equal(new[n], params[n])
    assert new["critic.weight"] is params["critic.weight"]
    assert new["critic.bias"] is params["critic.bias"]
    _, probs2, value2 = functional_call(model, new, (x,))
    outer = -(probs2[:, 2].log().mean()) + value2.pow(2).mean()
    outer.backward()

    def outer_loss():  # the same, as a function of the (perturbed) parameters
        h, probs, _ = functional_call(model, params, (x,))
        new = inner_step(ll(h, probs), params, names, lr=0.1, create_graph=True)
        _, probs2, value2 = functional_call(model, new, (x,))
        return -(probs2[:, 2].log().mean()) + value2.pow(2).mean()

    # φ's gradient (φ acts only through the inner step) and θ's equal the central
    # differences (body.weight: test_meta_gradient_matches_finite_differences)
    assert_gradient_matches_central_differences(
        outer_loss, {**{f"ll.{n}": p for n, p in ll.named_parameters()}, **params},
        [("ll.convs.0.weight", (0, 2, 1)), ("ll.convs.0.bias", (4,)),
         ("ll.convs.1.weight", (0, 2, 1)), ("ll.convs.1.bias", (0,)),
         ("body.bias", (3,)), ("actor.weight", (2, 1)), ("actor.bias", (4,)),
         ("critic.weight", (0, 3)), ("critic.bias", (0,))])


def test_inner_step_unused_parameter_passes_through():
    w = torch.tensor(2.0, requires_grad=True)
    u = torch.tensor(1.0, requires_grad=True)
    new = inner_step(w ** 2, {"w": w, "u": u}, ["w", "u"], lr=0.1, create_graph=False)
    assert new["w"].item() == pytest.approx(2.0 - 0.1 * 4.0) and new["u"] is u


def test_second_order_term_on_a_quadratic():
    # Inner loss φ w², θ' = w (1 − 2 lr φ); outer (θ' − c)².
    # d outer/dw = 2(θ' − c)(1 − 2 lr φ) exactly; first order drops the (− 2 lr φ).
    # d outer/dφ = 2(θ' − c)(− 2 lr w).
    lr, c, w0, phi0 = 0.1, 0.5, 1.5, 2.0

    def run(create_graph: bool):
        w = torch.tensor(w0, dtype=torch.float64, requires_grad=True)
        phi = torch.tensor(phi0, dtype=torch.float64, requires_grad=True)
        new = inner_step(phi * w ** 2, {"w": w}, ["w"], lr, create_graph)
        outer = (new["w"] - c) ** 2
        outer.backward()
        return w.grad.item(), None if phi.grad is None else phi.grad.item()

    theta = w0 * (1 - 2 * lr * phi0)
    dw, dphi = run(True)
    assert dw == pytest.approx(2 * (theta - c) * (1 - 2 * lr * phi0))
    assert dphi == pytest.approx(2 * (theta - c) * (-2 * lr * w0))
    dw1, dphi1 = run(False)
    assert dw1 == pytest.approx(2 * (theta - c)) and dphi1 is None


def test_meta_gradient_matches_finite_differences():
    torch.manual_seed(11)
    model, ll = Tiny().double(), LearnedLoss(hidden=4, n_actions=6, steps=5).double()
    names = adapted_names(model, ("critic",))
    x = torch.randn(5, 3, dtype=torch.float64)

    def outer_loss(params):
        h, probs, _ = functional_call(model, params, (x,))
        new = inner_step(ll(h, probs), params, names, lr=0.5, create_graph=True)
        _, probs2, _ = functional_call(model, new, (x,))
        return -(probs2[:, 2].log().mean())

    params = {n: p.detach().clone().requires_grad_() for n, p in model.named_parameters()}
    grad = torch.autograd.grad(outer_loss(params), params["body.weight"])[0]
    eps = 1e-6
    for idx in [(0, 0), (2, 1), (3, 2)]:
        plus = {n: p.detach().clone().requires_grad_() for n, p in params.items()}
        minus = {n: p.detach().clone().requires_grad_() for n, p in params.items()}
        plus["body.weight"].data[idx] += eps
        minus["body.weight"].data[idx] -= eps
        fd = (outer_loss(plus) - outer_loss(minus)).item() / (2 * eps)
        assert grad[idx].item() == pytest.approx(fd, rel=1e-5, abs=1e-9)
