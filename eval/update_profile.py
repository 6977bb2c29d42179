"""Where the time of one PPO minibatch step goes, and how fast its own matrix products could run.

    .venv/bin/python eval/update_profile.py [--embed 64 --hidden 128 --minibatch 256 --threads 1 --steps 20]

The step is ``rllabel bench train``'s yardstick step (``rllabel.bench.update_efficiency``: the trainer's
``ClipPPOLoss`` forward, backward, Adam, on a synthetic buffer of the shipped observation sizes). Three views:

* regions: minibatch indexing, loss forward (both networks, the clipped normal's log-probability and
  entropy, TorchRL's bookkeeping), zero_grad, backward, Adam, reading the losses (wall time per step);
* operators (``torch.profiler`` self time per step) grouped as matrix products, layout copies, elementwise
  maths, reductions, and the rest; the region's wall time minus its operators' time is Python and
  dispatch overhead;
* the ceiling: every matrix product the step runs (shapes and strides recorded once through a dispatch
  mode) replayed alone, back to back, and their rate over the square matmul of the same total work. That
  ratio bounds ``update_flops_over_matmul`` at these sizes even if everything but the products were free.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import torch
from torch.profiler import ProfilerActivity, profile, record_function
from torch.utils._python_dispatch import TorchDispatchMode

from rllabel.bench import count_flops, ppo_update_parts, synthetic_samples

GEMM = {"aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm"}
COPY = {"aten::copy_", "aten::clone", "aten::cat", "aten::index", "aten::index_select", "aten::_to_copy",
        "aten::fill_", "aten::zero_", "aten::zeros", "aten::empty", "aten::empty_strided", "aten::stack",
        "aten::slice_backward", "aten::select_backward", "aten::expand", "aten::masked_fill", "aten::where"}
REDUCE = {"aten::sum", "aten::mean", "aten::std", "aten::var", "aten::min", "aten::max", "aten::all", "aten::any"}
REGIONS = ("index", "loss_forward", "zero_grad", "backward", "adam", "read_losses")


def make_step(embed, hidden, minibatch, seed=0, parts=None):
    """The yardstick's step with each region labelled for the profiler (``parts``: fill in its pieces)."""
    torch.manual_seed(seed)
    actor, critic, loss, optim = ppo_update_parts(embed, hidden)
    samples = synthetic_samples(actor, 8 * minibatch, seed=seed)
    perm = torch.randperm(samples.shape[0])
    if parts is not None:
        parts.update(actor=actor, critic=critic, loss=loss, optim=optim, samples=samples, perm=perm)

    def step(i: int) -> None:
        s = (i % 8) * minibatch
        with record_function("index"):
            mb = samples[perm[s:s + minibatch]]
        with record_function("loss_forward"):
            lv = loss(mb)
            total = lv["loss_objective"] + lv["loss_critic"] + lv["loss_entropy"]
        with record_function("zero_grad"):
            optim.zero_grad()
        with record_function("backward"):
            total.backward()
        with record_function("adam"):
            optim.step()
        with record_function("read_losses"):
            [float(lv[k].detach()) for k in ("loss_objective", "loss_critic", "loss_entropy")]
    return step


def group(name: str) -> str:
    if name in GEMM:
        return "matrix products"
    if name in COPY:
        return "layout copies"
    if name in REDUCE:
        return "reductions"
    if name.startswith("aten::"):
        return "elementwise and other kernels"
    return ""


def profile_step(step, steps: int) -> tuple[dict, dict, float]:
    """Per step: wall ms per region, self ms per operator group, and the step's wall ms."""
    for i in range(5):
        step(i)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        t0 = time.perf_counter()
        for i in range(steps):
            step(i)
        wall = (time.perf_counter() - t0) / steps * 1e3
    regions, groups = {}, defaultdict(float)
    for e in prof.key_averages():
        if e.key in REGIONS:
            regions[e.key] = e.cpu_time_total / 1e3 / steps
        elif group(e.key):
            groups[group(e.key)] += e.self_cpu_time_total / 1e3 / steps
    return regions, dict(groups), wall


class _RecordGemms(TorchDispatchMode):
    """Records (operator, argument shapes and strides) of every matrix product dispatched."""

    OPS = {torch.ops.aten.mm.default, torch.ops.aten.addmm.default, torch.ops.aten.bmm.default,
           torch.ops.aten.baddbmm.default}

    def __init__(self):
        super().__init__()
        self.calls = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func in self.OPS:
            spec = [(a.shape, a.stride()) if isinstance(a, torch.Tensor) else a for a in args]
            self.calls.append((func, spec, kwargs))
        return func(*args, **kwargs)


def _like(spec):
    """A random tensor of a recorded (shape, stride), expanded and transposed layouts included."""
    if not (isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[0], torch.Size)):
        return spec
    shape, stride = spec
    size = 1 + sum((n - 1) * st for n, st in zip(shape, stride))
    return torch.randn(size).as_strided(shape, stride)


def gemm_ceiling(step, repeats: int = 5) -> dict:
    """The step's matrix products replayed alone, and a square matmul of the same work, fastest of ``repeats``."""
    with _RecordGemms() as rec:
        step(0)
    calls = [(func, [_like(s) for s in spec], kwargs) for func, spec, kwargs in rec.calls]
    flops = count_flops(lambda: [f(*a, **k) for f, a, k in calls])
    n = round((flops / 2) ** (1 / 3))
    a, b = torch.randn(n, n), torch.randn(n, n)
    t_gemm, t_mm = [], []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        for f, args, kw in calls:
            f(*args, **kw)
        t1 = time.perf_counter()
        a @ b
        t_gemm.append(t1 - t0)
        t_mm.append(time.perf_counter() - t1)
    t_g, t_m = min(t_gemm[1:]), min(t_mm[1:])
    return {"products": len(calls), "gflop": flops / 1e9, "gemm_ms": t_g * 1e3, "matmul_ms": t_m * 1e3,
            "gemm_over_matmul": t_m / t_g, "matmul_size": n}


def decompose(embed, hidden, minibatch, rounds: int = 15) -> dict:
    """Fastest ms of the step and of its pieces, timed interleaved (no profiler): the whole step; indexing a
    minibatch; the two networks alone forward and backward on its tensors (no loss, no distribution); Adam's
    step; the networks' matrix products alone. The differences are the loss's own work (distribution, ratio,
    clipping, TorchRL's bookkeeping) and the networks' work outside matrix products."""
    from rllabel.models.policy import NEIGH, NMASK, OWN, actor_net

    p: dict = {}
    step = make_step(embed, hidden, minibatch, parts=p)
    nets = (actor_net(p["actor"]), p["critic"].module)
    mb = p["samples"][p["perm"][:minibatch]]
    obs = (mb.get(OWN), mb.get(NEIGH), mb.get(NMASK))

    def networks():
        loc, _ = nets[0](*obs)
        (loc.sum() + nets[1](*obs).sum()).backward()

    with _RecordGemms() as rec:
        step(0)
    calls = [(func, [_like(s) for s in spec], kwargs) for func, spec, kwargs in rec.calls]
    pieces = {"step": lambda: step(1), "index": lambda: p["samples"][p["perm"][:minibatch]],
              "networks forward + backward": networks, "adam": p["optim"].step,
              "matrix products alone": lambda: [f(*a, **k) for f, a, k in calls]}
    best = {k: float("inf") for k in pieces}
    for r in range(rounds + 2):
        for name, fn in pieces.items():
            t0 = time.perf_counter()
            fn()
            if r >= 2:
                best[name] = min(best[name], (time.perf_counter() - t0) * 1e3)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--embed", type=int, default=64)
    ap.add_argument("--hidden", type=int, default=128)
    ap.add_argument("--minibatch", type=int, default=256)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=20)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    best = decompose(args.embed, args.hidden, args.minibatch)
    print("fastest ms, interleaved: " + ", ".join(f"{k} {v:.1f}" for k, v in best.items()))
    rest = best["step"] - best["networks forward + backward"] - best["adam"] - best["index"]
    print(f"the loss's own work (distribution, ratio, clipping, TorchRL bookkeeping): {rest:.1f} ms "
          f"({rest / best['step']:.0%}); the networks outside matrix products: "
          f"{best['networks forward + backward'] - best['matrix products alone']:.1f} ms")
    step = make_step(args.embed, args.hidden, args.minibatch)
    regions, groups, wall = profile_step(step, args.steps)
    print(f"{args.embed}/{args.hidden}, minibatch {args.minibatch}, {args.threads} thread(s): "
          f"{wall:.1f} ms per step under the profiler")
    print("regions (ms per step): " + ", ".join(f"{k} {regions.get(k, 0):.2f}" for k in REGIONS))
    ops = sum(groups.values())
    print("operators (self ms per step): " + ", ".join(f"{k} {v:.2f} ({v / wall:.0%})" for k, v in
                                                        sorted(groups.items(), key=lambda kv: -kv[1]))
          + f"; Python and dispatch overhead {wall - ops:.2f} ({(wall - ops) / wall:.0%})")
    c = gemm_ceiling(step)
    print(f"the step's {c['products']} matrix products alone: {c['gflop']:.3f} GFLOP in {c['gemm_ms']:.1f} ms; "
          f"a {c['matmul_size']} x {c['matmul_size']} matmul of the same work {c['matmul_ms']:.1f} ms")
    print(f"gemm_ceiling_over_matmul: {c['gemm_over_matmul']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
