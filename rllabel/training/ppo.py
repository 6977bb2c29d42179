"""PPO for label placement, assembled from TorchRL's pieces (Collector, GAE estimates, ClipPPOLoss).

``train`` reads as the loop it runs: build the task and the learner (:mod:`rllabel.training.task`,
:mod:`rllabel.training.update`), restore a checkpoint when resuming, then repeat: collect ``num_envs x
horizon`` decisions with the stochastic actor, compute GAE per agent (:func:`masked_gae`), keep the agent-steps
of present, controlled labels, update (:func:`ppo_update`), and every few updates score the deterministic
policy on the validation scenes, keeping the best. The run folder (:mod:`rllabel.training.run_folder`) owns the
files: atomic checkpoints, ``progress.csv`` and TensorBoard, and Ctrl-C / SIGTERM handling.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from rllabel.envs.config import RewardConfig
from rllabel.errors import RLLabelError
from rllabel.evaluation.quick import run_quick
from rllabel.evaluation.rollout import make_world
from rllabel.geometry.metrics import objective
from rllabel.models.policy import (LearnedPolicy, ModelConfig, actor_net, dims_from_env, make_actor,
                                   TRAINING_FORMAT, load_checkpoint, make_critic, policy_state, read_torch_file)
from rllabel.profiles import profile
from rllabel.training.advantages import masked_gae
from rllabel.training.config import (TrainConfig, config_from_dict, controlled_at, reward_from_legacy,
                                     reward_terms_at, schedule_fraction, schedules)
from rllabel.training.run_folder import (BEST_FILE, STATE_FILE, Interrupts, ProgressLog, RunFolder, atomic_save)
from rllabel.training.task import (EnvFactory, TrainingTask, agent_dones, build_task, make_collector,  # noqa: F401
                                   resolve_device)
from rllabel.training.update import Learner, explained_variance, make_learner, ppo_update  # noqa: F401

_agent_dones = agent_dones  # the name older scripts import
RUN_FORMAT = "rllabel-run-2"
"""``config.json``'s format: 2 holds the reward terms and phases and the recipe's ``--set`` values (a run folder
without the key is of format 1, with flat reward settings, and resumes through
:func:`rllabel.training.config.reward_from_legacy`)."""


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
"""Steps an experiment runs on the fresh actor and critic before PPO, by name (``rllabel.experiments.register``
registers 'distill', the look-ahead teacher's DAgger passes); each is called as
``hook(dataset, actor, critic, env_cfg, cfg, dims, out, state, log)`` and returns its history."""


def faithful_config(env_cfg):
    """The paper's task for an environment configuration: the paper's occlusion and crossing terms, no DIST
    pricing, the authors' fixed viewpoint, starts above the objects (the data set's movement term is kept)."""
    paper = RewardConfig(movement_penalty=env_cfg.reward.movement_penalty)
    return replace(env_cfg, reward=paper, yaw_range=(0.0, 0.0), pitch_range=(45.0, 45.0), initial_offset=0.0)


def policy_env(env_cfg, dataset=None) -> dict:
    """The environment a policy checkpoint was trained in: the full task configuration (``env``, read back by
    ``rllabel export`` and the runtime), the data set's profile, and the residual settings it must be evaluated
    with (read back by ``load_policy``)."""
    out = {"residual_force": env_cfg.residual_force or "", "residual_dead_band": float(env_cfg.residual_dead_band),
           "env": env_cfg.to_dict()}
    if dataset is not None:
        out["profile"] = profile(dataset).key
    return out


def init_from_path(name: str) -> Path:
    """Where ``ppo.init_from`` points: the path as given, or, for ``policies/FILE`` that is not there (an
    installed rllabel run outside a checkout), the file of that name among the shipped policies."""
    path = Path(name)
    if not path.is_file() and path.parts[:1] == ("policies",) and len(path.parts) == 2:
        from rllabel.resources import policies_dir

        shipped = policies_dir() / path.name
        if shipped.is_file():
            return shipped
    return path


def init_from_checkpoint(actor, critic, cfg: TrainConfig, dims, log=print) -> None:
    """Load ``cfg.init_from``'s actor (and critic, where the file has one) into the fresh networks."""
    state = load_checkpoint(init_from_path(cfg.init_from))
    old = list(state.get("dims", []))
    added = dims[1] - old[1] if len(old) == 3 and old[0] == dims[0] and old[2] == dims[2] else 0
    if (old != list(dims) and not (added == 1 and new_features_appended(state, cfg))) or \
            ModelConfig.from_dict(state.get("model", {})) != cfg.model:
        raise RLLabelError(f"ppo.init_from {cfg.init_from} has a different model or observation "
                           f"({state.get('dims')}, {state.get('model')}); give the same [model] widths")
    nets = [("actor", actor)] + ([("critic", critic)] if isinstance(state.get("critic"), dict) else [])
    for key, net in nets:
        weights = state[key]
        if added:
            weights = widen_neighbour_inputs(weights, old[1], added)
        net.load_state_dict(weights)
    log(f"PPO starts from the policy in {cfg.init_from}" + ("" if "critic" in state else " (fresh critic)")
        + (f", its neighbour input widened by {added} feature(s) with zero weights" if added else ""))


def new_features_appended(state: dict, cfg: TrainConfig) -> bool:
    """Whether this run's observation is the checkpoint's with the crossing value switched on (appended last
    to every neighbour), so that the checkpoint's policy can start it unchanged."""
    from rllabel.models.policy import trained_observation

    before = trained_observation(state)
    return (before is not None and cfg.crossing_feature and not before.crossing
            and before.overlap == cfg.overlap_feature)


def widen_neighbour_inputs(weights: dict, old_dim: int, added: int) -> dict:
    """An actor's or critic's state dict with ``added`` neighbour features appended: zero weights in the
    neighbour embedding's first layer (so the policy acts exactly as before until PPO finds a use for them),
    and shift 0 / scale 1 in the input standardisation."""
    out = dict(weights)
    for name, value in weights.items():
        if name.endswith("encoder.neighbour_embed.0.weight"):
            zeros = value.new_zeros(value.shape[0], added)
            out[name] = torch.cat([value[:, :old_dim], zeros, value[:, old_dim:]], 1)  # [neighbour, self] columns
        elif name.endswith("encoder.neighbour_shift"):
            out[name] = torch.cat([value, value.new_zeros(added)])
        elif name.endswith("encoder.neighbour_scale"):
            out[name] = torch.cat([value, value.new_ones(added)])
    return out


# --- resuming ----------------------------------------------------------------------------------------------
def saved_train_config(saved: dict, cfg: TrainConfig) -> TrainConfig:
    """The configuration a training checkpoint was written with (older ones: their flat reward settings)."""
    if isinstance(saved.get("train_config"), dict):
        return config_from_dict(saved["train_config"])
    reward, phases = reward_from_legacy(saved)
    return replace(cfg, reward=reward, phases=phases, augment=tuple(saved.get("augment", ())),
                   extra_train=saved.get("extra_train", ""))


def check_resumable(saved, ckpt_path: Path, cfg: TrainConfig, dims) -> None:
    """A checkpoint resumes only into the configuration it was trained with, up to its step."""
    if not isinstance(saved, dict) or saved.get("format") != TRAINING_FORMAT:
        raise RLLabelError(f"{ckpt_path} is not an rllabel training checkpoint; start a new --out")
    if saved.get("critic_lookahead"):
        raise RLLabelError(f"{ckpt_path} was trained with rllabel's retired asymmetric critic (critic "
                           "look-ahead); it cannot be resumed, start a new --out")
    # Compared as configurations: a checkpoint written before a model field existed has that field's old value.
    if saved.get("dims") != list(dims) or ModelConfig.from_dict(saved.get("model") or {}) != cfg.model:
        raise RLLabelError(f"{ckpt_path} was trained with a different model or observation; start a new --out")
    before = saved_train_config(saved, cfg)
    for name, what in (("extra_train", "extra train scenes"), ("augment", "augmentation"),
                       ("procedural_scenes", "procedural scenes"), ("procedural_seed", "procedural seed"),
                       ("procedural", "procedural parameters")):
        if getattr(before, name) != getattr(cfg, name):
            raise RLLabelError(f"{ckpt_path} was trained with {what} {getattr(before, name)!r}, not "
                               f"{getattr(cfg, name)!r}; resume with the run's own settings or start a new --out")
    step = int(saved["step"])
    starts = {0} | {p.start(c.total_steps) for c in (before, cfg) for p in c.phases}
    for at in sorted(s for s in starts if s < step):
        if reward_terms_at(before, at) != reward_terms_at(cfg, at):
            raise RLLabelError(
                f"{ckpt_path} was trained with the reward terms {reward_terms_at(before, at)} at step {at:,}; a "
                f"resumed run can change the reward only from its step on: add a phase at_step = {step} "
                f"(the --path-penalty-from {step} of older rllabel)")


def restore(learner: Learner, env, out: RunFolder, cfg: TrainConfig, dims, state: dict, log) -> dict:
    """Load the last checkpoint into the learner and the environment's random state; returns it."""
    saved = read_torch_file(out.checkpoint, "training checkpoint")
    check_resumable(saved, out.checkpoint, cfg, dims)
    learner.actor.load_state_dict(saved["actor"])
    learner.critic.load_state_dict(saved["critic"])
    learner.optim.load_state_dict(saved["optim"])
    state.update({k: saved[k] for k in ("step", "iteration", "best", "wall_s")})
    torch.set_rng_state(saved["torch_rng"])
    env.world.rng.bit_generator.state = json.loads(saved["np_rng"])
    log(f"resumed from {out.checkpoint} at step {state['step']:,} (iteration {state['iteration']})")
    return saved


def save_state(out: RunFolder, learner: Learner, env, cfg: TrainConfig, dims, state: dict, recipe_text) -> None:
    """The training checkpoint ``--resume`` continues from (written after every update)."""
    atomic_save({
        "format": TRAINING_FORMAT, "dims": list(dims), "model": asdict(cfg.model),
        "actor": learner.actor.state_dict(), "critic": learner.critic.state_dict(),
        "optim": learner.optim.state_dict(), "step": state["step"], "iteration": state["iteration"],
        "best": state["best"], "wall_s": state["wall_s"], "torch_rng": torch.get_rng_state(),
        "np_rng": json.dumps(env.world.rng.bit_generator.state), "augment": list(cfg.augment),
        "extra_train": cfg.extra_train, "train_config": cfg.to_dict(), "recipe": recipe_text or "",
        "warm_start_done": state["warm_start_done"],
    }, out.checkpoint)


# --- before PPO ---------------------------------------------------------------------------------------------
def prepare_networks(task: TrainingTask, learner: Learner, cfg: TrainConfig, dims, out: RunFolder, state: dict,
                     saved: dict, resume: bool, log) -> None:
    """Fresh weights' starting point: ``init_from``, the input statistics, the warm start, the teacher."""
    actor, critic, dataset = learner.actor, learner.critic, task.dataset
    if cfg.init_from and not resume:
        init_from_checkpoint(actor, critic, cfg, dims, log)
    elif cfg.model.input_norm and not resume:  # a resumed run's statistics come back with its weights
        from rllabel.training.warm_start import observation_stats

        stats = observation_stats(dataset, task.reward_at(0), seed=cfg.seed)
        for net in (actor_net(actor), critic.module):
            net.encoder.set_input_norm(*stats)
        log("input standardisation fixed from the tuned force baseline's observations on the train scenes")
    # Behaviour-cloning updates still to do: all of them in a new run, the rest after an interrupted one.
    state["warm_start_done"] = int(saved.get("warm_start_done", cfg.warm_start_steps)) if saved else 0
    if cfg.warm_start_steps and cfg.warm_start_steps > state["warm_start_done"]:
        run_warm_start(task, learner, cfg, dims, out, state, log)
    if cfg.experiment.teacher_passes:
        if "distill" not in PRE_PPO_HOOKS:
            raise RLLabelError("teacher_passes is rllabel's distillation experiment: import "
                               "rllabel.experiments.register (the rllabel command does) to enable it")
        state["distill"] = PRE_PPO_HOOKS["distill"](task.dataset, actor, critic, task.reward_at(0), cfg, dims,
                                                    out.path, state, log)
        save_state(out, learner, task.env, cfg, dims, state, None)


def run_warm_start(task: TrainingTask, learner: Learner, cfg: TrainConfig, dims, out: RunFolder, state: dict,
                   log) -> None:
    """Behaviour cloning of the tuned force baseline before PPO (resumable after Ctrl-C)."""
    from rllabel.training.warm_start import warm_start

    if state["warm_start_done"]:
        log(f"continuing the warm start after update {state['warm_start_done']} of {cfg.warm_start_steps}")
    remaining = cfg.warm_start_steps - state["warm_start_done"]
    env_cfg = task.reward_at(0)
    state["warm_start"] = warm_start(task.dataset, learner.actor, learner.critic, env_cfg, cfg.gamma, remaining,
                                     seed=cfg.seed, log=log)
    state["warm_start_done"] += state["warm_start"]["updates"]
    if state["warm_start"].get("interrupted"):  # Ctrl-C: keep what was learnt, --resume continues it
        save_state(out, learner, task.env, cfg, dims, state, None)
        log(f"interrupted during the warm start: checkpoint saved after update {state['warm_start_done']} of "
            f"{cfg.warm_start_steps} in {out.checkpoint}; continue with --resume {out.path}")
        raise KeyboardInterrupt
    if not cfg.experiment.residual:  # explore around the imitated policy, not away from it
        with torch.no_grad():
            actor_net(learner.actor).log_std.fill_(cfg.warm_start_log_std)
    atomic_save(policy_state(learner.actor, dims, cfg.model, task.dataset.name,
                             {"train": {"step": 0, "warm_start": True}, **policy_env(env_cfg, task.dataset)}),
                out.file("warm_start.pt"))


# --- the loop -----------------------------------------------------------------------------------------------
class Rollout:
    """Sums over the collections of one update: reward per term, occlusions and crossings per agent-step."""

    TERMS = ("occlusion", "crossing", "movement")

    def __init__(self):
        self.sums = {k: 0.0 for k in ("reward", "occlusions", "crossings", "agent_steps", *self.TERMS)}

    def add(self, data: TensorDict, mask: torch.Tensor) -> None:
        valid = mask.unsqueeze(-1).float()
        agents = data["next", "agents"]
        self.sums["reward"] += float((agents["reward"] * valid).sum())
        self.sums["occlusions"] += float((agents["info", "occlusions"] * valid).sum())
        self.sums["crossings"] += float((agents["info", "crossings"] * valid).sum())
        for t in self.TERMS:
            self.sums[t] += float((agents["reward_terms", t] * valid).sum())
        self.sums["agent_steps"] += float(valid.sum())

    def row(self, steps_per_decision: int) -> dict:
        n = max(self.sums["agent_steps"], 1.0)
        return {"train/reward": self.sums["reward"] / n,
                "train/occlusions": self.sums["occlusions"] / n / steps_per_decision,
                "train/crossings": self.sums["crossings"] / n / steps_per_decision,
                **{f"reward/{t}": self.sums[t] / n for t in self.TERMS}}


def next_boundary(cfg: TrainConfig, step: int) -> int:
    """The run's end or the next phase's start after ``step``: an update never crosses one."""
    starts = [p.start(cfg.total_steps) for p in cfg.phases]
    return min([s for s in starts if s > step] + [cfg.total_steps])


def gather(task: TrainingTask, gae_critic, data: TensorDict, cfg: TrainConfig, rollout: Rollout) -> TensorDict:
    """One collection -> the agent-steps of present, controlled labels, with their advantages."""
    if data.batch_dims > 2:  # several workers: [workers, envs, time] -> [envs, time]
        data = data.reshape(-1, data.shape[-1])
    agent_dones(data)
    mask = data["agents", "mask"]
    data.set(("next", "agents", "reward"), data["next", "agents", "reward"] * cfg.reward_scale)
    masked_gae(data, gae_critic, cfg.gamma, cfg.lmbda)  # TorchRL's GAE, the critic only where it counts
    rollout.add(data, mask)
    return TensorDict({"agents": data["agents"][mask]}, batch_size=[int(mask.sum())])


def validate(task: TrainingTask, actor, cfg: TrainConfig, dims, state: dict, out: RunFolder, row: dict) -> None:
    """Score the deterministic policy on the validation scenes; keep it in ``best.pt`` when it is the best."""
    t_eval = time.perf_counter()
    val = validation_score(task.dataset, actor, task.scoring, task.val_ids)
    row.update({f"val/{k}": v for k, v in val.items()})
    chosen_by = [val["objective"]]
    for name, ds, ids, env_cfg in task.selection:  # a suite's validation part, where the recipe asks for it
        score = validation_score(ds, actor, env_cfg, ids)
        row.update({f"select/{name}/{k}": score[k] for k in ("OCC", "INT", "DIST_m", "objective")})
        chosen_by.append(score["objective"])
    objective = float(np.mean(chosen_by))
    if task.selection:
        row["select/objective"] = objective
    row["train_scenes/reward"] = validation_score(task.dataset, actor, task.scoring, task.train_ids)["reward"]
    row["eval_s"] = round(time.perf_counter() - t_eval, 1)
    if objective < state["best"]:
        state["best"] = objective
        atomic_save(policy_state(actor, dims, cfg.model, task.dataset.name, {
            "critic": state["gae_critic"].state_dict(), **policy_env(task.reward_at(state["step"]), task.dataset),
            "train": {"step": state["step"], "iteration": state["iteration"], "seed": cfg.seed,
                      "wall_s": state["wall_s"], "val": val, "config": cfg.to_dict(),
                      "recipe": state.get("recipe_text") or ""}}), out.best)


VAL_FIELDS = [f"val/{k}" for k in ("OCC", "INT", "DIST_m", "objective", "reward")] + ["train_scenes/reward", "eval_s"]


def val_fields(task: TrainingTask) -> list[str]:
    """The validation columns of ``progress.csv``: the data set's, then each selection set's."""
    extra = [f"select/{name}/{k}" for name, *_ in task.selection for k in ("OCC", "INT", "DIST_m", "objective")]
    return VAL_FIELDS + extra + (["select/objective"] if task.selection else [])


def update_row(learner: Learner, stats: dict, sched: dict, state: dict, n: int, t_iter: float, timing: dict,
               rollout: Rollout, task: TrainingTask) -> dict:
    """One ``progress.csv`` row: throughput, rollout means per reward term, the update's losses and timings."""
    speed = n / max(time.perf_counter() - t_iter, 1e-9) if state["iteration"] == 1 else \
        state["step"] / max(state["wall_s"], 1e-9)
    return {"step": state["step"], "iteration": state["iteration"], "wall_s": round(state["wall_s"], 1),
            "steps_per_s": round(speed, 1), **rollout.row(task.env.config.physics_steps_per_decision),
            "train/controlled": task.env.world.num_controlled, "train/lr": sched["lr"], "train/clip": sched["clip"],
            "train/entropy_coef": sched["entropy"],
            "train/log_std": float(actor_net(learner.actor).log_std.detach().mean()),
            **{f"train/{k}": v for k, v in stats.items()}, **{f"time/{k}": round(v, 4) for k, v in timing.items()}}


def collect_actor_for(learner: Learner):
    """The actor the collector runs on the CPU: the learner's own on the CPU, else a CPU copy synced per update."""
    if learner.device.type == "cpu":
        return learner.actor, learner.critic
    return copy.deepcopy(learner.actor).cpu(), copy.deepcopy(learner.critic).cpu()


def learner_on(learner: Learner, cfg: TrainConfig, action_dim: int, device: torch.device) -> Learner:
    """The same learner on ``device``: networks moved, loss and optimizer rebuilt there with the state kept."""
    if device.type == "cpu":
        return learner
    optim_state = learner.optim.state_dict()
    moved = make_learner(learner.actor.to(device), learner.critic.to(device), cfg, action_dim, device)
    moved.optim.load_state_dict(optim_state)
    return moved


def sync_collect_actor(learner: Learner, collect_actor, gae_critic) -> None:
    if collect_actor is not learner.actor:
        collect_actor.load_state_dict({k: v.cpu() for k, v in learner.actor.state_dict().items()})
        gae_critic.load_state_dict({k: v.cpu() for k, v in learner.critic.state_dict().items()})


def train(dataset, cfg: TrainConfig, out_dir: str | Path, resume: bool = False, progress: bool = True,
          log=print, tensorboard: bool = True, profile_env: bool = False, recipe_text: str | None = None,
          recipe_sets: list | None = None) -> dict:
    """Train a policy on ``dataset``'s train scenes; returns a summary (also written to ``summary.json``).

    ``profile_env`` (one collector in this process only) also logs how much of each collection the
    simulation's step and its observation took (``time/env_step_s``, ``time/observation_s``), so that
    ``rllabel bench train`` can split collection into simulation and the actor's inference. ``recipe_text`` and
    ``recipe_sets`` (the recipe file and its ``--set`` values) are copied into the run folder and checkpoints.
    """
    out = RunFolder(out_dir)
    out.path.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    if cfg.ratio not in ("joint", "per-component"):
        raise RLLabelError(f"unknown PPO ratio {cfg.ratio!r}; expected 'joint' or 'per-component'")
    if cfg.ratio == "per-component" and cfg.model.head != "clipped-normal":
        raise RLLabelError("the per-component ratio needs the Gaussian head (clipped-normal)")
    device = resolve_device(cfg.device)
    task = build_task(dataset, cfg)
    dims = dims_from_env(task.env)
    actor = make_actor(*dims, cfg.model, per_component_log_prob=cfg.ratio == "per-component")
    # The learner starts on the CPU, where the starting points (warm start, input statistics) are computed,
    # and moves to the training device before the first update.
    learner = make_learner(actor, make_critic(dims[0], dims[1], cfg.model), cfg, dims[2], torch.device("cpu"))
    state = {"step": 0, "iteration": 0, "best": math.inf, "wall_s": 0.0, "history": [], "recipe_text": recipe_text}
    saved: dict = {}
    if resume and out.has_checkpoint():
        saved = restore(learner, task.env, out, cfg, dims, state, log)
    elif resume and not (out.path / "distill.pt").is_file():
        log(f"{out.path} holds no checkpoint (the run stopped before its first update): starting it from step 0")
    out.write_config({"format": RUN_FORMAT, "dataset": task.dataset.name, "profile": profile(task.dataset).key, "train": cfg.to_dict(),
                      "env": task.reward_at(state["step"]).to_dict(), "recipe_sets": list(recipe_sets or [])})
    if recipe_text:
        out.write_recipe_text(recipe_text)
    prepare_networks(task, learner, cfg, dims, out, state, saved, bool(saved), log)
    learner = learner_on(learner, cfg, dims[2], device)
    collect_actor, state["gae_critic"] = collect_actor_for(learner)
    if resume:
        out.repair_progress()
    loop_result = run_loop(task, learner, collect_actor, cfg, dims, out, state, resume, progress, tensorboard,
                           profile_env, log)
    summary = {"dataset": task.dataset.name, "steps": state["step"], "iterations": state["iteration"],
               "wall_s": state["wall_s"], "steps_per_s": state["step"] / max(state["wall_s"], 1e-9),
               "best_val_objective": state["best"], "interrupted": loop_result["interrupted"], "seed": cfg.seed,
               "out": str(out.path), "warm_start_s": state.get("warm_start", {}).get("wall_s", 0.0),
               "device": str(device)}
    out.write_summary(summary)
    return summary


def run_loop(task: TrainingTask, learner: Learner, collect_actor, cfg: TrainConfig, dims, out: RunFolder,
             state: dict, resume: bool, progress: bool, tensorboard: bool, profile_env: bool, log) -> dict:
    """Collect, update, validate, log and checkpoint until ``total_steps`` or a signal."""
    env = task.env
    env.world.num_controlled = controlled_at(cfg, state["step"] / max(cfg.total_steps, 1))
    task.switch_to(state["step"])
    collector = make_collector(task.dataset, env, collect_actor, task.reward_at(0), cfg)
    profiling = profile_env and cfg.workers <= 1
    if profiling:
        env.world.profile = {}
    logbook = ProgressLog(out, append=resume, tensorboard=tensorboard)
    every = f"every {cfg.buffer_size:,} agent-steps or more" if cfg.buffer_size else "after every collection"
    log(f"collecting {cfg.num_envs} scenes x {cfg.horizon} decisions per collection, an update {every}, to step "
        f"{cfg.total_steps:,} (Ctrl-C stops and keeps the last checkpoint)")
    bar = progress_bar(cfg, state) if progress else None
    interrupted = False
    try:
        with Interrupts(log) as signals:
            interrupted = loop_body(task, learner, collect_actor, collector, cfg, dims, out, state, logbook, bar,
                                    signals, profiling, log)
    except KeyboardInterrupt:
        interrupted = True
        log(f"interrupted: the last checkpoint stands in {out.path}"
            + (f"; continue with --resume {out.path}" if out.has_checkpoint() else
               f"; nothing was saved before the first update, --resume {out.path} starts it again"))
    finally:
        collector.shutdown()
        logbook.close()
        if bar is not None:
            bar.close()
    return {"interrupted": interrupted}


def progress_bar(cfg: TrainConfig, state: dict):
    from tqdm import tqdm

    # Not on a terminal (a log file), a bar would write one carriage-return update after another.
    return tqdm(total=cfg.total_steps, initial=state["step"], unit="step", unit_scale=True, dynamic_ncols=True,
                disable=not sys.stderr.isatty())


def loop_body(task, learner, collect_actor, collector, cfg, dims, out, state, logbook, bar, signals, profiling,
              log) -> bool:
    """The updates themselves; returns whether a signal stopped them."""
    pending, pending_n, t_iter = [], 0, time.perf_counter()
    t_start = time.perf_counter() - state["wall_s"]
    rollout = Rollout()
    # Where an update's wall time goes: collection (simulation and the actor's sampling), GAE (the critic over
    # the batch), PPO minibatch updates, and the deterministic evaluations.
    timing = {"collect_s": 0.0, "gae_s": 0.0, "update_s": 0.0}
    batches = iter(collector) if state["step"] < cfg.total_steps else iter(())
    while state["step"] < cfg.total_steps:
        t_mark = time.perf_counter()
        signals.collecting = True
        try:
            data = next(batches)
        except KeyboardInterrupt:
            if not pending:
                raise
            data = None  # a signal during collection: update on the finished collections, save, stop
        except StopIteration:
            break
        finally:
            signals.collecting = False
        timing["collect_s"] += time.perf_counter() - t_mark
        if data is not None:
            t_gae = time.perf_counter()
            pending.append(gather(task, state["gae_critic"], data, cfg, rollout))
            pending_n += pending[-1].shape[0]
            timing["gae_s"] += time.perf_counter() - t_gae
        limit = next_boundary(cfg, state["step"]) - state["step"]
        if data is not None and pending_n < min(cfg.buffer_size, limit) and not signals.requested:
            continue  # ML-Agents' buffer: keep collecting with the same policy before updating
        t_update = time.perf_counter()
        samples = torch.cat(pending) if len(pending) > 1 else pending[0]
        samples = samples[:limit]  # the run (or a phase) ends at exactly the step asked for
        pending, pending_n = [], 0
        sched = schedules(cfg, schedule_fraction(cfg, state["step"]))
        stats = ppo_update(learner, samples, cfg, sched)
        sync_collect_actor(learner, collect_actor, state["gae_critic"])
        collector.update_policy_weights_()
        timing["update_s"] += time.perf_counter() - t_update
        n = samples.shape[0]
        state["step"] += n
        state["iteration"] += 1
        state["wall_s"] = time.perf_counter() - t_start
        row = advance(task, learner, cfg, stats, sched, state, n, t_iter, timing, rollout, profiling)
        rollout, timing = Rollout(), {k: 0.0 for k in timing}
        if state["iteration"] % cfg.eval_every == 0 or state["step"] >= cfg.total_steps or signals.requested:
            validate(task, collect_actor, cfg, dims, state, out, row)
        logbook.write(row, val_fields(task), state["step"])
        if bar is not None:
            bar.update(n)
            bar.set_postfix_str(bar_text(row, cfg, state))
        save_state(out, learner, task.env, cfg, dims, state, state.get("recipe_text"))
        t_iter = time.perf_counter()
        if signals.requested:
            log(f"interrupted: checkpoint saved at step {state['step']:,} in {out.checkpoint}")
            return True
    return False


def advance(task, learner, cfg, stats, sched, state, n, t_iter, timing, rollout, profiling) -> dict:
    """After an update: the curriculum and the reward phase of the new step, and the update's log row."""
    task.env.world.num_controlled = controlled_at(cfg, state["step"] / cfg.total_steps)
    task.switch_to(state["step"])
    row = update_row(learner, stats, sched, state, n, t_iter, timing, rollout, task)
    if profiling:  # the simulation's share of this update's collections
        prof = task.env.world.profile
        row["time/env_step_s"] = round(prof.get("step_s", 0.0), 4)
        row["time/observation_s"] = round(prof.get("observation_s", 0.0), 4)
        task.env.world.profile = {}
    return row


def bar_text(row: dict, cfg: TrainConfig, state: dict) -> str:
    eta = (cfg.total_steps - state["step"]) / max(state["step"] / max(state["wall_s"], 1e-9), 1e-9)
    return (f"reward {row['train/reward']:+.3f} occ {row['train/occlusions']:.3f} int {row['train/crossings']:.3f} "
            f"labels {row['train/controlled']} " + (f"val {row['val/objective']:.3f} " if "val/objective" in row
                                                   else "") + f"eta {eta / 60:.0f}m")
