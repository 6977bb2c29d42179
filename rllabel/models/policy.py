"""Actor and critic as TorchRL modules, built from the environment's specs, and checkpoint loading.

* actor: ``TensorDictModule`` (encoder + Gaussian head: loc, state-independent scale) inside a
  ``ProbabilisticActor``. The default head is the authors' (ML-Agents): a plain Gaussian whose sample x is
  the stored action, learned log-std starting at 0, and the environment applies clip(x, -3, 3) / 3
  (``ACTION_CLIP``); the earlier head, a ``TanhNormal`` in [-1, 1], stays available as ``head='tanh-normal'``
  (older checkpoints load with it). Evaluation uses the deterministic (mean) action, mapped the same way.
* critic: a separate encoder and a linear value head, as a ``ValueOperator``.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import IndependentNormal, ProbabilisticActor, TanhNormal, ValueOperator

from rllabel.envs.config import DECISION_PERIOD
from rllabel.errors import RLLabelError
from rllabel.models.encoder import NeighbourEncoder
from rllabel.profiles import BY_NAME

OBS = ("agents", "observation")
OWN, NEIGH, NMASK = OBS + ("own",), OBS + ("neighbours",), OBS + ("neighbour_mask",)
ACTION = ("agents", "action")
VALUE = ("agents", "state_value")


from rllabel.models.config import ACTION_CLIP, HEADS, LEGACY_MODEL, ModelConfig  # noqa: F401  (their home)


def env_actions(raw, action_clip: float):
    """The simulation's action in [-1, 1] from a policy's raw action (numpy or torch)."""
    if action_clip == 1.0:
        return raw
    return raw.clip(-action_clip, action_clip) / action_clip


class ActorNet(nn.Module):
    def __init__(self, own_dim: int, neigh_dim: int, action_dim: int, cfg: ModelConfig):
        super().__init__()
        self.encoder = NeighbourEncoder(own_dim, neigh_dim, cfg.embed, cfg.heads, cfg.hidden, cfg.layers,
                                        cfg.activation, cfg.input_norm)
        self.loc = nn.Linear(self.encoder.out_dim, action_dim)
        nn.init.zeros_(self.loc.bias)
        if cfg.head == "clipped-normal":  # ML-Agents: Kaiming-normal kernel scaled by 0.2
            nn.init.kaiming_normal_(self.loc.weight)
            self.loc.weight.data.mul_(0.2)
        else:
            self.loc.weight.data.mul_(0.01)
        self.log_std = nn.Parameter(torch.full((action_dim,), cfg.init_log_std))
        # ML-Agents clamps log-sigma to [-20, 2]; the tanh head kept rllabel's earlier [-5, 1].
        self.log_std_range = (-20.0, 2.0) if cfg.head == "clipped-normal" else (-5.0, 1.0)
        self.action_clip = cfg.action_clip

    def mean_action(self, loc: torch.Tensor) -> torch.Tensor:
        """The deterministic simulation action in [-1, 1] for the head's ``loc``."""
        return env_actions(loc, self.action_clip) if self.action_clip != 1.0 else torch.tanh(loc)

    def forward(self, own, neighbours, mask):
        loc = self.loc(self.encoder(own, neighbours, mask))
        scale = self.log_std.clamp(*self.log_std_range).exp().expand_as(loc)
        return loc, scale


class CriticNet(nn.Module):
    """The value of a label's state, from the same observation the actor reads (its own encoder)."""

    def __init__(self, own_dim: int, neigh_dim: int, cfg: ModelConfig):
        super().__init__()
        self.encoder = NeighbourEncoder(own_dim, neigh_dim, cfg.embed, cfg.heads, cfg.hidden, cfg.layers,
                                        cfg.activation, cfg.input_norm)
        self.value = nn.Linear(self.encoder.out_dim, 1)

    def forward(self, own, neighbours, mask):
        return self.value(self.encoder(own, neighbours, mask))


def actor_net(actor) -> "ActorNet":
    """The :class:`ActorNet` inside a ProbabilisticActor built by :func:`make_actor`."""
    return actor.module[0].module


def dims_from_env(env) -> tuple[int, int, int]:
    spec = env.observation_spec
    return (spec[OWN].shape[-1], spec[NEIGH].shape[-1], env.action_spec[ACTION].shape[-1])


def make_actor(own_dim: int, neigh_dim: int, action_dim: int, cfg: ModelConfig = ModelConfig(),
               per_component_log_prob: bool = False) -> ProbabilisticActor:
    """The actor; ``per_component_log_prob`` keeps one log-probability per action component ([..., 2], a
    plain ``Normal``) instead of their sum, so that PPO's ratio is clipped per component as ML-Agents does.
    The parameters are the same either way (checkpoints load into both)."""
    net = TensorDictModule(ActorNet(own_dim, neigh_dim, action_dim, cfg), in_keys=[OWN, NEIGH, NMASK],
                           out_keys=[("agents", "loc"), ("agents", "scale")])
    if cfg.head == "clipped-normal" and per_component_log_prob:
        dist, kwargs = torch.distributions.Normal, {}
    elif cfg.head == "clipped-normal":  # the raw Gaussian sample is the action; the environment clips it
        dist, kwargs = IndependentNormal, {"tanh_loc": False}
    else:
        dist, kwargs = TanhNormal, {"low": -1.0, "high": 1.0}
    return ProbabilisticActor(
        net, in_keys={"loc": ("agents", "loc"), "scale": ("agents", "scale")}, out_keys=[ACTION],
        distribution_class=dist, distribution_kwargs=kwargs,
        return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
    )


def make_critic(own_dim: int, neigh_dim: int, cfg: ModelConfig = ModelConfig()) -> ValueOperator:
    return ValueOperator(CriticNet(own_dim, neigh_dim, cfg), in_keys=[OWN, NEIGH, NMASK], out_keys=[VALUE])


# --- checkpoints --------------------------------------------------------------------------------------------
CHECKPOINT_FORMAT = "rllabel-policy-1"
TRAINING_FORMAT = "rllabel-train-1"
"""The format of a training run's ``checkpoint.pt`` (optimiser and RNG state besides the weights)."""


def policy_state(actor, dims, model_cfg: ModelConfig, dataset: str, extra: dict | None = None) -> dict:
    """What a shipped policy file holds: weights, sizes and provenance (plain tensors and strings only)."""
    return {"format": CHECKPOINT_FORMAT, "dims": list(dims), "model": asdict(model_cfg), "dataset": dataset,
            "actor": actor.state_dict(), **(extra or {})}


def load_checkpoint(path) -> dict:
    """Load a checkpoint safely (``weights_only=True``) with clear errors for missing or corrupt files."""
    state = read_torch_file(path, "checkpoint")
    if isinstance(state, dict) and state.get("format") == TRAINING_FORMAT:  # a run's checkpoint.pt, given by mistake
        raise RLLabelError(f"{path} is a training checkpoint (the state `rllabel train --resume` continues), not a "
                           f"policy; evaluate the run's policy file {Path(path).with_name('best.pt')}")
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise RLLabelError(f"{path} is not an rllabel policy checkpoint (format {CHECKPOINT_FORMAT!r} expected)")
    for key in ("actor", "critic"):
        bad = [k for k, v in (state.get(key) or {}).items() if torch.is_tensor(v) and v.is_floating_point()
               and not torch.isfinite(v).all()]
        if bad:
            raise RLLabelError(f"checkpoint {path} holds non-finite {key} weights ({bad[0]}); it cannot act")
    return state


def read_torch_file(path, what: str = "checkpoint"):
    """``torch.load(..., weights_only=True)`` with one clear error for a missing, empty or corrupt file."""
    p = Path(path)
    if not p.is_file():
        raise RLLabelError(f"{what} {path} does not exist")
    if p.stat().st_size == 0:
        raise RLLabelError(f"{what} {path} is empty")
    try:
        with warnings.catch_warnings():  # random bytes make torch warn about odd pickle protocols first
            warnings.simplefilter("ignore")
            return torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:  # truncated zip, wrong format, pickled objects that are not plain data
        raise RLLabelError(f"not a rllabel checkpoint: {path} ({unreadable_reason(p, err)})") from None


def unreadable_reason(path: Path, err: Exception) -> str:
    """A short, whole-phrase reason why ``torch.load`` failed, for a one-line error.

    PyTorch's own weights-only messages run to several paragraphs about ``weights_only=False`` (which rllabel
    never uses: a checkpoint is data, not code), so only their gist is kept.
    """
    if isinstance(err, OSError):
        return f"cannot be read: {err.strerror or type(err).__name__}"
    text = str(err)
    gist = text.split("WeightsUnpickler error:", 1)[1] if "WeightsUnpickler error:" in text else text
    gist = next((line.strip() for line in gist.splitlines() if line.strip()), type(err).__name__)
    gist = gist.split(". ", 1)[0].rstrip(".")[:80]
    found = re.match(r"Unsupported global: GLOBAL (\S+)", gist)
    with open(path, "rb") as f:
        head = f.read(2)
    if found:
        reason = f"it holds a pickled {found.group(1)[:60]}, not plain weights"
    elif head.startswith(b"PK"):
        reason = "a damaged or truncated PyTorch archive"
    elif head.startswith(b"\x80"):
        reason = f"a damaged pickle ({gist})"
    else:
        reason = "not a PyTorch file, neither a zip archive nor a pickle"
    return f"cannot be read: {reason}"


def actor_from_state(state: dict, path="checkpoint"):
    dims = tuple(state["dims"])
    try:
        cfg = ModelConfig.from_dict(state["model"])
        actor = make_actor(*dims, cfg)
    except (TypeError, ValueError, AssertionError, RLLabelError) as err:
        raise RLLabelError(f"{path} declares a model that cannot be built ({err})") from None
    try:
        actor.load_state_dict(state["actor"])
    except RuntimeError as err:
        raise RLLabelError(f"{path} does not match the model it declares: {str(err).splitlines()[0][:160]}") from None
    return actor, dims, cfg


class LearnedPolicy:
    """A trained actor as a placement method for the evaluation harness (deterministic actions)."""

    output = "action"
    control_period = DECISION_PERIOD
    square_half = None

    def __init__(self, actor, name: str = "rl", residual_force: str | None = None, residual_dead_band: float = 0.0,
                 action_clip: float | None = None):
        self.actor = actor.eval()
        self.name = name
        self.action_clip = float(action_clip if action_clip is not None else actor_net(actor).action_clip)
        self.env_overrides = {"residual_force": residual_force} if residual_force else {}
        if residual_force and residual_dead_band:
            self.env_overrides["residual_dead_band"] = float(residual_dead_band)
        """Environment settings the policy was trained with and must be evaluated with."""

    def reset(self, num_envs: int, num_slots: int) -> None:
        pass

    @torch.no_grad()
    def __call__(self, obs, view):
        from tensordict import TensorDict

        b, m = obs.agent_mask.shape
        td = TensorDict({"agents": TensorDict({"observation": TensorDict({
            "own": torch.as_tensor(obs.self_features, dtype=torch.float32),
            "neighbours": torch.as_tensor(obs.neighbours, dtype=torch.float32),
            "neighbour_mask": torch.as_tensor(obs.neighbour_mask),
        }, batch_size=[b, m])}, batch_size=[b, m])}, batch_size=[b])
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            self.actor(td)
        return env_actions(td.get(ACTION).numpy().astype(float), self.action_clip)


def load_policy(path, env_config=None, name: str = "rl", dataset: str | None = None) -> LearnedPolicy:
    state = load_checkpoint(path)
    trained = str(state.get("dataset", ""))
    # A policy trained under one profile's settings is refused on the other's (names known without data).
    known = str(state.get("profile") or trained)
    if dataset in BY_NAME and known in BY_NAME and BY_NAME[dataset] != BY_NAME[known]:
        raise RLLabelError(f"checkpoint {path} was trained on {trained} ({BY_NAME[known].kind} settings); it cannot "
                           f"run on {dataset} ({BY_NAME[dataset].kind} settings)")
    actor, dims, model_cfg = actor_from_state(state, path)
    residual = state.get("residual_force") or None
    trained_obs = trained_observation(state)  # None for checkpoints written before the task travelled with them
    overlap = bool(trained_obs is not None and trained_obs.overlap)
    crossing = bool(trained_obs is not None and trained_obs.crossing)
    if env_config is not None:
        from rllabel.envs.observations import SELF_DIM, neighbour_dim

        expect = (env_config.observation.frame_stack * SELF_DIM + (2 if residual else 0), neighbour_dim(overlap, crossing), 2)
        if tuple(dims) != expect:
            raise RLLabelError(f"checkpoint {path} expects observations {dims}, this configuration gives {expect}")
    policy = LearnedPolicy(actor, name, residual, float(state.get("residual_dead_band", 0.0)), model_cfg.action_clip)
    if env_config is not None:  # the observation it was trained on, in whatever task it is scored
        obs = replace(env_config.observation, overlap=overlap, crossing=crossing)
        if trained_obs is not None and trained_obs.frame == "aim":  # it only knows the aim frame's features
            obs = replace(obs, frame="aim", aim_point=trained_obs.aim_point)
        if obs != env_config.observation:
            policy.env_overrides["observation"] = obs
    return policy


def trained_observation(state: dict):
    """The ``ObservationConfig`` a checkpoint's policy was trained with (None for the oldest checkpoints)."""
    from rllabel.envs.config import LabelEnvConfig

    env = state.get("env")
    return LabelEnvConfig.from_dict(env).observation if isinstance(env, dict) else None
