"""Distil the look-ahead teacher into the residual actor (DAgger), before or instead of PPO.

The teacher (``teacher.py``) knows the recorded future; the actor sees only what an AR system would. Each
pass plays the train scenes, at every decision asks the teacher for its corrections at the state actually
visited, and adds (observation, correction) pairs to a growing data set; the actor is then regressed on all
of it. Pass 0 executes the teacher's own actions; later passes execute the actor's (DAgger: the actor learns
to recover from the states its own mistakes lead to). The critic is regressed on the discounted returns of
the executed actions, so PPO can start from it.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from rllabel.envs import split_indices
from rllabel.envs.config import DECISION_PERIOD
from rllabel.envs.factory import make_world
from rllabel.envs.rollout import DecisionLog, TeacherStudent, discounted_returns, rollout
from rllabel.errors import RLLabelError
from rllabel.experiments.lookahead import LookaheadTeacher, TeacherConfig
from rllabel.models.policy import LearnedPolicy, policy_state
from rllabel.training.config import TrainConfig
from rllabel.training.imitation import fit_actor_critic
from rllabel.training.ppo import BEST_FILE, atomic_save, policy_env, validation_score


def collect_teacher_pass(dataset, env_cfg, teacher_cfg: TeacherConfig, actor=None, gamma: float = 0.995,
                         seed: int = 0) -> dict:
    """One pass over the train scenes: observations, the teacher's corrections, and returns.

    ``actor`` None executes the teacher's corrections; otherwise the actor's (deterministic) ones.
    """
    ids = split_indices(dataset, "train")
    world = make_world([dataset.scenes[i] for i in ids], dataset.kind, env_cfg, seed=seed)
    world.reset(scene_ids=np.arange(world.num_envs))
    method = TeacherStudent(_Planner(LookaheadTeacher(world, teacher_cfg)),
                            LearnedPolicy(actor) if actor is not None else None)
    log = DecisionLog(method.teacher, extra=("target", "gain", "gains", "candidates"))
    rollout(world, method, [log])  # continues from the reset above: the teacher was built on that state
    sel = log.stacked("agent_mask")
    ret = discounted_returns(log.stacked("reward"), sel, gamma)
    scene = np.broadcast_to(np.asarray(ids)[:, None, None], sel.shape)[sel]  # which train scene each sample is from
    out = {k: torch.from_numpy(log.stacked(k)[sel]) for k in ("own", "neighbours", "neighbour_mask", "target", "gain")}
    out.update({"return": torch.from_numpy(ret[sel]), "candidate_gains": torch.from_numpy(log.stacked("gains")[sel]),
                "candidates": torch.from_numpy(log.stacked("candidates")[sel]),
                "scene": torch.from_numpy(scene.astype(np.int64))})
    return out


class _Planner:
    """The look-ahead teacher as a method: its corrections as actions, its gains kept for the log."""

    output, square_half = "action", None
    control_period = DECISION_PERIOD

    def __init__(self, teacher: LookaheadTeacher):
        self.teacher = teacher
        self.target = self.gain = self.gains = self.candidates = None

    def reset(self, num_envs: int, num_slots: int) -> None:
        pass

    def __call__(self, obs, view):
        self.target, self.gain = self.teacher.plan()
        self.gains, self.candidates = self.teacher.last_gains, self.teacher.last_candidates
        return self.target


def fit(actor, critic, data: dict, updates: int, batch: int = 1024, lr: float = 1e-3, seed: int = 0) -> dict:
    """Regress the actor's deterministic action on the teacher's corrections, the critic on the returns."""
    stats = fit_actor_critic(actor, critic, data, data["target"], updates, batch, lr, seed)
    return {"bc_mse": stats.get("bc_mse", 0.0), "value_mse": stats.get("value_mse", 0.0), "samples": data["own"].shape[0]}


def distill(dataset, actor, critic, env_cfg, teacher_cfg: TeacherConfig, passes: int, updates: int,
            gamma: float = 0.995, seed: int = 0, log=print, after_pass=None, start_pass: int = 0,
            data: dict | None = None) -> list[dict]:
    """``passes`` DAgger passes (pass 0 with the teacher driving); returns one record per pass.

    ``after_pass(i, record, data)`` is called after each pass's fit (validation and checkpoints live
    there); ``start_pass`` and ``data`` continue an interrupted distillation.
    """
    history = []
    for p in range(start_pass, passes):
        t0 = time.perf_counter()
        new = collect_teacher_pass(dataset, env_cfg, teacher_cfg, actor if p else None, gamma, seed + p)
        t_collect = time.perf_counter() - t0
        data = new if data is None else {k: torch.cat([data[k], new[k]]) for k in data}
        actor.train()
        stats = fit(actor, critic, data, updates, seed=seed + p)
        actor.eval()
        moved = float((new["target"].abs().sum(-1) > 0).float().mean())
        rec = {"pass": p, "collect_s": t_collect, "fit_s": time.perf_counter() - t0 - t_collect,
               "teacher_moves": moved, "teacher_gain": float(new["gain"].mean()), **stats}
        log(f"distil pass {p + 1}/{passes}: {stats['samples']:,} samples, teacher corrects {moved:.0%} of "
            f"decisions, action MSE {stats['bc_mse']:.4f}, value MSE {stats['value_mse']:.3f} "
            f"({t_collect:.0f} s collect, {rec['fit_s']:.0f} s fit)")
        if after_pass is not None:
            rec = after_pass(p, rec, data) or rec
        history.append(rec)
    return history


def run_distillation(dataset, actor, critic, env_cfg, cfg: TrainConfig, dims, out: Path, state: dict, log) -> list:
    """The teacher's DAgger passes (``distill.py``), each followed by a validation that may write ``best.pt``.

    Each finished pass is saved (``distill.pt``: weights, the aggregated data set, the history), so a run
    killed during distillation resumes at its next pass; a run already past distillation skips it.
    """
    path = out / "distill.pt"
    start = {"pass": 0, "data": None, "history": []}
    if path.is_file():
        saved = torch.load(path, map_location="cpu", weights_only=True)
        if saved.get("dims") != list(dims) or saved.get("model") != asdict(cfg.model):
            raise RLLabelError(f"{path} was written for a different model; start a new --out")
        start = {"pass": int(saved["pass"]), "data": saved["data"], "history": json.loads(saved["history"])}
        if start["pass"] >= cfg.experiment.teacher_passes:  # distillation finished; the weights are the run's own
            return start["history"]
        log(f"resuming distillation after pass {start['pass']} of {cfg.experiment.teacher_passes}")
        actor.load_state_dict(saved["actor"])
        critic.load_state_dict(saved["critic"])
        state["best"] = min([state["best"]] + [h["val/objective"] for h in start["history"] if "val/objective" in h])
    val_ids = split_indices(dataset, "val")
    t0 = time.perf_counter()

    history = list(start["history"])  # every finished pass, the saved ones first

    def after_pass(p, rec, data):
        val = validation_score(dataset, actor, env_cfg, val_ids)
        log(f"  validation after pass {p + 1}: objective {val['objective']:.4f} (OCC {val['OCC']:.4f}, "
            f"INT {val['INT']:.4f}, DIST {val['DIST_m']:+.2f} m)")
        if val["objective"] < state["best"]:
            state["best"] = val["objective"]
            atomic_save(policy_state(actor, dims, cfg.model, dataset.name, {
                "critic": critic.state_dict(), **policy_env(env_cfg, dataset),
                "train": {"step": 0, "distill_pass": p + 1, "seed": cfg.seed,
                          "wall_s": state["wall_s"] + time.perf_counter() - t0, "val": val}}), out / BEST_FILE)
        rec = {**rec, **{f"val/{k}": v for k, v in val.items()}}
        history.append(rec)
        atomic_save({"dims": list(dims), "model": asdict(cfg.model), "pass": p + 1, "actor": actor.state_dict(),
                     "critic": critic.state_dict(), "data": data, "history": json.dumps(history)}, path)
        return rec

    exp = cfg.experiment
    teacher = TeacherConfig(horizon=exp.teacher_horizon, prediction=exp.teacher_prediction)
    distill(dataset, actor, critic, env_cfg, teacher, exp.teacher_passes, exp.teacher_updates, gamma=cfg.gamma,
            seed=cfg.seed, log=log, after_pass=after_pass, start_pass=start["pass"], data=start["data"])
    state["wall_s"] += time.perf_counter() - t0
    with open(out / "distill.json", "w") as f:
        json.dump(history, f, indent=1)
    return history
