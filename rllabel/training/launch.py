"""``rllabel train``: from a recipe (or a run folder to resume) to a finished run, with every check done first.

Everything a user can get wrong is checked before anything is written: the recipe and its ``--set`` values,
the output folder (a folder holding a run is continued with ``--resume`` or replaced with ``--force``), a torn
``config.json``. A folder whose run stopped before its first update holds nothing to lose: ``--resume`` starts
it again from step 0 and a new run may replace it, so both commands give the same answer.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field, replace
from pathlib import Path

from rllabel.errors import RLLabelError
from rllabel.training.run_folder import (BEST_FILE, CONFIG_FILE, PROGRESS_FILE, RECIPE_FILE, STATE_FILE,
                                         SUMMARY_FILE, RunFolder)

RUN_FILES = (STATE_FILE, BEST_FILE, PROGRESS_FILE, CONFIG_FILE, RECIPE_FILE, SUMMARY_FILE, "warm_start.pt",
             "distill.pt", "tb")
"""What ``--force`` removes from a folder before a new run starts there."""


@dataclass
class TrainRequest:
    """The ``rllabel train`` options, as given."""

    recipe: str | None = None
    sets: list = field(default_factory=list)
    dataset: str | None = None
    out: str | None = None
    resume: str | None = None
    force: bool = False
    seed: int | None = None
    total_steps: int | None = None
    threads: int | None = None
    device: str | None = None
    progress: bool = True


def option_sets(req: TrainRequest) -> list[str]:
    """The options that are recipe values, as ``--set`` entries (recorded with the run)."""
    out = []
    if req.seed is not None:
        out.append(f"ppo.seed={req.seed}")
    if req.total_steps is not None:
        if req.total_steps < 0:
            raise RLLabelError(f"--total-steps must be at least 0, not {req.total_steps}")
        out.append(f"ppo.total_steps={req.total_steps}")
    if req.threads is not None:
        if req.threads < 1:
            raise RLLabelError(f"--threads must be at least 1, not {req.threads}")
        out.append(f"run.threads={req.threads}")
    if req.device is not None:
        out.append(f'run.device="{req.device}"')
    return out


def plan_new_run(req: TrainRequest, log):
    """A new run: (dataset, config, recipe text, recorded sets, folder)."""
    from rllabel.profiles import profile
    from rllabel.training.recipe import default_recipe, load_recipe

    sets = list(req.sets) + option_sets(req)
    if req.out:  # the folder is checked before anything is loaded or written
        check_new_folder(RunFolder(req.out), req.force, log)
    if req.recipe is None:  # the recipe of the shipped policy for this data set
        dataset = load_data(req.dataset or "nba", log)
        name = default_recipe(profile(dataset).key)
        if dataset.name not in ("nba", "stu"):  # the shipped recipes' extra scenes extend the paper's data only
            sets = ['data.extra_train=""'] + sets
            log(f"training {dataset.name} with the {name} recipe, without its extra {name.upper()} train scenes")
        recipe = load_recipe(name, sets)
    else:
        recipe = load_recipe(req.recipe, sets)
        dataset = None
    folder = RunFolder(req.out or f"runs/{recipe.name}-seed{recipe.config.seed}")
    if not req.out:
        check_new_folder(folder, req.force, log)
    if dataset is None:
        dataset = load_data(req.dataset or recipe.dataset, log)
    return dataset, recipe.config, recipe.text, sets, folder


def check_new_folder(folder: RunFolder, force: bool, log) -> None:
    """Refuse a folder that holds a run unless ``--force``; a run that never updated holds nothing to lose.
    Nothing is removed here: :func:`clear_folder` does that once every other check has passed."""
    if folder.path.exists() and not folder.path.is_dir():
        raise RLLabelError(f"--out {folder.path} is a file, not a folder")
    if not folder.holds_run():
        return
    saved_something = folder.has_checkpoint() or folder.best.is_file() or folder.progress_rows() > 0
    if saved_something and not force:
        raise RLLabelError(f"{folder.path} already holds a training run: continue it with --resume {folder.path}, "
                           "or give --force to start over (its files are replaced)")


def clear_folder(folder: RunFolder, log) -> None:
    """Remove an earlier run's files before a new run starts in its folder (``--force``, or one that never
    updated)."""
    if not folder.holds_run():
        return
    if not (folder.has_checkpoint() or folder.best.is_file() or folder.progress_rows() > 0):
        log(f"{folder.path} holds a run that stopped before its first update (nothing saved): starting over there")
    for name in RUN_FILES:
        target = folder.file(name)
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()


def plan_resume(req: TrainRequest, log):
    """Continue the run in ``req.resume`` with the recipe (and ``--set`` values) it was started with."""
    from rllabel.training.config import config_from_dict
    from rllabel.training.recipe import load_recipe, recipe_from_text

    if req.out and Path(req.out) != Path(req.resume):
        raise RLLabelError("--resume DIR continues in DIR; do not give a different --out")
    folder = RunFolder(req.resume)
    if folder.path.exists() and not folder.path.is_dir():
        raise RLLabelError(f"--resume {folder.path} is a file, not a folder")
    recorded = folder.read_config()
    if recorded is None:
        raise RLLabelError(f"nothing to resume in {folder.path}: it holds no run ({CONFIG_FILE} not found)")
    if req.dataset and recorded.get("dataset") and req.dataset != recorded["dataset"]:
        raise RLLabelError(f"{folder.path} was trained on {recorded['dataset']!r}; resume it without --dataset "
                           f"(or with --dataset {recorded['dataset']})")
    if req.seed is not None:
        raise RLLabelError("--seed starts a new run; a resumed run keeps its seed")
    sets = list(recorded.get("recipe_sets", []))
    text = folder.read_recipe_text()
    extra = list(req.sets) + option_sets(req)
    if req.recipe is not None:  # a new recipe for the rest of the run (checked against the checkpoint)
        recipe = load_recipe(req.recipe, sets + extra)
        cfg, text = recipe.config, recipe.text
    elif text is not None:
        cfg = recipe_from_text(text, str(folder.file(RECIPE_FILE)), sets + extra).config
    else:  # a run started before recipes were files: its recorded configuration
        if req.sets:
            raise RLLabelError(f"{folder.path} was started without a recipe file; --set needs one (give --recipe)")
        cfg = config_from_dict(recorded["train"])
        cfg = replace(cfg, **{k: v for k, v in {"total_steps": req.total_steps, "threads": req.threads,
                                                 "device": req.device}.items() if v is not None})
    dataset = load_data(recorded.get("dataset") or req.dataset or "nba", log)
    return dataset, cfg, text, sets + extra, folder


def load_data(spec: str, log):
    from rllabel.data import load_dataset

    ds = load_dataset(spec)
    if ds.notice:
        log(ds.notice)
    return ds


def run(req: TrainRequest, log=print, before_training=None) -> dict:
    """Plan (every check), then train; returns the training summary. ``before_training`` runs between the
    two (the command line registers the experiments there, after its quick checks)."""
    plan = plan_resume(req, log) if req.resume else plan_new_run(req, log)
    dataset, cfg, text, sets, folder = plan
    if before_training is not None:
        before_training()
    from rllabel.training.ppo import train

    if not req.resume:
        clear_folder(folder, log)
    summary = train(dataset, cfg, folder.path, resume=bool(req.resume), progress=req.progress, log=log,
                    recipe_text=text, recipe_sets=sets)
    return summary
