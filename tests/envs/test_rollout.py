"""The one rollout loop: what observers see, scenes of different lengths, offset methods, and that no other
module loops over a world's decisions by hand."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np

from rllabel.baselines.force_published import ForcePublished
from rllabel.baselines.no_management import NoManagement
from rllabel.envs.config import env_config
from rllabel.envs.rollout import DecisionLog, FirstThenStill, TeacherStudent, rollout
from rllabel.envs.factory import make_world
from tests.conftest import line_scene

CFG = env_config("nba")
ROOT = Path(__file__).resolve().parents[2]


class Constant:
    output, square_half, control_period = "action", None, 5

    def __init__(self, value: float):
        self.value, self.resets = value, 0

    def reset(self, num_envs, num_slots):
        self.resets += 1

    def __call__(self, obs, view):
        return np.full(obs.agent_mask.shape + (2,), self.value)


def test_observers_see_every_decision_and_which_scenes_still_count():
    short, long = line_scene(3, frames=26), line_scene(3, frames=51)  # 1 s and 2 s: 10 and 20 decisions
    world = make_world([short, long], "court", CFG)
    steps = []
    n = rollout(world, NoManagement(), [lambda w, s: steps.append(s)], scene_ids=[0, 1])
    assert n == len(steps) == int(world.bank.num_decisions.max())
    assert [s.index for s in steps] == list(range(n))
    live = np.stack([s.live for s in steps])
    # The short scene counts for its own decisions only; the long one for all of them.
    assert live[:, 1].all() and live[:, 0].sum() == int(world.bank.num_decisions[0])
    assert steps[-1].done.all() and all(s.physics_steps == CFG.physics_steps_per_decision for s in steps)
    assert all(s.result is not None and s.actions.shape == (2, world.num_slots, 2) for s in steps)


def test_max_steps_stops_early_and_continuing_keeps_the_state():
    world = make_world([line_scene(3, frames=51)], "court", CFG)
    method = Constant(0.3)
    assert rollout(world, method, scene_ids=[0], max_steps=4) == 4
    offsets = world.physics.offsets.copy()
    assert np.abs(offsets).max() > 0  # the labels moved
    assert rollout(world, method, max_steps=2) == 2  # no reset: carries on from where it stopped
    assert int(world.decision[0]) == 6 and method.resets == 2


def test_offset_methods_step_every_physics_frame():
    world = make_world([line_scene(3, frames=26)], "court", CFG)
    steps = []
    rollout(world, ForcePublished(CFG.layout), [lambda w, s: steps.append(s)], scene_ids=[0])
    assert len(steps) == int(world.bank.num_decisions[0]) * CFG.physics_steps_per_decision
    assert all(s.obs is None and s.result is None and s.physics_steps == 1 for s in steps)


def test_decision_log_keeps_the_teachers_targets_while_the_student_acts():
    world = make_world([line_scene(3, frames=26)], "court", CFG)
    method = TeacherStudent(Constant(0.5), Constant(-0.2))
    log = DecisionLog(method, extra=("target",))
    rollout(world, method, [log], scene_ids=[0])
    assert np.allclose(log.stacked("target"), 0.5) and np.allclose(log.stacked("action"), -0.2)
    assert log.stacked("own").shape[:3] == (1, int(world.bank.num_decisions[0]), world.num_slots)


def test_first_then_still_moves_once():
    world = make_world([line_scene(3, frames=26)], "court", CFG)
    method = FirstThenStill(np.full((1, world.num_slots, 2), 1.0))
    acts = []
    rollout(world, method, [lambda w, s: acts.append(s.actions)], scene_ids=[0], max_steps=3)
    assert np.all(acts[0] == 1.0) and not np.any(acts[1]) and not np.any(acts[2])


def _loops_stepping_a_world(path: Path) -> list[int]:
    """Line numbers of for/while loops whose body calls ``<world>.step(...)`` or ``.step_offsets(...)``."""
    tree = ast.parse(path.read_text())
    found = []
    for loop in (n for n in ast.walk(tree) if isinstance(n, (ast.For, ast.While))):
        for call in (n for n in ast.walk(loop) if isinstance(n, ast.Call)):
            f = call.func
            if isinstance(f, ast.Attribute) and f.attr in ("step", "step_offsets"):
                receiver = ast.unparse(f.value)
                if "world" in receiver or receiver in ("self", "br", "branch"):
                    found.append(loop.lineno)
    return sorted(set(found))


def test_no_module_loops_over_a_worlds_decisions_outside_the_rollout():
    allowed = {ROOT / "rllabel/envs/rollout.py"}
    offenders = {}
    for folder in ("rllabel", "train", "eval"):
        for path in (ROOT / folder).rglob("*.py"):
            if path not in allowed and (lines := _loops_stepping_a_world(path)):
                offenders[str(path.relative_to(ROOT))] = lines
    assert not offenders, f"loops over a world's decisions outside rllabel.envs.rollout: {offenders}"
