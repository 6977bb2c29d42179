"""Time the encoder's attention as plain matrix products against PyTorch's attention layer (side by side).

    .venv/bin/python eval/attention_speed.py [--embed 32 --hidden 64 --batch 1024 --repeats 6 --threads 1]

Three versions read the same ``nn.MultiheadAttention`` parameters: PyTorch's layer, rllabel's matrix products
as of commit 66b931c (one [N, T, 3E] projection sliced into queries, keys and values, and ``masked_fill``), and
rllabel's current ``masked_self_attention`` (three projections, the padding as an additive bias in
``baddbmm``). The script runs the actor and the critic forward and backward on one PPO minibatch of random
observations (15 neighbour slots, a fifth of them padded), alternating the versions ``repeats`` times in one
process so that a busy machine slows them alike, and prints the fastest and the median time of each, and
the largest difference between their outputs.
"""

from __future__ import annotations

import argparse
import math
import time

import torch

import rllabel.models.encoder as encoder
from rllabel.models.policy import ModelConfig, actor_net, make_actor, make_critic


def layer_attention(tokens, valid, attention):
    """PyTorch's own layer (its flash-attention kernel on the CPU with a padding mask)."""
    return attention(tokens, tokens, tokens, key_padding_mask=~valid, need_weights=False)[0]


def sliced_attention(tokens, valid, attention):
    """rllabel's matrix products as of commit 66b931c: one projection sliced three ways, then ``masked_fill``."""
    n, t, e = tokens.shape
    h = attention.num_heads
    d = e // h
    qkv = tokens @ attention.in_proj_weight.t() + attention.in_proj_bias
    split = lambda x: x.reshape(n, t, h, d).transpose(1, 2)
    q, k, v = split(qkv[..., :e]), split(qkv[..., e:2 * e]), split(qkv[..., 2 * e:])
    scores = (q * (1.0 / math.sqrt(d))) @ k.transpose(-1, -2)
    scores = scores.masked_fill(~valid[:, None, None, :], float("-inf"))
    out = (torch.softmax(scores, -1) @ v).transpose(1, 2).reshape(n, t, e)
    return attention.out_proj(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--embed", type=int, default=32)
    ap.add_argument("--hidden", type=int, default=64)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=6)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = ModelConfig(embed=args.embed, hidden=args.hidden)
    actor, critic = actor_net(make_actor(54, 13, 2, cfg)), make_critic(54, 13, cfg).module
    n = args.batch
    own, neighbours, mask = torch.randn(n, 54), torch.randn(n, 15, 13), torch.rand(n, 15) > 0.2
    versions = {"layer": layer_attention, "sliced matrix products": sliced_attention,
                "matrix products": encoder.masked_self_attention}
    times = {name: [] for name in versions}
    outputs = {}

    def step():
        loc, _ = actor(own, neighbours, mask)
        value = critic(own, neighbours, mask)
        (loc.sum() + value.sum()).backward()
        return torch.cat([loc.detach(), value.detach()], -1)

    try:
        for _ in range(args.repeats):
            for name, fn in versions.items():
                encoder.masked_self_attention = fn
                outputs[name] = step()  # warm-up, and the output compared below
                t0 = time.perf_counter()
                for _ in range(5):
                    step()
                times[name].append((time.perf_counter() - t0) / 5 * 1000)
    finally:
        encoder.masked_self_attention = versions["matrix products"]
    for name, ts in times.items():
        ts = sorted(ts)
        print(f"{args.embed}/{args.hidden}, minibatch {n}, {name}: min {ts[0]:.1f} ms, median {ts[len(ts) // 2]:.1f} ms "
              "(actor and critic, forward and backward)")
    for name in ("layer", "sliced matrix products"):
        diff = (outputs[name] - outputs["matrix products"]).abs().max().item()
        print(f"largest output difference, {name} against matrix products: {diff:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
