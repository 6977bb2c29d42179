"""The shipped policies load safely and place labels well on the real NBA test scenes.

On the six NBA test scenes the shipped policy beats the tuned force baseline on OCC and INT and stays within
10 % of its extra distance (README, RL section: +4.29 m against +4.09 m; it does not beat it on DIST), and
it has far fewer occlusions than no management and far fewer leader crossings and less extra distance than
the published Force baseline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from rllabel.baselines.force import TUNED, ForceBaseline
from rllabel.baselines.force_published import ForcePublished
from rllabel.baselines.no_management import NoManagement
from rllabel.data import load_dataset
from rllabel.envs import config_for, split_indices
from rllabel.evaluation.quick import run_quick
from rllabel.evaluation.rollout import make_world
from rllabel.models.policy import load_policy
from tests.conftest import require_real_data

POLICIES = Path(__file__).resolve().parents[2] / "policies"


@pytest.mark.parametrize("name", ["nba", "stu"])
def test_shipped_policy_loads_with_weights_only(name):
    path = POLICIES / f"{name}.pt"
    if not path.is_file():
        pytest.skip(f"{path} not shipped yet")
    state = torch.load(path, map_location="cpu", weights_only=True)
    assert state["format"] == "rllabel-policy-1" and state["dataset"] == name
    assert path.stat().st_size < 5 * 2**20


def test_shipped_nba_policy_on_the_test_scenes():
    require_real_data("nba")
    ds = load_dataset("nba")
    cfg = config_for(ds)
    ids = split_indices(ds, "test")
    scenes = [ds.scenes[i] for i in ids]
    policy = load_policy(POLICIES / "nba.pt", cfg)
    rl_cfg = config_for(ds, **policy.env_overrides)

    def pooled(world, pol):
        m = run_quick(world, pol, np.arange(len(scenes)))
        f = m["label_frames"]
        return (m["OCC"] * f).sum() / f.sum(), (m["INT"] * f).sum() / f.sum(), m["extra_m"].sum() / m["labels"].sum()

    rl = pooled(make_world(scenes, ds.kind, rl_cfg), policy)
    no = pooled(make_world(scenes, ds.kind, cfg), NoManagement())
    fp = pooled(make_world(scenes, ds.kind, cfg), ForcePublished(cfg.layout))
    force = pooled(make_world(scenes, ds.kind, cfg), ForceBaseline(cfg, TUNED["nba"]))
    assert rl[0] < 0.5 * no[0]
    assert rl[1] < 0.5 * fp[1] and rl[2] < 0.5 * fp[2]
    assert rl[0] < force[0] and rl[1] < force[1], f"rl OCC/INT {rl[:2]} vs force {force[:2]}"
    assert rl[2] < 1.1 * force[2], f"rl DIST {rl[2]:.2f} m vs force {force[2]:.2f} m"
