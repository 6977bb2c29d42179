"""A look-ahead teacher: one step of policy improvement over the tuned force baseline, using the recording.

Why: PPO's advantage estimates on these rewards say little about a single label's action (README, the RL
section), so the learned policies stay at the force baseline's level. The recorded trajectories are known
in training, so a much sharper signal is available there: branch the simulation, let one label try each of
a few corrections to the force baseline's action while everything else follows the baseline, play the
next ``horizon`` decisions from the recording, and keep, per label, the correction with the best team
return. This is the rollout algorithm of approximate dynamic programming (the base policy is the force
baseline); it sees the future, so it is a teacher for training (``distill``) and a yardstick of what the
label dynamics allow, never a method an AR system could run.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from rllabel.envs.config import DECISION_PERIOD
from rllabel.envs.rollout import FirstThenStill, rollout
from rllabel.envs.scene_bank import SceneBank
from rllabel.envs.world import LabelWorld
from rllabel.errors import RLLabelError
from rllabel.profiles import NBA, profile


def team_returns(world: LabelWorld, first_actions: np.ndarray, decisions: int) -> np.ndarray:
    """Summed reward [B] of every environment of ``world`` over ``decisions`` decisions: ``first_actions``
    [B, M, 2] now, zero corrections after (everyone on the force baseline), stopping at a scene's end."""
    ret = np.zeros(world.num_envs)

    def add(world, step) -> None:
        ret[:] += step.result.reward.sum(1) * step.live

    rollout(world, FirstThenStill(first_actions), [add], max_steps=decisions)
    return ret


def constant_velocity_bank(world: LabelWorld, horizon: int) -> SceneBank:
    """One scene per environment of ``world``: every present object keeps its current velocity for ``horizon``
    decisions (what a planner may assume without the recording's future)."""
    b = np.arange(world.num_envs)
    pos, vel, pres, occ = world._at(b, world.k)
    n = horizon * world.config.physics_steps_per_decision + 1
    t = np.arange(n)[None, :, None, None] * world.config.layout.physics_dt
    positions = pos[:, None] + vel[:, None] * t
    return SceneBank(positions, np.repeat(vel[:, None], n, 1), np.repeat(pres[:, None], n, 1),
                     np.repeat(occ[:, None], n, 1), np.full(world.num_envs, horizon), [])


def predict_constant_velocity(branch: LabelWorld, world: LabelWorld, src: np.ndarray, horizon: int) -> None:
    """Make ``branch`` (just copied from ``world``'s environments ``src``) move its objects at constant velocity."""
    branch.bank = constant_velocity_bank(world, horizon)
    branch.scene_of[:] = src
    branch.k[:] = 0
    branch.decision[:] = 0


def brake_actions(world: LabelWorld) -> np.ndarray:
    """[B, M, 2] the actions that cancel every label's velocity relative to its object (in the residual world: the
    correction of the force proposal that does)."""
    brake = -world.physics.velocities / world.config.move_unit
    return brake - world.force_action if world.force is not None else brake


@dataclass(frozen=True)
class TeacherConfig:
    horizon: int = 6
    """Decisions simulated ahead for each candidate (6 = 0.6 s)."""
    radii: tuple[float, ...] = (0.5,)
    """Magnitudes of the candidate corrections (fractions of a full action)."""
    directions: int = 8
    """Directions per magnitude."""
    brake: bool = True
    """Also try the action that stops the label relative to its object."""
    prediction: str = "recorded"
    """How the branches move the objects: 'recorded' (the recording's future: a privileged teacher) or
    'constant-velocity' (each object keeps its current velocity and presence: the teacher then uses only
    what an AR system knows, so its choices are a function of the actor's observation)."""
    path_penalty: float = 0.5
    """The branches' reward prices label motion relative to the object (per metre; see
    RewardConfig.offset_path_penalty), so the teacher does not buy fewer occlusions with much longer paths."""

    def candidates(self) -> np.ndarray:
        """[C, 2] corrections, zero first."""
        ang = np.arange(self.directions) * 2 * np.pi / self.directions
        ring = np.stack([np.cos(ang), np.sin(ang)], -1)
        return np.concatenate([np.zeros((1, 2))] + [r * ring for r in self.radii])


class LookaheadTeacher:
    """Plans corrections for every label of a residual :class:`LabelWorld` (all its environments at once)."""

    def __init__(self, world: LabelWorld, config: TeacherConfig = TeacherConfig()):
        if world.force is None:
            raise RLLabelError("the teacher corrects the force baseline: build the world with residual_force")
        self.world, self.config = world, config
        self.cand = config.candidates()
        b, m = world.num_envs, world.num_slots
        c = len(self.cand) + (1 if config.brake else 0)
        self.num_candidates = c
        # Branch layout per source env: copy 0 = nobody deviates; copy 1 + i * (c - 1) + j = label i tries j.
        self.per_env = 1 + m * (c - 1)
        branch_cfg = replace(world.config, reward=replace(world.config.reward, offset_path_penalty=config.path_penalty))
        self.branch = LabelWorld(world.bank, world.kind, branch_cfg, num_envs=b * self.per_env, seed=0,
                                 nthread=world.nthread)

    def plan(self) -> tuple[np.ndarray, np.ndarray]:
        """Corrections [B, M, 2] for the world's current decision, and the return gain of each [B, M]."""
        w, br, cfg = self.world, self.branch, self.config
        b, m, c = w.num_envs, w.num_slots, self.num_candidates
        src = np.repeat(np.arange(b), self.per_env)
        br.copy_from(w, src)
        if cfg.prediction == "constant-velocity":
            predict_constant_velocity(br, w, src, cfg.horizon)
        # Candidate corrections per label: the fixed set, plus "brake" (cancel the relative velocity).
        cand = np.broadcast_to(self.cand, (b, m, len(self.cand), 2))
        if cfg.brake:
            cand = np.concatenate([cand, brake_actions(w)[:, :, None]], 2)  # [B, M, C, 2]
        first = np.zeros((b, self.per_env, m, 2))
        for i in range(m):
            sl = slice(1 + i * (c - 1), 1 + (i + 1) * (c - 1))
            first[:, sl, i] = cand[:, i, 1:]
        ret = team_returns(br, first.reshape(b * self.per_env, m, 2), cfg.horizon).reshape(b, self.per_env)
        base = ret[:, :1]
        gains = (ret[:, 1:] - base).reshape(b, m, c - 1)
        best = gains.argmax(-1)
        best_gain = np.take_along_axis(gains, best[..., None], -1)[..., 0]
        choice = np.take_along_axis(cand[:, :, 1:], best[..., None, None], 2)[:, :, 0]
        take = (best_gain > 0) & w.obs.agent_mask
        self.last_gains, self.last_candidates = gains, cand[:, :, 1:]
        """Every candidate's gain [B, M, C-1] and the candidates [B, M, C-1, 2] of the last plan (for soft targets)."""
        return np.where(take[..., None], choice, 0.0), np.where(take, best_gain, 0.0)


class LookaheadPolicy:
    """The teacher as a placement method for the harness and the viewer (methods ``lookahead`` and
    ``lookahead-oracle``): it plans on the world it is bound to, so it needs that world (``bind``).

    ``lookahead`` (constant-velocity prediction) uses only the current state and could run in an AR
    system: for one NBA scene (10 labels) it takes a median 61 ms per 0.1 s decision on this project's
    2-core CPU, for STU's 26 label slots 500 ms (``eval/planner_latency.py``);
    ``lookahead-oracle`` reads the recording's future and is only a yardstick.
    """

    output = "action"
    control_period = DECISION_PERIOD
    square_half = None

    def __init__(self, dataset_name: str, config: TeacherConfig = TeacherConfig(), name: str = "lookahead"):
        self.config, self.name = config, name
        self.env_overrides = {"residual_force": profile(dataset_name, default=NBA).key}
        self.teacher: LookaheadTeacher | None = None

    def bind(self, world: LabelWorld) -> None:
        self.teacher = LookaheadTeacher(world, self.config)

    def reset(self, num_envs: int, num_slots: int) -> None:
        pass

    def __call__(self, obs, view) -> np.ndarray:
        if self.teacher is None:
            raise RuntimeError("LookaheadPolicy.bind(world) must be called before it acts")
        return self.teacher.plan()[0]


LOOKAHEAD_METHODS = {
    "lookahead": {},
    "lookahead-oracle": {"prediction": "recorded"},
    "lookahead-wide": {"horizon": 10, "radii": (0.33, 1.0)},
    "lookahead-wide-oracle": {"horizon": 10, "radii": (0.33, 1.0), "prediction": "recorded"},
    "lookahead-lean": {"path_penalty": 2.5},
}
"""The look-ahead planner by method name: its TeacherConfig fields beside the defaults (constant-velocity
prediction). 'wide' searches further and finer; '-oracle' reads the recording's future (a yardstick only);
'lean' prices label paths at 2.5 per metre instead of 0.5, which on the NBA validation scenes was the best
setting that beat the tuned force baseline on OCC, INT and DIST together (docs/experiments.md)."""


def lookahead_config(name: str) -> TeacherConfig:
    """The TeacherConfig of planner method ``name`` (a key of LOOKAHEAD_METHODS)."""
    return TeacherConfig(**{"prediction": "constant-velocity", **LOOKAHEAD_METHODS[name]})
