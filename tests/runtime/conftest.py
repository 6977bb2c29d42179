"""Fixtures of the runtime tests: a tiny checkpoint made here, its ONNX export, and one recorded NBA rollout.

Nothing depends on ``policies/`` or ``runs/``. The tiny actor (embed 16, hidden 32) has its output layer
scaled up so its actions are O(1): labels then move fast, reach the speed cap and the square's edges, and
the comparison with the environment exercises every part of the dynamics.
"""

from __future__ import annotations

import pytest

from runtime_helpers import save_checkpoint, tiny_actor


@pytest.fixture(scope="session")
def tiny_ckpt(tmp_path_factory):
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny.pt", tiny_actor())


@pytest.fixture(scope="session")
def tiny_onnx(tiny_ckpt, tmp_path_factory):
    from rllabel.export import export_onnx

    out = tmp_path_factory.mktemp("onnx") / "tiny.onnx"
    export_onnx(tiny_ckpt, out)
    return out


@pytest.fixture(scope="session")
def nba_rollout(tiny_ckpt):
    """The MuJoCo environment's recording of the tiny policy on the NBA test scene 0 (the whole 15 s)."""
    from rllabel.data import load_dataset
    from rllabel.envs import config_for
    from rllabel.envs.factory import make_world
    from rllabel.evaluation.rollout import record
    from rllabel.models.policy import load_policy

    ds = load_dataset("nba")  # falls back to the synthetic court (with a notice) where the data is missing
    world = make_world([ds.scenes[0]], ds.kind, config_for(ds))
    rec = record(world, load_policy(tiny_ckpt))
    return world, rec
