"""The one loop that plays a placement method on a :class:`LabelWorld` batch.

Evaluation recordings, the in-training validation, the force tuner, warm starts, teacher data collection,
the heatmap and the benchmarks all drive a world the same way: reset it on chosen scenes, ask the method for
its actions (or, for methods that place labels directly, its target offsets), step, and let someone look at
what happened. :func:`rollout` is that loop, written once; what each caller keeps is an *observer*, a callable
``observer(world, step)`` run after every step with the :class:`Step` that was just taken.

A method is any object with ``output`` ("action": velocity changes once per decision, from the labels'
observations; "offset": target offsets every physics step, from the scene view), ``reset(num_envs,
num_slots)`` and ``__call__(obs, view)``; those that simulate ahead also have ``bind(world)``. Offset methods
also carry ``square_half`` (the square their targets are clamped to).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rllabel.envs.types import Observation, SceneView, StepResult


@dataclass
class Step:
    """One step of a rollout, as an observer sees it (the world has already advanced past it)."""

    index: int
    """Steps taken before this one in this rollout (decisions, or physics steps for offset methods)."""
    obs: Observation | None
    """What the labels observed when the method acted (None for offset methods, which read the view)."""
    view: SceneView | None
    """The scene view the method acted on."""
    actions: np.ndarray | None
    """[B, M, 2] the method's actions in [-1, 1] (None for offset methods)."""
    result: StepResult | None
    """Rewards and counts of the decision (None for offset methods: no reward is given)."""
    done: np.ndarray
    """[B] the environment's scene has ended with this step."""
    live: np.ndarray
    """[B] the environment's scene had not ended before this step (the others keep stepping; their steps do
    not count)."""
    physics_steps: int
    """Physics steps this step advanced."""


def rollout(world, method, observers=(), scene_ids=None, max_steps: int | None = None) -> int:
    """Play ``method`` on every environment of ``world`` until every scene has ended (or ``max_steps``).

    ``scene_ids`` [B] resets the world first (environment i plays scene ``scene_ids[i]``); None continues from
    the world's current state. Returns the number of steps taken.
    """
    b = world.num_envs
    if hasattr(method, "bind"):  # planners that simulate ahead, and adapters that read the world itself
        method.bind(world)
    if scene_ids is not None:
        world.reset(scene_ids=np.asarray(scene_ids))
    method.reset(b, world.num_slots)
    done = np.zeros(b, bool)
    ended = np.zeros(b, bool)
    n = 0
    while not done.all() and (max_steps is None or n < max_steps):
        if method.output == "offset":
            view = world.view(world_frame=True)
            done = world.step_offsets(method(None, view), method.square_half)
            step = Step(n, None, view, None, None, done, ~ended, 1)
        else:
            obs, view = world.obs, world.view()
            actions = method(obs, view)
            result = world.step(actions)
            done = result.done
            step = Step(n, obs, view, actions, result, done, ~ended, world.config.physics_steps_per_decision)
        for observe in observers:
            observe(world, step)
        ended = ended | done
        n += 1
    return n


class DecisionLog:
    """An observer that keeps, per decision, the labels' observations, the actions taken and the rewards.

    What warm starts and teacher distillation regress on. ``extra`` names attributes of the method to keep
    as well (a teacher's targets, say), read after each decision. Arrays stack to [B, T, ...].
    """

    def __init__(self, method=None, extra: tuple[str, ...] = ()):
        self.method = method
        self.extra = extra
        self.cols: dict[str, list] = {k: [] for k in ("own", "neighbours", "neighbour_mask", "agent_mask",
                                                      "controlled", "action", "reward", *extra)}

    def __call__(self, world, step: Step) -> None:
        obs = step.obs
        if obs is None:
            raise TypeError("DecisionLog needs a method that acts on observations")
        c = self.cols
        c["own"].append(obs.self_features.astype(np.float32))
        c["neighbours"].append(obs.neighbours.astype(np.float32))
        c["neighbour_mask"].append(obs.neighbour_mask.copy())
        c["agent_mask"].append(obs.agent_mask.copy())
        c["controlled"].append(obs.agent_mask & step.view.controlled)
        c["action"].append(np.asarray(step.actions, np.float32))
        c["reward"].append(step.result.reward.astype(np.float32))
        for name in self.extra:
            c[name].append(np.asarray(getattr(self.method, name), np.float32))

    def stacked(self, name: str) -> np.ndarray:
        return np.stack(self.cols[name], 1)


def discounted_returns(rew: np.ndarray, valid: np.ndarray, gamma: float) -> np.ndarray:
    """Per-agent discounted returns [B, T, M] of rewards [B, T, M]; an invalid step cuts the sum."""
    ret = np.zeros_like(rew)
    running = np.zeros(rew[:, 0].shape, rew.dtype)
    for t in range(rew.shape[1] - 1, -1, -1):
        running = rew[:, t] + gamma * running * valid[:, t]
        ret[:, t] = running
    return ret


class TeacherStudent:
    """A method that asks a teacher for its action at every decision and executes the student's (DAgger).

    With no student it executes the teacher's own action. The teacher's action is kept as ``target`` for a
    :class:`DecisionLog` (``extra=("target",)``): the regression target at the state actually visited.
    """

    output = "action"

    def __init__(self, teacher, student=None):
        self.teacher, self.student = teacher, student
        self.control_period = teacher.control_period
        self.square_half = None
        self.target = None

    def bind(self, world) -> None:
        for m in (self.teacher, self.student):
            if m is not None and hasattr(m, "bind"):
                m.bind(world)

    def reset(self, num_envs: int, num_slots: int) -> None:
        for m in (self.teacher, self.student):
            if m is not None:
                m.reset(num_envs, num_slots)

    def __call__(self, obs, view):
        self.target = self.teacher(obs, view)
        return self.target if self.student is None else self.student(obs, view)


class FirstThenStill:
    """Given actions for the first decision, then zero actions (no velocity change; in the residual variant:
    the force baseline's proposal): the branch a counterfactual or a planner scores one candidate with.
    ``then(obs)``, when given, acts after the first decision instead (e.g. a learned policy's actor)."""

    output, square_half = "action", None

    def __init__(self, first_actions: np.ndarray, then=None):
        self.first = np.asarray(first_actions)
        self.then = then
        self.calls = 0

    def reset(self, num_envs: int, num_slots: int) -> None:
        self.calls = 0

    def __call__(self, obs, view):
        self.calls += 1
        if self.calls == 1:
            return self.first
        return np.zeros_like(self.first) if self.then is None else self.then(obs)
