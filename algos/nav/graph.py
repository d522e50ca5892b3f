"""Graph modules over the object co-location prior A ∈ {0,1}^(n×n×C) (thesis 4.2.1, 4.2.2).

``PriorGCN`` is the A3C+Graph baseline state branch (Yang et al. 2018, "scene priors"):
a fixed binary graph, per-object detection scores and word embeddings as node inputs.

``GVEHead`` is the thesis's Graph-based Value Estimation encoder, GTN style (Yun et al.
2019): learnable soft channel selections H_i = softmax(W_i)·A (eq 4.2), their product
A_new = H_1 … H_M (eq 4.3), and a row-normalised graph convolution
Q = ReLU(Ẽ⁻¹ Ã_new N W_N) (eq 4.4). The critic's V = W1·Q + W2·h (eq 4.5) lives in the model.

Note on eq 4.4 with the thesis's node features N = [f ⊕ w_i] (the same image features f on
every node): Ẽ⁻¹Ã is row-stochastic, so it maps the broadcast part 1·(f W_a) to itself and
only the word part is mixed by the graph; the learned adjacency would only change a
batch-independent per-node offset and never propagate observation evidence along edges.
So node i's visual part is gated by a learned per-object score of the view,
N_i = [s_i(f)·f ⊕ w_i] (s_i = sigmoid(u_i·f), as the detection scores of Yang et al.'s
nodes), and the graph mixes the scores of co-located objects.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn


def _check_adjacency(adjacency: np.ndarray) -> np.ndarray:
    A = np.asarray(adjacency)
    if A.ndim != 3 or A.shape[0] != A.shape[1] or A.shape[2] < 2:
        raise ValueError(f"adjacency must be (n, n, C) with C >= 2, got {A.shape}")
    return A


def binary_graph(adjacency: np.ndarray) -> Tensor:
    """Edges of any room channel, symmetrised, plus self loops: (n, n) float 0/1."""
    A = _check_adjacency(adjacency)
    rooms = A[:, :, :-1].astype(bool).any(axis=2)  # last channel is the identity
    G = rooms | rooms.T | np.eye(A.shape[0], dtype=bool)
    return torch.as_tensor(G, dtype=torch.float32)


def symmetric_normalise(G: Tensor) -> Tensor:
    """D^-1/2 G D^-1/2 (Kipf & Welling); G has self loops so no degree is zero."""
    d = G.sum(dim=1).clamp_min(1e-12).rsqrt()
    return d[:, None] * G * d[None, :]


def row_normalise(A: Tensor) -> Tensor:
    """Ẽ⁻¹ Ã (eq 4.4): each row divided by its degree, so rows sum to 1."""
    return A / A.sum(dim=-1, keepdim=True).clamp_min(1e-12)


class PriorGCN(nn.Module):
    """A3C+Graph state branch (scene priors): 2 GCN layers on the fixed binary prior."""

    def __init__(self, adjacency: np.ndarray, feat_dim: int = 512, word_dim: int = 512,
                 hidden: int = 64, node_out: int = 16, out_dim: int = 256):
        super().__init__()
        G = binary_graph(adjacency)
        self.n = G.shape[0]
        # Fixed, not learned: the baseline's graph is the prior itself.
        self.register_buffer("graph", symmetric_normalise(G))
        # Stands in for the object detector / ResNet class scores of Yang et al.
        self.score = nn.Linear(feat_dim, self.n)
        # Words are shared by all samples; a small projection keeps the node input balanced
        # against the single score channel.
        self.word = nn.Linear(word_dim, hidden)
        self.gcn1 = nn.Linear(1 + hidden, hidden)
        self.gcn2 = nn.Linear(hidden, node_out)
        self.out = nn.Linear(self.n * node_out, out_dim)

    def forward(self, features: Tensor, node_words: Tensor) -> Tensor:
        """features (B, feat_dim), node_words (n, word_dim) -> (B, out_dim)."""
        B = features.shape[0]
        scores = torch.sigmoid(self.score(features)).unsqueeze(-1)  # (B, n, 1)
        words = self.word(node_words).expand(B, -1, -1)  # (B, n, hidden)
        x = torch.cat([scores, words], dim=-1)
        x = F.relu(self.graph @ self.gcn1(x))  # (n, n) @ (B, n, h) broadcasts over B
        x = F.relu(self.graph @ self.gcn2(x))
        return F.relu(self.out(x.flatten(1)))


class GVEHead(nn.Module):
    """GVE graph encoder Q (eqs 4.2–4.4), batched over B; output feeds eq 4.5."""

    def __init__(self, adjacency: np.ndarray, feat_dim: int = 512, word_dim: int = 512,
                 node_dim: int = 64, out_dim: int = 512, n_maps: int = 2):
        super().__init__()
        A = _check_adjacency(adjacency)
        if n_maps < 1:
            raise ValueError("n_maps must be >= 1")
        self.n, _, self.C = A.shape
        self.feat_dim, self.word_dim = feat_dim, word_dim
        # (C, n, n) so the soft channel selection is one tensordot.
        self.register_buffer("A", torch.as_tensor(A, dtype=torch.float32).permute(2, 0, 1))
        # Small random init: softmax ≈ uniform (as GTN's constant init) but the maps differ,
        # so H_1 ≠ H_2 from the start.
        self.channel_logits = nn.Parameter(0.01 * torch.randn(n_maps, self.C))
        # W_N split into its image and word blocks: [f ⊕ w] W_N = f W_a + w W_b.
        self.W_a = nn.Linear(feat_dim, node_dim)  # carries W_N's bias
        self.W_b = nn.Linear(word_dim, node_dim, bias=False)
        # Per-node visual gate s_i(f) ∈ (0, 1), how much object i shows in the view: node i
        # carries s_i·f, so the graph propagates observation evidence between co-located
        # objects (with the same f on every node a row-stochastic P cannot; see above).
        self.scores = nn.Linear(feat_dim, self.n)
        self.out = nn.Linear(self.n * node_dim, out_dim)

    def channel_weights(self) -> Tensor:
        """softmax(W_i) over the C channels (eq 4.2): (n_maps, C), rows sum to 1."""
        return torch.softmax(self.channel_logits, dim=-1)

    def soft_adjacencies(self) -> Tensor:
        """H_i = Σ_c softmax(W_i)_c A[:, :, c] (eq 4.2): (n_maps, n, n)."""
        return torch.einsum("mc,cij->mij", self.channel_weights(), self.A)

    def learned_adjacency(self) -> Tensor:
        """A_new = H_1 H_2 … H_M (eq 4.3): (n, n); paths of up to M prior edges."""
        H = self.soft_adjacencies()
        out = H[0]
        for i in range(1, H.shape[0]):
            out = out @ H[i]
        return out

    def propagation(self) -> Tensor:
        """Ẽ⁻¹ Ã with Ã = A_new + I (eq 4.4): (n, n), row-stochastic."""
        A_new = self.learned_adjacency()
        return row_normalise(A_new + torch.eye(self.n, device=A_new.device))

    def node_embedding(self, features: Tensor, node_words: Tensor) -> Tensor:
        """ReLU(Ẽ⁻¹Ã N W_N) (eq 4.4): (B, n, node_dim).

        Computed without building N (B×n×(feat+word)): node i's row of N W_N is
        s_i·(f W_a) + b + w_i W_b, so P N W_N = (P s)_i·(f W_a) + b + (P w W_b)_i (P is
        row-stochastic, so the bias passes through), and P(w W_b) is shared by the batch.
        """
        P = self.propagation()
        words = P @ self.W_b(node_words)  # (n, node_dim)
        gate = torch.sigmoid(self.scores(features)) @ P.T  # (B, n): (P s)_i
        fa = features @ self.W_a.weight.T  # (B, node_dim)
        return F.relu(gate.unsqueeze(2) * fa.unsqueeze(1) + self.W_a.bias + words.unsqueeze(0))

    def forward(self, features: Tensor, node_words: Tensor) -> Tensor:
        """features (B, feat_dim), node_words (n, word_dim) -> Q (B, out_dim)."""
        return self.out(self.node_embedding(features, node_words).flatten(1))

    def readout(self, features: Tensor, node_words: Tensor, w: Tensor) -> Tensor:
        """Q wᵀ for a readout w (k, out_dim) -> (B, k): eq 4.5's W1·Q without Q. Q is
        affine in the flattened node embedding e, so Q wᵀ = e (W_outᵀ wᵀ) + b_out wᵀ:
        the (n · node_dim) × out_dim product is taken once per batch, not once per
        sample (it was half of a GVE training frame's products). Equal to
        ``forward(...) @ w.T`` up to rounding."""
        e = self.node_embedding(features, node_words).flatten(1)
        return e @ (self.out.weight.t() @ w.t()) + self.out.bias @ w.t()
