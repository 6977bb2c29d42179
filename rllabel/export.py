"""Export a trained policy to one self-contained ONNX file for the torch-free runtime.

``rllabel export --checkpoint CKPT --out policy.onnx`` writes the *deterministic* actor (the action the
evaluation uses: ``clip(loc, -3, 3) / 3`` for the default head, ``tanh(loc)`` for the tanh-normal one) as an ONNX graph with

* inputs ``own`` [N, frame_stack * 18] float32, ``neighbours`` [N, K, 13] float32 and ``neighbour_mask``
  [N, K] bool (N labels and K neighbour slots are both dynamic axes);
* output ``action`` [N, 2] float32 in [-1, 1];
* metadata (``custom_metadata_map`` in onnxruntime) holding everything the runtime needs to rebuild the
  environment's observation and label dynamics: the layout, the observation settings, ``move_unit`` and
  the no-move threshold, so ``rllabel.runtime.LabelPlacer`` needs nothing but this file.

Why the graph is written from an explicit re-implementation of the encoder rather than by tracing
``ActorNet``: in evaluation mode ``nn.MultiheadAttention`` takes PyTorch's fused fast path
(``aten::_native_multi_head_attention``), which the ONNX exporters cannot translate, and its slow path
bakes the batch size into reshapes, which breaks the dynamic N axis. :class:`DeterministicActor` does the
same arithmetic with plain matrix products on the *same* parameters (the attention through the encoder's own
``masked_self_attention``), and the export is only accepted after
a parity check against the real TorchRL actor (deterministic exploration) on random inputs of several N
and K: the largest absolute difference must be at most :data:`PARITY_TOL`. The graph is traced by the
TorchScript-based exporter (``dynamo=False``, opset 17): it handles this plain graph in about a second and
needs no ``onnxscript``; opset 17 has ``LayerNormalization`` as one node.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from torch import nn

from rllabel.errors import RLLabelError
from rllabel.models.encoder import embed_neighbours, masked_self_attention, standardise
from rllabel.runtime.policy import INPUT_NAMES, ONNX_FORMAT, OUTPUT_NAME  # one definition for both sides

PARITY_TOL = 1e-5
"""Largest accepted |ONNX - torch| over the parity inputs (the deployment requirement)."""
OPSET = 17
PARITY_SIZES = ((1, 15), (2, 15), (7, 15), (20, 15), (3, 4), (50, 30), (64, 1))
"""(N labels, K neighbour slots) tried by the parity check: N = 1 and K != 15 exercise the dynamic axes."""


class DeterministicActor(nn.Module):
    """The deterministic action of an :class:`~rllabel.models.policy.ActorNet` (``clip(loc, -3, 3) / 3`` or
    ``tanh(loc)``, as its head defines), in ONNX-exportable operations.

    Holds references to the actor's own submodules (no copies), so the exported weights are the trained
    ones. Inputs are [N, F], [N, K, 13] and [N, K] (bool); the leading axis is flattened labels.
    """

    def __init__(self, net):
        super().__init__()
        enc = net.encoder
        self.self_embed, self.neighbour_embed, self.head = enc.self_embed, enc.neighbour_embed, enc.head
        self.norm, self.loc = enc.norm, net.loc
        self.action_clip = float(net.action_clip)
        att = enc.attention
        if not att.batch_first or att.in_proj_weight is None or att.bias_k is not None or att.add_zero_attn:
            raise RLLabelError("this actor's attention layer has an unsupported configuration for export")
        self.attention = att
        self.embed = att.embed_dim
        self.input_norm = bool(getattr(enc, "input_norm", False))
        if self.input_norm:  # the encoder's fixed input standardisation (the same tensors)
            for name in ("own_shift", "own_scale", "neighbour_shift", "neighbour_scale"):
                self.register_buffer(name, getattr(enc, name))

    def forward(self, own: torch.Tensor, neighbours: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        if self.input_norm:
            own = standardise(own, self.own_shift, self.own_scale)
            neighbours = standardise(neighbours, self.neighbour_shift, self.neighbour_scale)
        e_self = self.self_embed(own)  # [N, E]
        e_nb = embed_neighbours(self.neighbour_embed, neighbours, e_self)
        tokens = torch.cat([e_self[:, None, :], e_nb], 1)  # [N, 1 + K, E]
        valid = torch.cat([torch.ones_like(mask[:, :1]), mask], 1)  # [N, 1 + K]: the self token is never masked
        tokens = self.norm(tokens + masked_self_attention(tokens, valid, self.attention))
        w = valid.unsqueeze(-1).to(tokens.dtype)
        pooled = (tokens * w).sum(1) / w.sum(1)
        loc = self.loc(self.head(torch.cat([e_self, pooled], -1)))
        if self.action_clip != 1.0:
            return torch.clamp(loc, -self.action_clip, self.action_clip) / self.action_clip
        return torch.tanh(loc)


@torch.no_grad()
def torch_actions(actor, own, neighbours, mask) -> np.ndarray:
    """The real TorchRL actor's deterministic action [N, 2] (the reference of the parity check)."""
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from rllabel.models.policy import ACTION

    n = own.shape[0]
    td = TensorDict({"agents": TensorDict({"observation": TensorDict({
        "own": torch.as_tensor(own, dtype=torch.float32),
        "neighbours": torch.as_tensor(neighbours, dtype=torch.float32),
        "neighbour_mask": torch.as_tensor(mask, dtype=torch.bool),
    }, batch_size=[n])}, batch_size=[n])}, batch_size=[])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        actor.eval()(td)
    from rllabel.models.policy import actor_net, env_actions

    return env_actions(td.get(ACTION).numpy(), actor_net(actor).action_clip)


def random_inputs(rng: np.random.Generator, n: int, k: int, own_dim: int, neigh_dim: int):
    """Observation-like random inputs: O(1) features, about a third of the neighbour slots padded.

    Padded slots get garbage features (they must not matter) and one label has no neighbours at all.
    """
    own = rng.normal(0, 1, (n, own_dim)).astype(np.float32)
    neigh = rng.normal(0, 1, (n, k, neigh_dim)).astype(np.float32)
    mask = rng.random((n, k)) > 0.33
    mask[0] = False
    return own, neigh, mask


def export_metadata(dims, model_cfg, dataset: str, env_cfg, checkpoint: str) -> dict:
    """String metadata stored in the ONNX file (what the runtime reads back)."""
    runtime = {
        "layout": asdict(env_cfg.layout),
        "observation": asdict(env_cfg.observation),
        "move_unit": env_cfg.move_unit,
        "no_move_threshold": env_cfg.no_move_threshold,
        "physics_steps_per_decision": env_cfg.physics_steps_per_decision,
    }
    return {
        "rllabel_format": ONNX_FORMAT,
        "rllabel_config": json.dumps(runtime),
        "dims": json.dumps(list(dims)),
        "model": json.dumps(asdict(model_cfg)),
        "dataset": dataset,
        "checkpoint": os.path.basename(str(checkpoint)),
    }


def env_config_for_checkpoint(state: dict, dataset: str | None = None):
    """The environment configuration a checkpoint was trained in.

    Checkpoints written by ``rllabel train`` since the configuration travels with them hold it in full
    (``env``). Older ones record the training data set's name only: its profile's defaults are used
    (campus-like data trained with the STU settings, everything else with the NBA settings).
    ``dataset`` ('nba' or 'stu') overrides the profile of an old checkpoint and must agree with a new one's.
    """
    from rllabel.envs.config import LabelEnvConfig, env_config
    from rllabel.profiles import NBA, profile

    if dataset is not None and dataset not in ("nba", "stu"):
        raise RLLabelError(f"--dataset must be nba or stu for export, got {dataset!r}")
    recorded = state.get("profile")
    if dataset is not None and recorded and recorded != dataset:
        raise RLLabelError(f"the checkpoint was trained under the {recorded} settings, not {dataset}")
    if isinstance(state.get("env"), dict):
        return LabelEnvConfig.from_dict(state["env"])
    return env_config(dataset or profile(str(state.get("dataset", "nba")), default=NBA).key)


def parity_check(actor, onnx_path, dims, sizes=PARITY_SIZES, seed: int = 0) -> float:
    """Largest |onnxruntime - torch actor| over random inputs of every (N, K) in ``sizes``."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(seed)
    worst = 0.0
    for n, k in sizes:
        own, neigh, mask = random_inputs(rng, n, k, dims[0], dims[1])
        ref = torch_actions(actor, own, neigh, mask)
        out = sess.run([OUTPUT_NAME], dict(zip(INPUT_NAMES, (own, neigh, mask))))[0]
        if out.shape != ref.shape or not np.isfinite(out).all():
            return float("inf")
        worst = max(worst, float(np.abs(out.astype(np.float64) - ref).max()))
    return worst


def export_onnx(checkpoint, out, dataset: str | None = None, tol: float = PARITY_TOL, log=None) -> dict:
    """Export ``checkpoint`` to ``out`` (ONNX) and check it against the torch actor.

    The file is written next to ``out`` under a temporary name and moved into place only if the parity
    check passes, so a failed export never leaves a file that looks deployable. Returns a summary dict
    (``path``, ``max_abs_diff``, ``dims``, ``dataset``, ``bytes``); raises :class:`RLLabelError` when the
    check fails (the CLI turns that into exit status 2).
    """
    import onnx

    from rllabel.models.policy import actor_from_state, load_checkpoint
    from rllabel.envs.observations import SELF_DIM, observed_neighbour_dim

    state = load_checkpoint(checkpoint)
    if state.get("residual_force"):
        raise RLLabelError(f"{checkpoint} is a residual policy (it corrects the force baseline, which the ONNX "
                           "runtime does not compute); export supports the paper's direct policies")
    actor, dims, model_cfg = actor_from_state(state, checkpoint)
    env_cfg = env_config_for_checkpoint(state, dataset)
    fs = env_cfg.observation.frame_stack
    expect = (fs * SELF_DIM, observed_neighbour_dim(env_cfg.observation), 2)
    if tuple(dims) != expect:
        raise RLLabelError(f"checkpoint {checkpoint} expects observations {tuple(dims)}, but the runtime builds "
                           f"{expect} (frame stack {fs})")
    actor.eval()
    net = actor.module[0].module
    model = DeterministicActor(net).eval()
    out = Path(out)
    if out.parent and not out.parent.exists():
        raise RLLabelError(f"output folder {out.parent} does not exist")
    tmp = out.with_name(out.name + ".tmp")
    k = env_cfg.observation.num_neighbours
    example = tuple(torch.as_tensor(a) for a in random_inputs(np.random.default_rng(1), 4, k, dims[0], dims[1]))
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the legacy exporter announces its deprecation; it is chosen on purpose
            torch.onnx.export(
                model, example, str(tmp), input_names=list(INPUT_NAMES), output_names=[OUTPUT_NAME],
                dynamic_axes={"own": {0: "N"}, "neighbours": {0: "N", 1: "K"}, "neighbour_mask": {0: "N", 1: "K"},
                              OUTPUT_NAME: {0: "N"}},
                opset_version=OPSET, dynamo=False,
            )
        proto = onnx.load(str(tmp))
        for key, value in export_metadata(dims, model_cfg, str(state.get("dataset", "?")), env_cfg, checkpoint).items():
            entry = proto.metadata_props.add()
            entry.key, entry.value = key, value
        proto.producer_name = "rllabel"
        onnx.checker.check_model(proto)
        onnx.save(proto, str(tmp))  # weights inline: one self-contained file (well below protobuf's 2 GB)
        diff = parity_check(actor, tmp, dims)
        if log:
            log(f"max_abs_diff: {diff:.3g}")
        if not diff <= tol:
            raise RLLabelError(f"ONNX parity check failed: max_abs_diff {diff:.3g} > {tol:g}; nothing written to {out}")
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return {"path": str(out), "max_abs_diff": diff, "dims": list(dims), "dataset": state.get("dataset"),
            "bytes": out.stat().st_size}
