"""Time TorchRL's GAE against rllabel's masked GAE on one collected NBA batch of the recipe (side by side).

    MUJOCO_GL=egl .venv/bin/python eval/gae_speed.py [--envs 32 --horizon 256 --threads 2]

Both run the recipe's 128/256 critic on the same batch, first with 3 controlled labels (the curriculum's
first lesson), then with all 10; the script also checks that they agree on the entries the loss reads.
"""

from __future__ import annotations

import argparse
import time

import torch
from torchrl.collectors import Collector

from rllabel.data import load_dataset
from rllabel.envs import make_env
from rllabel.models.policy import ModelConfig, dims_from_env, make_actor, make_critic
from rllabel.training.advantages import masked_gae, torchrl_gae
from rllabel.training.ppo import _agent_dones


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=32)
    ap.add_argument("--horizon", type=int, default=256)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    ds = load_dataset("nba")
    cfg = ModelConfig()
    env = make_env(ds, "train", num_envs=args.envs, seed=0, action_clip=cfg.action_clip)
    dims = dims_from_env(env)
    actor, critic = make_actor(*dims, cfg), make_critic(dims[0], dims[1], cfg)
    gae = torchrl_gae(critic, 0.995, 0.95)
    for controlled in (3, 10):
        env.world.num_controlled = controlled
        collector = Collector(env, actor, frames_per_batch=args.envs * args.horizon, total_frames=-1,
                              auto_register_policy_transforms=False)
        data = next(iter(collector))
        collector.shutdown()
        _agent_dones(data)
        ref, mine = data.clone(), data.clone()
        t0 = time.perf_counter()
        with torch.no_grad():
            gae(ref)
        t_ref = time.perf_counter() - t0
        t0 = time.perf_counter()
        masked_gae(mine, critic, 0.995, 0.95)
        t_mine = time.perf_counter() - t0
        m = data["agents", "mask"]
        diff = float((mine["agents", "advantage"][m] - ref["agents", "advantage"][m]).abs().max())
        print(f"controlled {controlled:2d}: agent-steps {int(m.sum()):,}; TorchRL GAE {t_ref:.2f} s, masked GAE "
              f"{t_mine:.2f} s ({t_ref / t_mine:.1f}x); max |advantage difference| {diff:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
