"""The neighbour-attention encoder of RL-Label (paper Sec. 4.1; sizes from the authors' implementation).

For each label: the self vector is embedded (-> ``embed``); each neighbour is concatenated with that
embedding and embedded (-> ``embed``); a residual multi-head self-attention layer mixes the neighbour
tokens under a padding mask; a masked mean pool summarises them; the pool is concatenated with the self
embedding and passed through an MLP (-> ``hidden``).

Two details make padding harmless: the self embedding is always present as an extra, never-masked token
(so a label with no neighbours never sees an all-masked attention row, which would give NaN), and padded
neighbours are excluded both as attention keys and from the pool, so they change nothing. Any number of
leading batch dimensions ([B, M], [B, T, M], ...) is accepted.
"""

from __future__ import annotations

import math

import torch
from torch import nn


NORM_CLIP = 5.0
"""Standardised inputs are clipped to this many standard deviations (as ML-Agents' normaliser does)."""
NORM_MIN_STD = 1e-3
"""Floor of a feature's scale, so that a constant feature is not blown up."""



def standardise(x: torch.Tensor, shift: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """(x - shift) / scale, clipped to +-NORM_CLIP: the input standardisation (the encoder and its export)."""
    return ((x - shift) / scale).clamp(-NORM_CLIP, NORM_CLIP)


def masked_self_attention(tokens: torch.Tensor, valid: torch.Tensor, attention: nn.MultiheadAttention) -> torch.Tensor:
    """``attention``'s output for ``tokens`` [N, T, E] attending to the ``valid`` [N, T] ones, in plain matrix
    products on the layer's own parameters.

    Why not call the layer: on the CPU, with a padding mask, PyTorch runs its flash-attention kernel, which for
    these short sequences (16 tokens) took 7-17 % more time for both networks of a PPO minibatch forward and
    backward (``eval/attention_speed.py``); its fused evaluation path cannot be exported to ONNX either. The
    export (``rllabel.export``) uses this function too. Every row needs one valid token.

    Why three projections and an additive mask: slicing one [N, T, 3E] projection into queries, keys and
    values makes the backward pass zero-fill and scatter that whole tensor once per slice, and ``masked_fill``
    over [N, H, T, T] broadcasts its mask element by element; projecting with the weight's slices and adding
    the padding as a -inf bias inside ``baddbmm`` gives the same numbers (within 1e-7) in less time (a PPO
    minibatch step of the 32/64 networks: ``eval/attention_speed.py``).
    """
    n, t, e = tokens.shape
    h = attention.num_heads
    d = e // h
    w, b = attention.in_proj_weight, attention.in_proj_bias

    def heads(i: int) -> torch.Tensor:  # projection i (0 query, 1 key, 2 value) as [N * H, T, d]
        x = nn.functional.linear(tokens, w[i * e:(i + 1) * e], b[i * e:(i + 1) * e])
        return x.reshape(n, t, h, d).transpose(1, 2).reshape(n * h, t, d)

    pad = torch.zeros(n, 1, 1, t, dtype=tokens.dtype, device=tokens.device).masked_fill(~valid[:, None, None, :], float("-inf"))
    pad = pad.expand(n, h, t, t).reshape(n * h, t, t)
    scores = torch.baddbmm(pad, heads(0), heads(1).transpose(1, 2), alpha=1.0 / math.sqrt(d))  # [N * H, T, T]
    out = torch.bmm(torch.softmax(scores, -1), heads(2)).reshape(n, h, t, d).transpose(1, 2).reshape(n, t, e)
    return attention.out_proj(out)


def embed_neighbours(neighbour_embed: nn.Sequential, neighbours: torch.Tensor, e_self: torch.Tensor) -> torch.Tensor:
    """``neighbour_embed`` of cat([neighbour, self embedding]) for neighbours [N, K, D] and e_self [N, E].

    The first layer's weight is split into its neighbour and self columns, so that the [N, K, D + E]
    concatenation is never built and the self part is multiplied once per label instead of once per slot
    (the same arithmetic up to summation order; the ONNX export uses it too).
    """
    lin = neighbour_embed[0]
    d = neighbours.shape[-1]
    pre = nn.functional.linear(neighbours, lin.weight[:, :d]) + nn.functional.linear(e_self, lin.weight[:, d:], lin.bias)[:, None, :]
    return neighbour_embed[1:](pre)  # the activation (and anything after it)


ACTIVATIONS = {"relu": nn.ReLU, "swish": nn.SiLU}
"""Hidden activations: 'swish' (x * sigmoid(x)) is what the authors' ML-Agents networks use."""


def mlp(sizes: list[int], last_act: bool = True, activation: str = "relu") -> nn.Sequential:
    if activation not in ACTIVATIONS:
        raise ValueError(f"unknown activation {activation!r}; expected one of {', '.join(ACTIVATIONS)}")
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_act:
            layers.append(ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


class NeighbourEncoder(nn.Module):
    """Self + masked neighbour attention -> a fixed-size embedding per label."""

    def __init__(self, self_dim: int, neighbour_dim: int, embed: int = 128, heads: int = 4, hidden: int = 256,
                 layers: int = 2, activation: str = "relu", input_norm: bool = False):
        super().__init__()
        self.input_norm = input_norm
        if input_norm:  # fixed per-feature shift and scale, set once from data (see set_input_norm)
            for name, dim in (("own", self_dim), ("neighbour", neighbour_dim)):
                self.register_buffer(f"{name}_shift", torch.zeros(dim))
                self.register_buffer(f"{name}_scale", torch.ones(dim))
        self.self_embed = mlp([self_dim, embed], activation=activation)
        self.neighbour_embed = mlp([neighbour_dim + embed, embed], activation=activation)
        self.attention = nn.MultiheadAttention(embed, heads, batch_first=True)
        self.norm = nn.LayerNorm(embed)
        self.head = mlp([2 * embed] + [hidden] * layers, activation=activation)
        self.out_dim = hidden

    def normalise(self, own: torch.Tensor, neighbours: torch.Tensor):
        """Inputs as the embeddings read them: standardised and clipped to +-NORM_CLIP with ``input_norm``."""
        if not self.input_norm:
            return own, neighbours
        return (standardise(own, self.own_shift, self.own_scale),
                standardise(neighbours, self.neighbour_shift, self.neighbour_scale))

    @torch.no_grad()
    def set_input_norm(self, own_mean, own_std, neighbour_mean, neighbour_std) -> None:
        """Fix the standardisation to these per-feature statistics (scales floored at NORM_MIN_STD)."""
        self.own_shift.copy_(torch.as_tensor(own_mean)); self.own_scale.copy_(torch.as_tensor(own_std).clamp_min(NORM_MIN_STD))
        self.neighbour_shift.copy_(torch.as_tensor(neighbour_mean))
        self.neighbour_scale.copy_(torch.as_tensor(neighbour_std).clamp_min(NORM_MIN_STD))

    def forward(self, own: torch.Tensor, neighbours: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        own, neighbours = self.normalise(own, neighbours)
        lead = own.shape[:-1]
        own = own.reshape(-1, own.shape[-1])
        k = neighbours.shape[-2]
        neighbours = neighbours.reshape(-1, k, neighbours.shape[-1])
        mask = mask.reshape(-1, k).bool()
        e_self = self.self_embed(own)  # [N, E]
        e_nb = embed_neighbours(self.neighbour_embed, neighbours, e_self)
        tokens = torch.cat([e_self[:, None], e_nb], 1)  # [N, 1 + K, E]
        valid = torch.cat([torch.ones_like(mask[:, :1]), mask], 1)
        tokens = self.norm(tokens + masked_self_attention(tokens, valid, self.attention))
        w = valid.unsqueeze(-1).to(tokens.dtype)
        pooled = (tokens * w).sum(1) / w.sum(1)
        out = self.head(torch.cat([e_self, pooled], -1))
        return out.reshape(*lead, -1)
