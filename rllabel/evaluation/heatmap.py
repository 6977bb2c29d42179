"""The value heatmap of the paper's Figure 10: what the critic thinks of every action a label could take.

For a chosen label at a chosen decision of a scene, every action on a 30 x 30 grid of [-1, 1]^2 is tried
for one decision (the other labels take the policy's own deterministic actions), and the one-step
look-ahead value r + gamma * V(s') of that label is recorded. The scene is replayed in as many identical
environments as there are grid cells, so the whole grid costs one batched decision.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from rllabel.envs.rollout import rollout
from rllabel.errors import RLLabelError
from rllabel.envs.factory import make_world
from rllabel.models.policy import CriticNet, ModelConfig, load_checkpoint, load_policy


def value_heatmap(checkpoint: str, dataset, env_cfg, scene: int, label: int, step: int, grid: int = 30,
                  gamma: float = 0.995) -> dict:
    state = load_checkpoint(checkpoint)
    if "critic" not in state:
        raise RLLabelError(f"{checkpoint} holds no critic (only checkpoints written by rllabel train have one)")
    if state.get("critic_lookahead"):
        raise RLLabelError(f"{checkpoint} has rllabel's retired asymmetric critic (it read the recorded future); "
                           "its value heatmap cannot be computed")
    # The actor and the task settings it was trained with (residual force proposal, overlap feature), as the
    # evaluation harness loads them.
    policy = load_policy(checkpoint, env_cfg)
    env_cfg = replace(env_cfg, **policy.env_overrides)
    dims, cfg = tuple(state["dims"]), ModelConfig.from_dict(state["model"])
    critic = CriticNet(dims[0], dims[1], cfg)
    try:
        critic.load_state_dict({k.removeprefix("module."): v for k, v in state["critic"].items()})
    except RuntimeError as err:
        raise RLLabelError(f"{checkpoint}'s critic does not match its model: {str(err).splitlines()[0][:160]}") from None
    critic.eval()
    if not 0 <= scene < len(dataset.scenes):
        raise RLLabelError(f"scene {scene} does not exist ({len(dataset.scenes)} scenes)")
    n = grid * grid
    world = make_world([dataset.scenes[scene]] * n, dataset.kind, env_cfg)
    if not 0 <= label < world.num_slots:
        raise RLLabelError(f"label {label} does not exist (slots 0-{world.num_slots - 1})")
    if not 0 <= step < int(world.bank.num_decisions[0]):
        raise RLLabelError(f"step {step} is outside the scene's {int(world.bank.num_decisions[0])} decisions")
    rollout(world, policy, scene_ids=np.zeros(n, int), max_steps=step)  # the policy plays up to the chosen decision
    if not world.obs.agent_mask[0, label]:
        raise RLLabelError(f"label {label} is not present (or not controlled) at step {step} of scene {scene}")
    axis = np.linspace(-1, 1, grid)
    ax, ay = np.meshgrid(axis, axis, indexing="xy")
    actions = policy(world.obs, None)
    chosen = actions[0, label].tolist()
    actions[:, label] = np.stack([ax.ravel(), ay.ravel()], -1)
    result = world.step(actions)
    obs = world.obs
    with torch.no_grad():
        v = critic(torch.as_tensor(obs.self_features[:, label], dtype=torch.float32),
                   torch.as_tensor(obs.neighbours[:, label], dtype=torch.float32),
                   torch.as_tensor(obs.neighbour_mask[:, label]))[:, 0].numpy()
    q = result.reward[:, label] + gamma * v * (~result.done)
    return {"values": q.reshape(grid, grid), "axis": axis, "scene": scene, "label": label, "step": step,
            "policy_action": chosen}


def save_heatmap_png(hm: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.2, 3.9), dpi=120)
    im = ax.imshow(hm["values"], origin="lower", extent=[-1, 1, -1, 1], cmap="viridis")
    ax.set_xlabel("action x (velocity change / moveUnit)")
    ax.set_ylabel("action y")
    ax.set_title(f"scene {hm['scene']}, label {hm['label']}, decision {hm['step']}")
    fig.colorbar(im, ax=ax, label="r + gamma V(s')")
    v, axis = np.asarray(hm["values"]), np.asarray(hm["axis"])
    iy, ix = np.unravel_index(np.argmax(v), v.shape)
    ax.plot(axis[ix], axis[iy], marker="*", ms=14, mec="k", mfc="w", ls="", label="best action")
    if hm.get("policy_action") is not None:
        pa = np.asarray(hm["policy_action"], float).ravel()
        ax.plot(pa[0], pa[1], marker="o", ms=9, mec="w", mfc="r", ls="", label="the policy's action")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
