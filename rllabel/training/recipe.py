"""Training recipes as TOML files: everything a run learns with, in one file a user can read, copy and cite.

A recipe has the sections ``[recipe]`` (name, description, the data set whose defaults it starts from),
``[task]`` (viewpoint randomisation, exploring starts, the overlap observation, and ``[task.reward]``: every
training reward term that differs from the paper's), ``[data]`` (extra train scenes, augmentation), ``[model]``,
``[ppo]``, ``[run]`` (threads, collector workers, device: how a run is executed, not what it learns),
``[experiment]`` (rllabel's research variants, measured beside the recipe: residual, look-ahead teacher; the
configuration's ``experiment`` block) and ``[[phases]]`` (reward terms that switch on at a step or fraction of
training). Keys a section does not name keep the data set's defaults (the authors' ML-Agents settings,
:func:`rllabel.training.config.train_config`).

``rllabel train --recipe FILE --set ppo.seed=1`` resolves the file (and ``--set`` values, parsed as TOML values)
into a :class:`~rllabel.training.config.TrainConfig`; the file's text is copied into the run folder and the
checkpoints so that ``--resume`` and a reader see exactly what the run learnt with.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path

from rllabel.errors import RLLabelError
from rllabel.training.experiment import EXPERIMENT_FIELDS, ExperimentConfig
from rllabel.training.config import Phase, TrainConfig, train_config

SECTIONS = {
    "task": {"yaw_range": "yaw_range", "pitch_range": "pitch_range", "initial_offset": "initial_offset",
             "overlap": "overlap_feature", "crossing": "crossing_feature", "frame": "observation_frame"},
    "data": {"extra_train": "extra_train", "augment": "augment", "procedural_scenes": "procedural_scenes",
             "procedural_seed": "procedural_seed"},
    "ppo": {k: k for k in ("total_steps", "schedule_steps", "num_envs", "horizon", "buffer_size", "epochs",
                           "minibatch", "lr", "lr_decay", "clip", "clip_final", "gamma", "lmbda", "entropy",
                           "entropy_final", "value_coef", "value_loss", "clip_value", "ratio", "max_grad_norm",
                           "reward_scale", "curriculum", "warm_start_steps", "warm_start_log_std", "init_from",
                           "eval_every", "seed", "select_suite")},
    "run": {"threads": "threads", "workers": "workers", "device": "device"},
    "experiment": {k: f"experiment.{k}" for k in EXPERIMENT_FIELDS},
}
"""Recipe section -> key -> :class:`TrainConfig` field (``[experiment]`` maps onto the fields of its
``experiment`` block, :class:`~rllabel.training.experiment.ExperimentConfig`; ``[model]`` onto ``ModelConfig``,
``[task.reward]`` onto ``RewardConfig``, ``[[phases]]`` onto :class:`Phase`)."""
RUN_FIELDS = tuple(SECTIONS["run"].values())
"""Fields that say how a run is executed, not what it learns: a recipe's result does not depend on them."""
EVERY_LABEL = 10 ** 6
"""``curriculum = "all"``: every label controlled from the start."""


@dataclass(frozen=True)
class Recipe:
    """A resolved recipe: the configuration, the data set it names, and the text it came from."""

    name: str
    dataset: str
    config: TrainConfig
    text: str
    path: str = ""


def recipes_dir() -> Path:
    """The folder of the recipe files rllabel ships (``recipes/`` in the repository or the installed package)."""
    try:
        from rllabel.resources import recipes_dir as shipped
    except ImportError:  # a tree without the resource lookup: the repository layout
        return Path(__file__).resolve().parents[2] / "recipes"
    return shipped()


def find_recipe(spec: str) -> Path:
    """A recipe file by path, or by the name of a shipped recipe (``nba`` -> ``recipes/nba.toml``)."""
    path = Path(spec)
    if path.is_file():
        return path
    shipped = recipes_dir() / (spec if spec.endswith(".toml") else f"{spec}.toml")
    if shipped.is_file() and path.parent == Path("."):
        return shipped
    names = ", ".join(sorted(p.stem for p in recipes_dir().glob("*.toml")))
    raise RLLabelError(f"recipe {spec} not found (a .toml file, or one of the shipped recipes: {names})")


def load_recipe(spec: str, sets: list[str] | tuple = ()) -> Recipe:
    """Read and resolve a recipe file, then apply ``--set section.key=value`` overrides."""
    path = find_recipe(spec)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise RLLabelError(f"cannot read recipe {path} ({err})") from None
    return recipe_from_text(text, str(path), sets)


def recipe_from_text(text: str, source: str = "recipe", sets: list[str] | tuple = ()) -> Recipe:
    """Resolve a recipe's TOML text (the run folder's copy, or a file's)."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise RLLabelError(f"recipe {source} is not valid TOML ({err})") from None
    for item in sets:
        apply_set(doc, item)
    head = doc.get("recipe", {})
    if not isinstance(head, dict):
        raise RLLabelError(f"recipe {source}: [recipe] must be a table")
    dataset = str(head.get("dataset", "nba"))
    try:
        cfg = resolve(doc, dataset)
    except RLLabelError as err:
        raise RLLabelError(f"recipe {source}: {err}") from None
    except (TypeError, ValueError) as err:
        raise RLLabelError(f"recipe {source}: a value has the wrong type ({err})") from None
    return Recipe(str(head.get("name", Path(source).stem)), dataset, cfg, text, source)


def apply_set(doc: dict, item: str) -> None:
    """``section.key=value`` (value in TOML syntax; a bare word is a string) into the parsed recipe."""
    key, sep, raw = item.partition("=")
    parts = [p.strip() for p in key.strip().split(".")]
    if not sep or len(parts) < 2 or not all(parts):
        raise RLLabelError(f"--set {item!r}: expected SECTION.KEY=VALUE, e.g. ppo.seed=1")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        if not raw.strip().replace("-", "").replace("_", "").isalnum():
            raise RLLabelError(f"--set {item!r}: {raw.strip()!r} is not a TOML value") from None
        value = raw.strip()
    node = doc
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise RLLabelError(f"--set {item!r}: {p} is not a section")
    node[parts[-1]] = value


def resolve(doc: dict, dataset: str) -> TrainConfig:
    """The :class:`TrainConfig` a parsed recipe describes (unknown sections and keys are errors)."""
    known = set(SECTIONS) | {"recipe", "model", "phases"}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise RLLabelError(f"unknown section [{unknown[0]}] (expected {', '.join(sorted(known))})")
    head = doc.get("recipe", {})
    _no_unknown(head, {"name", "description", "dataset", "preset"}, "[recipe]")
    cfg = train_config(dataset, str(head.get("preset", "faithful")))
    values: dict = {}
    experiment: dict = {}
    for section, mapping in SECTIONS.items():
        table = dict(doc.get(section, {}))
        reward = table.pop("reward", None) if section == "task" else None
        procedural = table.pop("procedural", None) if section == "data" else None
        _no_unknown(table, set(mapping), f"[{section}]")
        for key, value in table.items():
            block, _, name = mapping[key].rpartition(".")
            if block:  # a field of the experiment block
                experiment[name] = _field_value(name, value, ExperimentConfig)
            else:
                values[name] = _field_value(name, value)
        if reward is not None:
            values["reward"] = _reward_terms(reward, "[task.reward]")
        if procedural is not None:
            values["procedural"] = _procedural(procedural)
    if experiment:
        values["experiment"] = replace(cfg.experiment, **experiment)
    if "model" in doc:
        values["model"] = _model(cfg, doc["model"])
    if "phases" in doc:
        values["phases"] = tuple(_phase(p, i) for i, p in enumerate(doc["phases"]))
    return train_config(dataset, str(head.get("preset", "faithful")), **values)


def _no_unknown(table, allowed: set, where: str) -> None:
    if not isinstance(table, dict):
        raise RLLabelError(f"{where} must be a table")
    bad = sorted(set(table) - allowed)
    if bad:
        raise RLLabelError(f"unknown key {bad[0]!r} in {where} (expected one of {', '.join(sorted(allowed))})")


def _field_value(name: str, value, of=TrainConfig):
    if name == "curriculum":
        if value == "all":
            return ((0.0, EVERY_LABEL),)
        return tuple((float(a), int(b)) for a, b in value)
    if name in ("yaw_range", "pitch_range"):
        lo, hi = value
        return (float(lo), float(hi))
    if name == "augment":
        return tuple(str(v) for v in value)
    default = of.__dataclass_fields__[name].default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise RLLabelError(f"{name} must be true or false, not {value!r}")
        return value
    if isinstance(default, (int, float)) and not isinstance(value, (int, float)) or isinstance(value, bool):
        raise RLLabelError(f"{name} must be a number, not {value!r}")
    if isinstance(default, str) and not isinstance(value, str):
        raise RLLabelError(f"{name} must be a string, not {value!r}")
    return type(default)(value) if isinstance(default, (int, float)) and default is not None else value


def _reward_terms(table, where: str) -> dict:
    from rllabel.envs.config import RewardConfig

    names = {f.name for f in fields(RewardConfig)}
    _no_unknown(table, names, where)
    out = {}
    for key, value in table.items():
        if isinstance(value, bool) != isinstance(getattr(RewardConfig(), key), bool):
            raise RLLabelError(f"{where} {key} has the wrong type ({value!r})")
        out[key] = value if isinstance(value, bool) else float(value)
    return out


def _procedural(table) -> dict:
    """``[data.procedural]``: parameters of the procedural scene source, checked by the source itself."""
    from rllabel.data.procedural import ProceduralParams

    if not isinstance(table, dict):
        raise RLLabelError("[data.procedural] must be a table")
    ProceduralParams.from_dict(table)  # unknown keys and bad ranges are refused here, in one line
    return dict(table)


def _model(cfg: TrainConfig, table):
    from rllabel.models.config import ModelConfig

    names = {f.name for f in fields(ModelConfig)}
    _no_unknown(table, names, "[model]")
    try:
        return replace(cfg.model, **table)
    except (TypeError, ValueError, AssertionError) as err:
        raise RLLabelError(f"[model] cannot be built ({err})") from None


def _phase(table, index: int) -> Phase:
    where = f"[[phases]] #{index + 1}"
    _no_unknown(table, {"at_step", "at_fraction", "reward", "schedule_steps", "name"}, where)
    if ("at_step" in table) == ("at_fraction" in table):
        raise RLLabelError(f"{where} needs exactly one of at_step or at_fraction")
    fraction = table.get("at_fraction")
    if fraction is not None and not 0.0 <= float(fraction) <= 1.0:
        raise RLLabelError(f"{where} at_fraction must be within [0, 1], not {fraction}")
    return Phase(at_step=int(table.get("at_step", 0)), at_fraction=None if fraction is None else float(fraction),
                 reward=_reward_terms(table.get("reward", {}), f"{where} reward"),
                 schedule_steps=int(table.get("schedule_steps", 0)))


def default_recipe(dataset_key: str) -> str:
    """The recipe ``rllabel train --dataset NAME`` uses without ``--recipe``: the shipped policy's training from
    scratch (``nba``, ``stu``). The shipped files are those runs trained on by ``nba-viewpoints-finetune`` and
    ``stu-mixed-finetune``, which start from ``policies/nba-base.pt`` and ``policies/stu-base.pt`` and so need a
    policy of the same sizes, not a data set alone."""
    return "stu" if dataset_key == "stu" else "nba"
