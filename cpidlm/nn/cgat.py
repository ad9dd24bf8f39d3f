"""Causal graph attention (CGAT) over the five car-following variables (paper 002, eq. 7-9).

At one time step the graph has one node per variable (``v_lead, v, a, gap, dv``). Each
node's scalar value is embedded by its own affine map. Attention logits between node
``i`` (the receiver) and node ``j`` (a sender) are

    e_ij = LeakyReLU(a^T [W h_i || W h_j]) + beta * C_ij,

where ``beta`` is learned and ``C`` is the fixed causal prior. The softmax runs over the
causal neighbourhood of ``i`` only, and the output is the graph convolution
``H = ReLU(alpha (H W))`` (eq. 9 with the attention as the normalised adjacency).

Edge orientation. The causal matrix follows SAM's convention, ``A[j, i]`` = strength of
the edge ``j -> i`` (cause j, effect i). A node listens to its causes: the receiver
``i`` attends to the senders ``j`` with ``A[j, i] > 0``, and to itself. So
``C = A^T`` and the neighbourhood mask is ``(A^T + I) > 0``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class CausalGraphAttention(nn.Module):
    """One CGAT layer over ``n_nodes`` scalar-valued nodes.

    Args:
        causal_matrix: (n_nodes, n_nodes) causal prior, ``A[j, i]`` = edge j -> i, values
            >= 0 (e.g. SAM's mean absolute gates). Kept as a buffer, not learned.
        embed_dim: size of each node's value embedding.
        out_dim: output features per node (per head).
        heads: attention heads; outputs are concatenated (``concat=True``) or averaged.
        beta_init: initial value of the learned causal scale beta.
        negative_slope: LeakyReLU slope (0.2 as in the paper).

    Shapes:
        input (N, n_nodes) node values (standardised); output (N, n_nodes, heads * out_dim)
        with ``concat`` else (N, n_nodes, out_dim). :meth:`attention` returns
        (N, heads, n_nodes, n_nodes) weights, rows = receivers.
    """

    def __init__(
        self,
        causal_matrix: torch.Tensor,
        embed_dim: int = 16,
        out_dim: int = 16,
        heads: int = 1,
        concat: bool = True,
        beta_init: float = 1.0,
        negative_slope: float = 0.2,
    ) -> None:
        super().__init__()
        causal = torch.as_tensor(causal_matrix, dtype=torch.float32)
        n = causal.shape[0]
        if causal.shape != (n, n):
            raise ValueError(f"causal matrix must be square, got shape {tuple(causal.shape)}")
        if (causal < 0).any() or not torch.isfinite(causal).all():
            raise ValueError("causal matrix must hold finite non-negative edge strengths")
        self.n_nodes, self.heads, self.out_dim, self.concat = n, heads, out_dim, concat
        self.register_buffer("causal_prior", causal.T.clone())  # receivers on rows
        self.register_buffer("neighbourhood", (causal.T + torch.eye(n)) > 0)
        self.embed_weight = nn.Parameter(torch.randn(n, embed_dim) * 0.5)
        self.embed_bias = nn.Parameter(torch.zeros(n, embed_dim))
        self.project = nn.Linear(embed_dim, heads * out_dim, bias=False)
        self.att_receiver = nn.Parameter(torch.randn(heads, out_dim) * 0.1)
        self.att_sender = nn.Parameter(torch.randn(heads, out_dim) * 0.1)
        self.beta = nn.Parameter(torch.tensor(float(beta_init)))
        self.negative_slope = negative_slope

    @property
    def output_dim(self) -> int:
        return self.heads * self.out_dim if self.concat else self.out_dim

    def set_causal_matrix(self, causal_matrix: torch.Tensor) -> None:
        """Replace the causal prior (e.g. after SAM ran on the training split)."""
        causal = torch.as_tensor(causal_matrix, dtype=self.causal_prior.dtype)
        if causal.shape != self.causal_prior.shape:
            raise ValueError(f"causal matrix must have shape {tuple(self.causal_prior.shape)}")
        self.causal_prior.copy_(causal.T)
        self.neighbourhood.copy_((causal.T + torch.eye(self.n_nodes)) > 0)

    def _projected(self, values: torch.Tensor) -> torch.Tensor:
        h = values[..., None] * self.embed_weight + self.embed_bias  # (N, n, embed)
        return self.project(h).view(*values.shape[:-1], self.n_nodes, self.heads, self.out_dim)

    def attention(self, values: torch.Tensor) -> torch.Tensor:
        """Attention weights (N, heads, n, n) for node values (N, n)."""
        return self._attention(self._projected(values))

    def _attention(self, wh: torch.Tensor) -> torch.Tensor:
        score_r = torch.einsum("...nhd,hd->...hn", wh, self.att_receiver)  # (N, heads, n)
        score_s = torch.einsum("...nhd,hd->...hn", wh, self.att_sender)
        logits = F.leaky_relu(score_r[..., :, None] + score_s[..., None, :], self.negative_slope)
        logits = logits + self.beta * self.causal_prior
        logits = logits.masked_fill(~self.neighbourhood, float("-inf"))
        return torch.softmax(logits, dim=-1)

    def forward(self, values: torch.Tensor) -> torch.Tensor:
        wh = self._projected(values)  # (N, n, heads, d)
        alpha = self._attention(wh)  # (N, heads, n, n)
        out = torch.relu(torch.einsum("...hij,...jhd->...ihd", alpha, wh))  # (N, n, heads, d)
        return out.flatten(-2) if self.concat else out.mean(dim=-2)
