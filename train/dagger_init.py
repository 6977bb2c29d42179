"""A fresh rllabel actor DAggered onto a teacher policy, as a starting point for PPO (``rllabel train --init-from``).

Teachers: ``authors`` (the authors' ONNX policy: an ablation, never shipped) or ``force`` (rllabel's tuned
force baseline, rllabel's own method: a student of it may be shipped after PPO).

Why, for the authors' teacher: can rllabel's actor, on rllabel's observation, represent the authors' policy?

rllabel's direct PPO ends far below the authors' policy in the same environment. Two explanations compete:
the actor's observation or network cannot express what the authors' policy does, or PPO does not find it in
the steps rllabel trains for. This script separates them. DAgger: pass 1 plays the train scenes with the
authors' ONNX policy driving; later passes with the student driving; at every visited state the authors'
deterministic action is the regression target for the student's deterministic action. After each pass the
student (an ordinary rllabel actor) is scored like every learning-curve point: the faithful reward per
label-decision on the 16 train scenes and the validation OCC / INT / DIST, every label controlled.

The student is saved as an ordinary policy checkpoint (``best.pt``, after the last pass), so
``rllabel train --init-from`` can start PPO from it (the other half of the question: does rllabel's PPO
keep, lose or improve a good policy?). A policy cloned from the authors' is never shipped: it would carry
their weights' behaviour.

    python train/dagger_init.py --teacher authors --dataset nba --passes 4 --embed 32 --hidden 64 --out runs/nba-clone-authors
    python train/dagger_init.py --teacher force --dataset nba --passes 4 --embed 32 --hidden 64 --out runs/nba-dagger-force
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from rllabel.baselines.force import TUNED, ForceBaseline
from rllabel.data.registry import load_dataset
from rllabel.envs import config_for, split_indices
from rllabel.envs.rollout import DecisionLog, TeacherStudent, discounted_returns, rollout
from rllabel.envs.factory import make_world
from rllabel.experiments.distill import fit
from rllabel.models.authors import AuthorsPolicy, resolve_model
from rllabel.models.policy import LearnedPolicy, ModelConfig, make_actor, make_critic, policy_state
from rllabel.profiles import profile
from rllabel.training.ppo import faithful_config, method_score, policy_env


def collect(dataset, env_cfg, teacher, student=None, gamma=0.995, seed=0) -> dict:
    """One pass over the train scenes: rllabel observations, the teacher's actions, discounted returns."""
    ids = split_indices(dataset, "train")[:16]
    world = make_world([dataset.scenes[i] for i in ids], dataset.kind, env_cfg, seed=seed)
    method = TeacherStudent(teacher, student)
    log = DecisionLog(method, extra=("target",))
    rollout(world, method, [log], scene_ids=np.arange(world.num_envs))
    valid = log.stacked("controlled")
    ret = discounted_returns(log.stacked("reward"), valid, gamma)
    out = {k: torch.from_numpy(log.stacked(k)[valid]) for k in ("own", "neighbours", "neighbour_mask", "target")}
    out["return"] = torch.from_numpy(ret[valid].astype(np.float32))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", default="nba")
    ap.add_argument("--teacher", choices=["authors", "force"], default="authors")
    ap.add_argument("--model", default=None, help="authors' ONNX file (default: the data set's)")
    ap.add_argument("--passes", type=int, default=4)
    ap.add_argument("--updates", type=int, default=2000, help="regression updates (batch 1024) after each pass")
    ap.add_argument("--embed", type=int, default=32)
    ap.add_argument("--hidden", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    dataset = load_dataset(a.dataset)
    base = config_for(dataset)
    if a.teacher == "authors":
        teacher = AuthorsPolicy(resolve_model(a.model, a.dataset), base, dataset.scenes)
        env_cfg = replace(base, **teacher.env_overrides)
    else:
        teacher, env_cfg = ForceBaseline(base, TUNED[profile(dataset).key]), base
    score_cfg = faithful_config(env_cfg)
    probe = make_world([dataset.scenes[0]], dataset.kind, env_cfg)
    probe.reset(scene_ids=np.arange(1))
    own_dim, neigh_dim = probe.obs.self_features.shape[-1], probe.obs.neighbours.shape[-1]
    model_cfg = ModelConfig(embed=a.embed, hidden=a.hidden)
    dims = (own_dim, neigh_dim, 2)
    actor, critic = make_actor(*dims, model_cfg), make_critic(own_dim, neigh_dim, model_cfg)
    train_ids, val_ids = split_indices(dataset, "train")[:16], split_indices(dataset, "val")
    history = []
    data = None
    for p in range(a.passes):
        t0 = time.perf_counter()
        new = collect(dataset, env_cfg, teacher, LearnedPolicy(actor) if p else None, seed=a.seed + p)
        data = new if data is None else {k: torch.cat([data[k], new[k]]) for k in data}
        t1 = time.perf_counter()
        actor.train()
        stats = fit(actor, critic, data, a.updates, seed=a.seed + p)
        actor.eval()
        t2 = time.perf_counter()
        val = method_score(dataset, LearnedPolicy(actor), score_cfg, val_ids)
        rec = {"pass": p + 1, "samples": stats["samples"], "bc_mse": stats["bc_mse"],
               "train_scenes_reward": method_score(dataset, LearnedPolicy(actor), score_cfg, train_ids)["reward"],
               **{f"val_{k}": v for k, v in val.items()}, "collect_s": t1 - t0, "fit_s": t2 - t1}
        history.append(rec)
        print(json.dumps(rec), flush=True)
        torch.save(policy_state(actor, dims, model_cfg, dataset.name, {
            "critic": critic.state_dict(), **policy_env(env_cfg),
            "train": {"step": 0, "dagger_teacher": getattr(teacher, "path", a.teacher), "pass": p + 1,
                                           "val": val}}), out / "best.pt")
    (out / "dagger.json").write_text(json.dumps(history, indent=1))


if __name__ == "__main__":
    main()
