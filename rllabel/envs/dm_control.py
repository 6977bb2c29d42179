"""The label-placement task as a dm_control environment (``dm_env.Environment``), for DeepMind-style RL stacks.

It follows the Control Suite's layout: a :class:`LabelPlacementPhysics` (a ``dm_control.mujoco.Physics`` over
the scene's compiled MuJoCo model and an ``MjData`` that mirrors the simulated state, so ``physics.named``
and ``physics.render`` work as in any suite domain), a :class:`LabelPlacementTask` (a ``suite.base.Task``),
and :func:`load`, which puts them in a ``control.Environment``. The dynamics, rewards and observations are
:class:`~rllabel.envs.world.LabelWorld`'s, the same world the TorchRL and PettingZoo environments wrap, so
returns are comparable with ``rllabel train`` and ``rllabel eval``.

One episode replays one recorded scene. Every label is an agent with fixed slots:

* action ``[max_labels, 2]`` in [-1, 1] (each label's velocity change, in units of ``move_unit``); the
  actions of empty slots are ignored;
* observation ``own`` ``[max_labels, F]``, ``neighbours`` ``[max_labels, K, D]``, ``neighbour_mask``
  ``[max_labels, K]`` and ``label_mask`` ``[max_labels]`` (the slot holds a present, controlled label);
* reward ``[max_labels]``: each label's reward for the decision (0 for empty slots); sum it for one number;
* one step is one decision (0.1 s = 5 physics steps); the episode ends when the recording does, a time
  limit rather than a terminal state, so the last step has discount 1.

    from rllabel.envs.dm_control import load
    env = load("nba", split="train")
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.zeros(env.action_spec().shape))
"""

from __future__ import annotations

import collections

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from rllabel.envs import config_for, split_indices
from rllabel.envs.observations import observed_neighbour_dim
from rllabel.envs.scene_bank import make_bank
from rllabel.envs.world import LabelWorld
from rllabel.errors import RLLabelError
from rllabel.scene.sim import STATE_SPEC


class LabelPlacementPhysics(dm_mujoco.Physics):
    """dm_control's Physics over one :class:`LabelWorld` scene.

    The world steps MuJoCo itself (one batched ``mujoco.rollout`` per decision, as in training); this class
    keeps a dm_control ``MjData`` equal to the world's state after every decision, so that suite tools
    (named indexing, rendering, ``physics.time()``) see the scene. ``step(n)`` must be one decision's
    physics steps: the label dynamics apply an action's impulse on a decision's first step only.
    """

    world: LabelWorld
    result = None
    """The last decision's :class:`~rllabel.envs.types.StepResult` (None right after a reset)."""

    @classmethod
    def from_world(cls, world: LabelWorld) -> "LabelPlacementPhysics":
        physics = cls.from_model(wrapper.MjModel(world.physics.model))
        physics.world = world
        physics._pending = np.zeros((world.num_slots, 2))  # the bank's slots: max_labels
        return physics

    def set_control(self, control) -> None:
        """Hold the labels' actions [num_slots, 2] for the next :meth:`step`."""
        self._pending = np.asarray(control, float)

    def step(self, nstep: int = 1) -> None:
        steps = self.world.config.physics_steps_per_decision
        if nstep != steps:
            raise RLLabelError(f"a label-placement step is one decision of {steps} physics steps, not {nstep}")
        self.result = self.world.step(self._pending[None])
        self.sync()

    def sync(self) -> None:
        """Copy the world's MuJoCo state (labels' joints, players' mocap bodies, time) into this MjData."""
        model, data, sim = self.model.ptr, self.data.ptr, self.world.physics
        mujoco.mj_setState(model, data, sim.state[0], STATE_SPEC)
        data.mocap_pos[:] = sim.mocap[0]
        data.time = float(self.world.k[0]) * self.world.config.layout.physics_dt
        mujoco.mj_forward(model, data)


class LabelPlacementTask(base.Task):
    """Replay a random scene of the pool (or the one given) per episode; rewards and observations per label."""

    def __init__(self, num_scenes: int, max_labels: int, random=None):
        super().__init__(random=random)
        self.num_scenes, self.max_labels = num_scenes, max_labels

    def initialize_episode(self, physics: LabelPlacementPhysics) -> None:
        physics.world.seed(int(self.random.randint(2**31)))  # camera draws and curriculum ranks follow the task's seed
        physics.world.reset(scene_ids=[int(self.random.randint(self.num_scenes))])
        physics.result = None
        physics.sync()
        super().initialize_episode(physics)

    def before_step(self, action, physics: LabelPlacementPhysics) -> None:
        action = np.asarray(action, float)
        if action.shape != (self.max_labels, 2):
            raise RLLabelError(f"the action must have shape ({self.max_labels}, 2), got {action.shape}")
        physics.set_control(action)

    def action_spec(self, physics) -> specs.BoundedArray:
        return specs.BoundedArray((self.max_labels, 2), np.float64, -1.0, 1.0, name="label_velocity_change")

    def observation_spec(self, physics: LabelPlacementPhysics) -> collections.OrderedDict:
        m, cfg = self.max_labels, physics.world.config.observation
        k, d = cfg.num_neighbours, observed_neighbour_dim(cfg)
        return collections.OrderedDict(
            own=specs.Array((m, physics.world.own_dim), np.float32, name="own"),
            neighbours=specs.Array((m, k, d), np.float32, name="neighbours"),
            neighbour_mask=specs.Array((m, k), bool, name="neighbour_mask"),
            label_mask=specs.Array((m,), bool, name="label_mask"),
        )

    def get_observation(self, physics: LabelPlacementPhysics) -> collections.OrderedDict:
        """The world's observation of its one scene (its slots already padded to ``max_labels``)."""
        obs = physics.world.obs
        parts = (obs.self_features[0], obs.neighbours[0], obs.neighbour_mask[0], obs.agent_mask[0])
        return collections.OrderedDict((name, np.array(value, spec.dtype)) for (name, spec), value
                                       in zip(self.observation_spec(physics).items(), parts))

    def get_reward(self, physics: LabelPlacementPhysics) -> np.ndarray:
        """Each label's reward for the last decision (the TorchRL environment's ``("agents", "reward")``)."""
        return np.array(physics.result.reward[0], np.float64)

    def get_termination(self, physics: LabelPlacementPhysics):
        """1.0 (truncation: the future is not worthless, the recording just ends) at the scene's end, else None."""
        return 1.0 if physics.result is not None and bool(physics.result.done[0]) else None


class LabelPlacementEnvironment(control.Environment):
    """``control.Environment`` whose reward is one number per label slot (dm_env's default is a scalar)."""

    def reward_spec(self) -> specs.Array:
        return specs.Array((self._task.max_labels,), np.float64, name="reward")


def load(dataset="nba", split: str = "train", scene: int | None = None, max_labels: int | None = None,
         config=None, random=None) -> LabelPlacementEnvironment:
    """The dm_control environment over ``split``'s scenes of ``dataset`` (a name, a path or a loaded Dataset),
    or over one ``scene`` index.

    ``max_labels`` fixes the slot count of the specs (default: the most labels the scenes need at once; a
    smaller value is refused); ``random`` seeds the scene and camera draws (an int or a ``RandomState``).
    """
    from rllabel.data import load_dataset

    ds = load_dataset(dataset) if isinstance(dataset, str) else dataset
    pool = split_indices(ds, split) if scene is None else [int(scene)]
    if not pool or not all(0 <= i < len(ds.scenes) for i in pool):
        raise RLLabelError(f"no such scenes in {ds.name}: {pool}")
    cfg = config or config_for(ds)
    lay = cfg.layout
    bank = make_bank([ds.scenes[i] for i in pool], lay.physics_dt, cfg.physics_steps_per_decision,
                     cfg.physics_steps_per_row, cfg.interpolate_objects, max_labels)
    world = LabelWorld(bank, ds.kind, cfg, num_envs=1, seed=0, nthread=1)
    task = LabelPlacementTask(len(pool), bank.num_slots, random=random)
    return LabelPlacementEnvironment(LabelPlacementPhysics.from_world(world), task,
                                     n_sub_steps=cfg.physics_steps_per_decision)
