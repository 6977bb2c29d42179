"""PPO for label placement, assembled from TorchRL's pieces (Collector, GAE estimates, ClipPPOLoss).

The loop in one function (``train``): collect ``num_envs x horizon`` decisions with the stochastic actor,
compute GAE per agent, keep only the agent-steps of present, controlled labels (padded slots and labels
outside the curriculum are masked out of the loss and of advantage normalisation), run a few epochs of
clipped-PPO minibatch updates, and every few iterations score the deterministic policy on the validation
scenes, keeping the best checkpoint. Checkpoints are written atomically; ``resume`` continues a killed run
from its last checkpoint; Ctrl-C saves one before exiting.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.objectives import ClipPPOLoss

from rllabel.data.augment import training_scenes
from rllabel.envs import config_for, make_env, split_indices
from rllabel.envs.config import RewardConfig
from rllabel.errors import RLLabelError
from rllabel.evaluation.quick import run_quick
from rllabel.evaluation.rollout import make_world
from rllabel.geometry.metrics import objective
from rllabel.models.policy import (LearnedPolicy, ModelConfig, actor_net, dims_from_env, make_actor,
                                   TRAINING_FORMAT, load_checkpoint, make_critic, policy_state, read_torch_file)
from rllabel.profiles import profile
from rllabel.training.advantages import KEYS, masked_gae
from rllabel.training.config import TrainConfig, controlled_at, schedules

STATE_FILE = "checkpoint.pt"
BEST_FILE = "best.pt"


def atomic_save(obj, path: Path) -> None:
    """Write to a temporary file, then rename: a crash never leaves a half-written checkpoint."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _agent_dones(data: TensorDict) -> None:
    """Per-agent done/terminated [B, T, M, 1]: the episode's, or the label's object leaving the scene."""
    mask = data["agents", "mask"]
    next_mask = data["next", "agents", "mask"]
    done = data["next", "done"].unsqueeze(-2).expand(*mask.shape, 1)
    term = data["next", "terminated"].unsqueeze(-2).expand(*mask.shape, 1)
    left = (mask & ~next_mask).unsqueeze(-1)
    data.set(("next", "agents", "done"), done | left)
    data.set(("next", "agents", "terminated"), term | left)


class EnvFactory:
    """Builds a training environment inside a collector worker process (picklable: data loaded there)."""

    def __init__(self, dataset_name: str, num_envs: int, seed: int, config, augment: tuple[str, ...] = (),
                 extra_train: str = ""):
        self.dataset_name, self.num_envs, self.seed, self.config = dataset_name, num_envs, seed, config
        self.augment, self.extra_train = augment, extra_train

    def __call__(self):
        from rllabel.data import load_dataset

        torch.set_num_threads(1)
        dataset = training_scenes(load_dataset(self.dataset_name), self.extra_train, self.augment)
        return make_env(dataset, "train", num_envs=self.num_envs, seed=self.seed, config=self.config)


def make_collector(dataset, env, actor, env_cfg, cfg: TrainConfig):
    """TorchRL's single-process ``Collector``, or a ``MultiSyncCollector`` over ``cfg.workers`` processes."""
    frames = cfg.num_envs * cfg.horizon
    if cfg.workers <= 1:
        return Collector(env, actor, frames_per_batch=frames, total_frames=-1, auto_register_policy_transforms=False)
    from torchrl.collectors import MultiSyncCollector

    if len({n for _, n in cfg.curriculum}) > 1:
        raise RLLabelError("collection in several processes cannot follow the curriculum; add --no-curriculum")
    if cfg.num_envs % cfg.workers:
        raise RLLabelError(f"--num-envs {cfg.num_envs} must be a multiple of --workers {cfg.workers}")
    factories = [EnvFactory(dataset.name, cfg.num_envs // cfg.workers, cfg.seed + 1000 * i, env_cfg, cfg.augment,
                            cfg.extra_train) for i in range(cfg.workers)]
    return MultiSyncCollector(factories, actor, frames_per_batch=frames, total_frames=-1)


def validation_score(dataset, actor, env_cfg, scene_ids) -> dict:
    """OCC, INT, DIST_m, the objective and the reward per label-decision of the deterministic policy on
    ``scene_ids``, every label controlled."""
    return method_score(dataset, LearnedPolicy(actor), env_cfg, scene_ids)


def method_score(dataset, policy, env_cfg, scene_ids) -> dict:
    """The same scores for any placement method (the yardsticks of a learning curve are scored this way)."""
    world = make_world([dataset.scenes[i] for i in scene_ids], dataset.kind, env_cfg)
    m = run_quick(world, policy, np.arange(world.num_envs))
    frames = m["label_frames"].sum()
    out = {"OCC": float((m["OCC"] * m["label_frames"]).sum() / frames),
           "INT": float((m["INT"] * m["label_frames"]).sum() / frames),
           "DIST_m": float(m["extra_m"].sum() / m["labels"].sum())}
    out["objective"] = objective(out["OCC"], out["INT"], out["DIST_m"])
    out["reward"] = float(m["reward"].sum() / max(m["decisions"].sum(), 1))
    return out


PRE_PPO_HOOKS: dict = {}
"""Steps an experiment runs on the fresh actor and critic before PPO, by name (``rllabel.experiments``
registers 'distill', the look-ahead teacher's DAgger passes); each is called as
``hook(dataset, actor, critic, env_cfg, cfg, dims, out, state, log)`` and returns its history."""


def faithful_config(env_cfg):
    """The paper's task for scoring: rllabel's reward variants off, the authors' fixed viewpoint."""
    paper = RewardConfig()
    return replace(env_cfg, reward=replace(env_cfg.reward, offset_path_penalty=0.0, label_path_penalty=0.0,
                                           occlusion_penalty=paper.occlusion_penalty,
                                           crossing_penalty=paper.crossing_penalty), yaw_range=(0.0, 0.0),
                   pitch_range=(45.0, 45.0), initial_offset=0.0)


def explained_variance(value: torch.Tensor, target: torch.Tensor) -> float:
    """1 - Var(target - value) / Var(target): how much of the return the critic explains (1 = all)."""
    var = float(target.var())
    return float("nan") if var == 0 else 1.0 - float((target - value).var()) / var


def policy_env(env_cfg, dataset=None) -> dict:
    """The environment a policy checkpoint was trained in: the full task configuration (``env``, read back by
    ``rllabel export`` and the runtime), the data set's profile, and the residual settings it must be evaluated
    with (read back by ``load_policy``)."""
    out = {"residual_force": env_cfg.residual_force or "", "residual_dead_band": float(env_cfg.residual_dead_band),
           "env": env_cfg.to_dict()}
    if dataset is not None:
        out["profile"] = profile(dataset).key
    return out


def init_from_checkpoint(actor, critic, cfg: TrainConfig, dims, log=print) -> None:
    """Load ``cfg.init_from``'s actor (and critic, where the file has one) into the fresh networks."""
    state = load_checkpoint(cfg.init_from)
    if list(state.get("dims", [])) != list(dims) or ModelConfig.from_dict(state.get("model", {})) != cfg.model:
        raise RLLabelError(f"--init-from {cfg.init_from} has a different model or observation "
                           f"({state.get('dims')}, {state.get('model')}); give the same --embed/--hidden")
    actor.load_state_dict(state["actor"])
    if isinstance(state.get("critic"), dict):
        critic.load_state_dict(state["critic"])
    log(f"PPO starts from the policy in {cfg.init_from}" + ("" if "critic" in state else " (fresh critic)"))


def train(dataset, cfg: TrainConfig, out_dir: str | Path, resume: bool = False, progress: bool = True,
          log=print, tensorboard: bool = True, profile_env: bool = False) -> dict:
    """Train a policy on ``dataset``'s train scenes; returns a summary (also written to ``summary.json``).

    ``profile_env`` (one collector in this process only) also logs how much of each collection the
    simulation's step and its observation took (``time/env_step_s``, ``time/observation_s``), so that
    ``rllabel bench train`` can split collection into simulation and the actor's inference.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # Extra and augmented scenes join the train split only; validation scenes keep their indices.
    dataset = training_scenes(dataset, cfg.extra_train, cfg.augment)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    residual = profile(dataset).key if cfg.residual else None
    if cfg.teacher_passes and not cfg.residual:
        raise RLLabelError("the look-ahead teacher corrects the force baseline: --teacher-passes needs --residual")
    env_cfg = config_for(dataset, yaw_range=cfg.yaw_range, pitch_range=cfg.pitch_range, residual_force=residual,
                         residual_dead_band=cfg.residual_dead_band if residual else 0.0)
    if not cfg.crossing_weight > 0:
        raise RLLabelError(f"the crossing weight must be positive, not {cfg.crossing_weight}")
    late_terms = (cfg.offset_path_penalty, cfg.label_path_penalty, cfg.crossing_weight)
    unpriced_reward = env_cfg.reward
    if late_terms != (0.0, 0.0, 1.0):
        env_cfg = replace(env_cfg, reward=replace(
            env_cfg.reward, offset_path_penalty=cfg.offset_path_penalty, label_path_penalty=cfg.label_path_penalty,
            crossing_penalty=env_cfg.reward.crossing_penalty * cfg.crossing_weight))
        if cfg.offset_path_penalty_from and cfg.workers > 1:
            raise RLLabelError("collection in several processes cannot switch reward variants on late; "
                               "drop --workers or --path-penalty-from")
    if cfg.overlap_feature:
        env_cfg = replace(env_cfg, observation=replace(env_cfg.observation, overlap=True))
    if cfg.occlusion_weight != 1.0:
        if not cfg.occlusion_weight > 0:
            raise RLLabelError(f"the occlusion weight must be positive, not {cfg.occlusion_weight}")
        env_cfg = replace(env_cfg, reward=replace(env_cfg.reward,
                                                  occlusion_penalty=env_cfg.reward.occlusion_penalty * cfg.occlusion_weight))
    # Only the training environment has exploring starts; validation and scoring start above the objects.
    train_env_cfg = replace(env_cfg, initial_offset=cfg.initial_offset)
    val_ids = split_indices(dataset, "val")
    env = make_env(dataset, "train", num_envs=cfg.num_envs, seed=cfg.seed, config=train_env_cfg,
                   action_clip=cfg.model.action_clip)
    unpriced_train_cfg = replace(train_env_cfg, reward=replace(
        train_env_cfg.reward, offset_path_penalty=0.0, label_path_penalty=0.0,
        crossing_penalty=unpriced_reward.crossing_penalty))

    def price_from(step: int) -> None:
        """Switch the training scenes' late reward variants on once ``step`` reaches ``cfg.offset_path_penalty_from``."""
        env.world.config = train_env_cfg if step >= cfg.offset_path_penalty_from else unpriced_train_cfg

    dims = dims_from_env(env)
    if cfg.ratio not in ("joint", "per-component"):
        raise RLLabelError(f"unknown PPO ratio {cfg.ratio!r}; expected 'joint' or 'per-component'")
    if cfg.ratio == "per-component" and cfg.model.head != "clipped-normal":
        raise RLLabelError("the per-component ratio needs the Gaussian head (clipped-normal)")
    actor = make_actor(*dims, cfg.model, per_component_log_prob=cfg.ratio == "per-component")
    critic = make_critic(dims[0], dims[1], cfg.model)
    # ML-Agents weighs the entropy averaged over the action's components; TorchRL's IndependentNormal sums them.
    # With the per-component ratio, TorchRL averages both the surrogate and the entropy over the components
    # where ML-Agents sums the surrogate: halving the entropy weight keeps ML-Agents' balance between the two.
    entropy_per_component = 1.0 / dims[2] if cfg.model.head == "clipped-normal" else 1.0
    loss = ClipPPOLoss(actor, critic, clip_epsilon=cfg.clip, entropy_coeff=cfg.entropy * entropy_per_component,
                       critic_coeff=cfg.value_coef, loss_critic_type=cfg.value_loss,
                       clip_value=cfg.clip if cfg.clip_value else None, normalize_advantage=False)
    loss.set_keys(**KEYS)
    optim = torch.optim.Adam(loss.parameters(), lr=cfg.lr)
    state = {"step": 0, "iteration": 0, "best": math.inf, "wall_s": 0.0, "history": []}
    ckpt_path = out / STATE_FILE
    saved: dict = {}
    resume_distillation = resume and not ckpt_path.is_file() and (out / "distill.pt").is_file()
    if resume_distillation:
        log(f"resuming the distillation saved in {out / 'distill.pt'}")
    elif resume:
        if not ckpt_path.is_file():
            raise RLLabelError(f"nothing to resume in {out}: {STATE_FILE} not found")
        saved = read_torch_file(ckpt_path, "training checkpoint")
        if not isinstance(saved, dict) or saved.get("format") != TRAINING_FORMAT:
            raise RLLabelError(f"{ckpt_path} is not an rllabel training checkpoint; start a new --out")
        if saved.get("critic_lookahead"):
            raise RLLabelError(f"{ckpt_path} was trained with rllabel's retired asymmetric critic (critic "
                               "look-ahead); it cannot be resumed, start a new --out")
        # Compared as configurations: a checkpoint written before a model field existed has that field's old value.
        if saved.get("dims") != list(dims) or ModelConfig.from_dict(saved.get("model") or {}) != cfg.model:
            raise RLLabelError(f"{ckpt_path} was trained with a different model or observation; start a new --out")
        if saved.get("extra_train", "") != cfg.extra_train:
            raise RLLabelError(f"{ckpt_path} was trained with extra train scenes {saved.get('extra_train', '')!r}, "
                               f"not {cfg.extra_train!r}; resume with the run's own settings or start a new --out")
        pricing = (float(saved.get("offset_path_penalty", 0.0)), float(saved.get("label_path_penalty", 0.0)),
                   float(saved.get("crossing_weight", 1.0)), int(saved.get("offset_path_penalty_from", 0)))
        if pricing != (*late_terms, cfg.offset_path_penalty_from) and cfg.offset_path_penalty_from < saved["step"]:
            raise RLLabelError(f"{ckpt_path} was trained with offset path penalty {pricing[0]}, label path penalty "
                               f"{pricing[1]} and crossing weight {pricing[2]} from step {pricing[3]:,}; a resumed "
                               "run can change these only from its step on: add "
                               f"--path-penalty-from {saved['step']}")
        if tuple(saved.get("augment", ())) != tuple(cfg.augment):
            raise RLLabelError(f"{ckpt_path} was trained with augmentation {list(saved.get('augment', ()))}, "
                               f"not {list(cfg.augment)}; resume with the run's own settings or start a new --out")
        actor.load_state_dict(saved["actor"])
        critic.load_state_dict(saved["critic"])
        optim.load_state_dict(saved["optim"])
        state.update({k: saved[k] for k in ("step", "iteration", "best", "wall_s")})
        torch.set_rng_state(saved["torch_rng"])
        env.world.rng.bit_generator.state = json.loads(saved["np_rng"])
        log(f"resumed from {ckpt_path} at step {state['step']:,} (iteration {state['iteration']})")
    with open(out / "config.json", "w") as f:
        json.dump({"dataset": dataset.name, "profile": profile(dataset).key, "train": cfg.to_dict(),
                   "env": env_cfg.to_dict()}, f, indent=1)

    def save_state():
        atomic_save({
            "format": TRAINING_FORMAT, "dims": list(dims), "model": asdict(cfg.model),
            "actor": actor.state_dict(), "critic": critic.state_dict(), "optim": optim.state_dict(),
            "step": state["step"], "iteration": state["iteration"], "best": state["best"],
            "wall_s": state["wall_s"], "torch_rng": torch.get_rng_state(),
            "np_rng": json.dumps(env.world.rng.bit_generator.state),
            "augment": list(cfg.augment), "extra_train": cfg.extra_train,
            "offset_path_penalty": cfg.offset_path_penalty, "label_path_penalty": cfg.label_path_penalty,
            "crossing_weight": cfg.crossing_weight, "offset_path_penalty_from": cfg.offset_path_penalty_from,
            "warm_start_done": state["warm_start_done"],
        }, ckpt_path)

    if cfg.init_from and not resume:
        init_from_checkpoint(actor, critic, cfg, dims, log)
    elif cfg.model.input_norm and not resume:  # a resumed run's statistics come back with its weights
        from rllabel.training.warm_start import observation_stats

        stats = observation_stats(dataset, env_cfg, seed=cfg.seed)
        for net in (actor_net(actor), critic.module):
            net.encoder.set_input_norm(*stats)
        log("input standardisation fixed from the tuned force baseline's observations on the train scenes")
    # Behaviour-cloning updates still to do: all of them in a new run, the rest after an interrupted one.
    state["warm_start_done"] = int(saved.get("warm_start_done", cfg.warm_start_steps)) if resume and ckpt_path.is_file() else 0
    remaining = cfg.warm_start_steps - state["warm_start_done"]
    if cfg.warm_start_steps and remaining > 0:
        from rllabel.training.warm_start import warm_start

        if state["warm_start_done"]:
            log(f"continuing the warm start after update {state['warm_start_done']} of {cfg.warm_start_steps}")
        state["warm_start"] = warm_start(dataset, actor, critic, env_cfg, cfg.gamma, remaining, seed=cfg.seed, log=log)
        state["warm_start_done"] += state["warm_start"]["updates"]
        if state["warm_start"].get("interrupted"):  # Ctrl-C: keep what was learnt, --resume continues it
            save_state()
            log(f"interrupted during the warm start: checkpoint saved after update {state['warm_start_done']} of "
                f"{cfg.warm_start_steps} in {ckpt_path}; continue with --resume {out}")
            raise KeyboardInterrupt
        if not cfg.residual:  # explore around the imitated policy, not away from it
            with torch.no_grad():
                actor_net(actor).log_std.fill_(cfg.warm_start_log_std)
        atomic_save(policy_state(actor, dims, cfg.model, dataset.name, {"train": {"step": 0, "warm_start": True},
                                                                          **policy_env(env_cfg, dataset)}),
                    out / "warm_start.pt")
    if cfg.teacher_passes:
        if "distill" not in PRE_PPO_HOOKS:
            raise RLLabelError("--teacher-passes is rllabel's distillation experiment: import rllabel.experiments "
                               "(the rllabel command does) to enable it")
        state["distill"] = PRE_PPO_HOOKS["distill"](dataset, actor, critic, env_cfg, cfg, dims, out, state, log)
        save_state()
    env.world.num_controlled = controlled_at(cfg, state["step"] / max(cfg.total_steps, 1))
    price_from(state["step"])
    collector = make_collector(dataset, env, actor, train_env_cfg, cfg)
    profiling = profile_env and cfg.workers <= 1
    if profiling:
        env.world.profile = {}
    score_cfg = faithful_config(env_cfg)
    train_ids = split_indices(dataset, "train")[:16]  # the paper's train scenes (augmented copies come after)
    csv_path = out / "progress.csv"
    new_csv = not csv_path.exists() or not resume
    csv_file = open(csv_path, "w" if new_csv else "a", newline="")
    writer = None
    tb = None
    if tensorboard:
        try:
            from torch.utils.tensorboard import SummaryWriter

            tb = SummaryWriter(str(out / "tb"))
        except Exception:  # tensorboard missing: CSV only
            tb = None
    bar = None
    if progress:
        from tqdm import tqdm

        # Not on a terminal (a log file), a bar would write one carriage-return update after another.
        bar = tqdm(total=cfg.total_steps, initial=state["step"], unit="step", unit_scale=True, dynamic_ncols=True,
                   disable=not sys.stderr.isatty())
    interrupted = False
    previous = signal.getsignal(signal.SIGINT)

    def on_sigint(signum, frame):
        nonlocal interrupted
        interrupted = True

    signal.signal(signal.SIGINT, on_sigint)
    t_start = time.perf_counter() - state["wall_s"]
    try:
        # --total-steps 0 after a distillation: the distilled actor is the result, no PPO.
        pending, pending_n, t_iter = [], 0, time.perf_counter()
        rollout = {"reward": 0.0, "occlusions": 0.0, "crossings": 0.0, "agent_steps": 0.0}
        # Where an update's wall time goes: collection (simulation and the actor's sampling), GAE (the
        # critic over the batch), PPO minibatch updates, and the deterministic evaluations.
        timing = {"collect_s": 0.0, "gae_s": 0.0, "update_s": 0.0}
        t_mark = time.perf_counter()
        for data in (collector if state["step"] < cfg.total_steps else ()):
            timing["collect_s"] += time.perf_counter() - t_mark
            t_gae = time.perf_counter()
            if data.batch_dims > 2:  # several workers: [workers, envs, time] -> [envs, time]
                data = data.reshape(-1, data.shape[-1])
            frac = state["step"] / cfg.total_steps
            _agent_dones(data)
            mask = data["agents", "mask"]
            data.set(("next", "agents", "reward"), data["next", "agents", "reward"] * cfg.reward_scale)
            masked_gae(data, critic, cfg.gamma, cfg.lmbda)  # TorchRL's GAE, the critic only where it counts
            pending.append(TensorDict({"agents": data["agents"][mask]}, batch_size=[int(mask.sum())]))
            timing["gae_s"] += time.perf_counter() - t_gae
            pending_n += int(mask.sum())
            info = data["next", "agents", "info"]
            valid = mask.unsqueeze(-1).float()
            rollout["reward"] += float((data["next", "agents", "reward"] * valid).sum())
            rollout["occlusions"] += float((info["occlusions"] * valid).sum())
            rollout["crossings"] += float((info["crossings"] * valid).sum())
            rollout["agent_steps"] += float(valid.sum())
            if pending_n < cfg.buffer_size and state["step"] + pending_n < cfg.total_steps and not interrupted:
                t_mark = time.perf_counter()
                continue  # ML-Agents' buffer: keep collecting with the same policy before updating
            t_update = time.perf_counter()
            samples = torch.cat(pending) if len(pending) > 1 else pending[0]
            pending, pending_n = [], 0
            adv = samples["agents", "advantage"]
            samples.set(("agents", "advantage"), (adv - adv.mean()) / (adv.std() + 1e-8))
            n = samples.shape[0]
            sched = schedules(cfg, frac)
            lr = sched["lr"]
            for g in optim.param_groups:
                g["lr"] = lr
            loss.clip_epsilon.fill_(sched["clip"])
            if cfg.clip_value:
                loss.clip_value.fill_(sched["clip"])
            loss.entropy_coeff.fill_(sched["entropy"] * entropy_per_component)
            ev = explained_variance(samples["agents", "state_value"], samples["agents", "value_target"])
            stats = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0}
            updates = 0
            for _ in range(cfg.epochs):
                perm = torch.randperm(n)
                for s in range(0, n, cfg.minibatch):
                    mb = samples[perm[s:s + cfg.minibatch]]
                    lv = loss(mb)
                    total = lv["loss_objective"] + lv["loss_critic"] + lv["loss_entropy"]
                    optim.zero_grad()
                    total.backward()
                    if cfg.max_grad_norm:
                        torch.nn.utils.clip_grad_norm_(loss.parameters(), cfg.max_grad_norm)
                    optim.step()
                    for k in stats:
                        stats[k] += float(lv[k].detach())
                    updates += 1
            collector.update_policy_weights_()
            timing["update_s"] += time.perf_counter() - t_update
            state["step"] += n
            state["iteration"] += 1
            state["wall_s"] = time.perf_counter() - t_start
            env.world.num_controlled = controlled_at(cfg, state["step"] / cfg.total_steps)
            price_from(state["step"])
            steps_per_decision = env.config.physics_steps_per_decision
            agent_steps = max(rollout["agent_steps"], 1.0)
            row = {
                "step": state["step"], "iteration": state["iteration"], "wall_s": round(state["wall_s"], 1),
                "steps_per_s": round(n / max(time.perf_counter() - t_iter, 1e-9) if state["iteration"] == 1 else state["step"] / max(state["wall_s"], 1e-9), 1),
                "train/reward": rollout["reward"] / agent_steps,
                "train/occlusions": rollout["occlusions"] / agent_steps / steps_per_decision,
                "train/crossings": rollout["crossings"] / agent_steps / steps_per_decision,
                "train/controlled": env.world.num_controlled,
                "train/lr": lr, "train/clip": sched["clip"], "train/entropy_coef": sched["entropy"],
                "train/log_std": float(actor_net(actor).log_std.detach().mean()), "train/explained_variance": ev,
                **{f"train/{k}": v / max(updates, 1) for k, v in stats.items()},
                **{f"time/{k}": round(v, 4) for k, v in timing.items()},
            }
            if profiling:  # the simulation's share of this update's collections
                prof = env.world.profile
                row["time/env_step_s"] = round(prof.get("step_s", 0.0), 4)
                row["time/observation_s"] = round(prof.get("observation_s", 0.0), 4)
                env.world.profile = {}
            rollout = {k: 0.0 for k in rollout}
            timing = {k: 0.0 for k in timing}
            if state["iteration"] % cfg.eval_every == 0 or state["step"] >= cfg.total_steps or interrupted:
                t_eval = time.perf_counter()
                val = validation_score(dataset, actor, score_cfg, val_ids)
                row.update({f"val/{k}": v for k, v in val.items()})
                row["train_scenes/reward"] = validation_score(dataset, actor, score_cfg, train_ids)["reward"]
                row["eval_s"] = round(time.perf_counter() - t_eval, 1)
                if val["objective"] < state["best"]:
                    state["best"] = val["objective"]
                    atomic_save(policy_state(actor, dims, cfg.model, dataset.name, {
                        "critic": critic.state_dict(), **policy_env(env_cfg, dataset),
                        "train": {"step": state["step"], "iteration": state["iteration"], "seed": cfg.seed,
                                  "wall_s": state["wall_s"], "val": val}}), out / BEST_FILE)
            if writer is None:
                extra = [f"val/{k}" for k in ("OCC", "INT", "DIST_m", "objective", "reward")] + ["train_scenes/reward", "eval_s"]
                writer = csv.DictWriter(csv_file, fieldnames=list(row.keys()) + [k for k in extra if k not in row],
                                        extrasaction="ignore")
                if new_csv:
                    writer.writeheader()
            writer.writerow(row)
            csv_file.flush()
            if tb is not None:
                for k, v in row.items():
                    if isinstance(v, (int, float)) and k not in ("step",):
                        tb.add_scalar(k, v, state["step"])
            if bar is not None:
                bar.update(n)
                eta = (cfg.total_steps - state["step"]) / max(state["step"] / max(state["wall_s"], 1e-9), 1e-9)
                bar.set_postfix_str(f"reward {row['train/reward']:+.3f} occ {row['train/occlusions']:.3f} "
                                    f"int {row['train/crossings']:.3f} labels {row['train/controlled']} "
                                    + (f"val {row['val/objective']:.3f} " if "val/objective" in row else "")
                                    + f"eta {eta / 60:.0f}m")
            save_state()
            t_iter = t_mark = time.perf_counter()
            if interrupted:
                log(f"interrupted: checkpoint saved at step {state['step']:,} in {ckpt_path}")
                break
            if state["step"] >= cfg.total_steps:
                break
    finally:
        signal.signal(signal.SIGINT, previous)
        collector.shutdown()
        csv_file.close()
        if tb is not None:
            tb.close()
        if bar is not None:
            bar.close()
    summary = {"dataset": dataset.name, "steps": state["step"], "iterations": state["iteration"],
               "wall_s": state["wall_s"], "steps_per_s": state["step"] / max(state["wall_s"], 1e-9),
               "best_val_objective": state["best"], "interrupted": interrupted, "seed": cfg.seed, "out": str(out),
               "warm_start_s": state.get("warm_start", {}).get("wall_s", 0.0)}
    with open(out / "summary.json", "w") as f:
        json.dump(summary, f, indent=1)
    return summary
