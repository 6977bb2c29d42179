"""Where a placement method's reward comes from: the diagnostics behind docs/experiments.md's "gap" sections.

For each method, on a data set's train scenes (deterministic; the faithful reward of ``rllabel.training.ppo.
faithful_config``), it prints:

* the reward per controlled label-decision and its three terms (occlusion, crossing, movement);
* per label-frame: how often the label covers something (its own object counted, as the reward does), how
  often another label covers it, and its leader-line crossings;
* how often the label sits at the edge of its square on each axis (|offset| > 96 % of the half-size);
* what its actions look like per axis: the share below the no-move threshold (no impulse), the share at full
  strength (|a| >= 0.99, the raw action clipped) and the mean |a|;
* the reward when N(0, sigma) noise is added to the method's raw action before clip(x, -3, 3) / 3 (what a
  Gaussian policy's exploration does to it; ``--noise``);
* the reward per controlled label-decision with only K labels controlled, the rest left above their
  objects (the curriculum's first lessons; ``--controlled``).

    python eval/policy_diagnostics.py --dataset nba --methods no,force,authors,rl=runs/RUN/best.pt \\
        [--noise 0.5,1.0] [--controlled 1]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import torch

from rllabel.data import load_dataset
from rllabel.envs import config_for, split_indices
from rllabel.envs.rollout import rollout
from rllabel.evaluation.harness import make_policy, parse_methods
from rllabel.evaluation.quick import run_quick
from rllabel.envs.factory import make_world
from rllabel.models.policy import actor_net
from rllabel.training.ppo import faithful_config


class Diagnostics:
    """Observer: reward terms, covers / covered / crossings per label-frame and edge occupancy."""

    def __init__(self, square_half: float, no_move_threshold: float):
        self.edge = 0.96 * square_half
        self.still = no_move_threshold
        self.actions = np.zeros(3)  # still, full strength, |a| (summed over controlled label-decisions and axes)
        self.terms = np.zeros(3)
        self.decisions = 0
        self.frames = 0
        self.counts = np.zeros(3)  # covers (own object counted), covered by a label, crossings
        self.at_edge = np.zeros(2)

    def __call__(self, world, step) -> None:
        live = step.result.controlled & step.live[:, None]
        r = step.result
        self.terms += [(r.reward_occlusion * live).sum(), (r.reward_crossing * live).sum(),
                       (r.reward_movement * live).sum()]
        self.decisions += int(live.sum())
        a = np.abs(np.clip(np.asarray(step.actions, float), -1.0, 1.0))[live]
        self.actions += [(a < self.still).sum(), (a >= 0.99).sum(), a.sum()]
        s = world.last
        pres = s.present & step.live[:, None, None]
        covers = (s.first_hit >= 0).any(-1)
        if s.covers_own is not None:
            covers |= s.covers_own
        self.counts += [(covers * pres).sum(), (world._covered(s.first_hit) * pres).sum(), (s.crossings * pres).sum()]
        self.frames += int(pres.sum())
        self.at_edge += (np.abs(s.offsets) > self.edge)[pres].sum(0)

    def summary(self) -> str:
        t = self.terms / max(self.decisions, 1)
        c = self.counts / max(self.frames, 1)
        e = self.at_edge / max(self.frames, 1)
        a = self.actions / max(2 * self.decisions, 1)
        return (f"reward {t.sum():+.4f} (occlusion {t[0]:+.4f}, crossing {t[1]:+.4f}, movement {t[2]:+.4f}); "
                f"per label-frame covers {c[0]:.3f}, covered by a label {c[1]:.3f}, crossings {c[2]:.3f}; "
                f"at the square's edge x {e[0]:.2f}, y {e[1]:.2f}; actions per axis: still {a[0]:.2f}, "
                f"full strength {a[1]:.2f}, mean |a| {a[2]:.3f}")


class Noisy:
    """A method with N(0, sigma) added to its raw action (the Gaussian head's x) before clip(x, -3, 3) / 3."""

    output, square_half = "action", None

    def __init__(self, method, sigma: float, seed: int = 0):
        self.method, self.sigma = method, sigma
        self.rng = np.random.default_rng(seed)

    def bind(self, world) -> None:
        if hasattr(self.method, "bind"):
            self.method.bind(world)

    def reset(self, num_envs: int, num_slots: int) -> None:
        self.method.reset(num_envs, num_slots)

    def __call__(self, obs, view):
        if hasattr(self.method, "actor"):  # a learned policy: its raw mean, before the clip
            with torch.no_grad():
                loc, _ = actor_net(self.method.actor)(
                    torch.as_tensor(obs.self_features, dtype=torch.float32),
                    torch.as_tensor(obs.neighbours, dtype=torch.float32), torch.as_tensor(obs.neighbour_mask))
            raw = loc.numpy().astype(float)
        else:  # a method that returns actions in [-1, 1]: the raw action that maps to it
            raw = 3.0 * np.asarray(self.method(obs, view), float)
        return np.clip(raw + self.sigma * self.rng.standard_normal(raw.shape), -3.0, 3.0) / 3.0


def reward_per_decision(world, method) -> float:
    """The reward per controlled label-decision of ``method`` on every scene of ``world`` (env i = scene i)."""
    m = run_quick(world, method, np.arange(world.num_envs))
    return float(m["reward"].sum() / max(m["decisions"].sum(), 1))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="nba")
    ap.add_argument("--split", default="train")
    ap.add_argument("--methods", default="no,force,authors")
    ap.add_argument("--noise", default="", help="comma-separated sigmas of noise on the raw action")
    ap.add_argument("--controlled", default="", help="comma-separated numbers of controlled labels")
    a = ap.parse_args(argv)
    ds = load_dataset(a.dataset)
    ids = split_indices(ds, a.split)
    scenes = [ds.scenes[i] for i in ids]
    base = faithful_config(config_for(ds))
    for name, kind, ckpt in parse_methods(a.methods):
        policy = make_policy(kind, base, ds, ckpt, ds.scenes)
        cfg = replace(base, **getattr(policy, "env_overrides", {}))
        if policy.output != "action":
            print(f"{name}: acts on offsets every physics step; no reward to diagnose")
            continue
        diag = Diagnostics(cfg.layout.square_half, cfg.no_move_threshold)
        rollout(make_world(scenes, ds.kind, cfg), policy, [diag], scene_ids=np.arange(len(scenes)))
        print(f"{name}: {diag.summary()}", flush=True)
        for sigma in (float(x) for x in a.noise.split(",") if x.strip()):
            r = reward_per_decision(make_world(scenes, ds.kind, cfg), Noisy(policy, sigma))
            print(f"{name} + N(0, {sigma:g}) on the raw action: reward {r:+.4f}", flush=True)
        for k in (int(x) for x in a.controlled.split(",") if x.strip()):
            world = make_world(scenes, ds.kind, cfg)
            world.num_controlled = k
            print(f"{name} with {k} label(s) controlled: reward per controlled label-decision "
                  f"{reward_per_decision(world, policy):+.4f}", flush=True)


if __name__ == "__main__":
    main()
