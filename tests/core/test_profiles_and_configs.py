"""One home for the data set profile, configurations that round-trip, and no import cycle in the core."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from rllabel.envs.config import LabelEnvConfig, env_config
from rllabel.errors import RLLabelError
from rllabel.profiles import NBA, STU, profile
from rllabel.training.config import TrainConfig, train_config

PACKAGE = Path(__file__).resolve().parents[2] / "rllabel"


@pytest.mark.parametrize("name,expected", [("nba", NBA), ("synthetic-court", NBA), ("stu", STU),
                                           ("synthetic-campus", STU), ("campus", STU), ("NBA", NBA)])
def test_profile_by_name(name, expected):
    assert profile(name) is expected


def test_profile_of_a_loaded_dataset_follows_its_kind():
    from rllabel.data.registry import load_dataset

    assert profile(load_dataset("synthetic-campus")) is STU
    assert profile(load_dataset("synthetic-court")) is NBA


def test_unknown_name_is_a_clear_error_or_the_default():
    with pytest.raises(RLLabelError, match="court-like"):
        profile("my_recording.csv")
    assert profile("my_recording.csv", default=STU) is STU


def test_synthetic_campus_gets_the_stu_force_weights_everywhere():
    """Before the profile had one home, the eval ``force`` on synthetic-campus used the NBA weights."""
    from rllabel.baselines.force import TUNED
    from rllabel.data.registry import load_dataset
    from rllabel.envs import config_for
    from rllabel.evaluation.harness import make_policy

    ds = load_dataset("synthetic-campus")
    force = make_policy("force", config_for(ds), ds)
    assert force.weights == TUNED["stu"] != TUNED["nba"]


@pytest.mark.parametrize("dataset", ["nba", "stu"])
def test_env_config_round_trips_through_json(dataset):
    cfg = env_config(dataset, ray_grid=(-0.4, 0.0, 0.4), yaw_range=(-30.0, 30.0))
    again = LabelEnvConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg and isinstance(again.layout.object_box, tuple)


def test_train_config_round_trips_through_json():
    cfg = train_config("stu", augment=("mirror",))
    assert TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


def test_env_config_with_an_unknown_setting_is_refused():
    d = env_config("nba").to_dict()
    d["layout"]["wings"] = 2
    with pytest.raises(RLLabelError, match="unknown settings wings"):
        LabelEnvConfig.from_dict(d)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rllabel"):
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("rllabel"))
    return out


def _module(path: Path) -> str:
    return ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")


def test_no_import_cycle_in_the_package():
    """Every import counts, also those inside functions: a cycle would tie two modules into one."""
    graph = {_module(p): _imports(p) for p in PACKAGE.rglob("*.py")}
    modules = set(graph)
    # A package's __init__ and its own submodules may import each other (re-exports, not behaviour).
    edges = {m: {d for d in deps if d in modules and d != m and not d.startswith(m + ".")
                 and not m.startswith(d + ".")} for m, deps in graph.items()}
    cycles = []
    for start in sorted(modules):
        reach, todo = set(), list(edges[start])
        while todo:
            d = todo.pop()
            if d not in reach:
                reach.add(d)
                todo.extend(edges[d])
        if start in reach:
            cycles.append(start)
    assert not cycles, "modules on an import cycle: " + ", ".join(cycles)


APPLICATION = {"rllabel.cli"}
"""The command line composes the core with the experiments; it is not part of the core."""


def test_the_core_never_imports_the_experiments():
    offenders = []
    for p in PACKAGE.rglob("*.py"):
        mod = _module(p)
        if mod.startswith("rllabel.experiments") or mod in APPLICATION:
            continue
        bad = sorted(d for d in _imports(p) if d.startswith("rllabel.experiments"))
        if bad:
            offenders.append(f"{mod} imports {', '.join(bad)}")
    assert not offenders, "; ".join(offenders)


def test_the_planners_are_methods_once_the_experiments_are_imported():
    from rllabel.evaluation.harness import parse_methods

    import rllabel.experiments.register  # noqa: F401

    assert parse_methods("force,lookahead-lean") == [("force", "force", None), ("lookahead-lean", "lookahead-lean", None)]


def test_export_reads_the_task_configuration_a_checkpoint_carries():
    from rllabel.export import env_config_for_checkpoint

    cfg = env_config("nba", move_unit=2.5)
    assert env_config_for_checkpoint({"dataset": "nba", "profile": "nba", "env": cfg.to_dict()}) == cfg
    # an old checkpoint without it: its profile's defaults
    assert env_config_for_checkpoint({"dataset": "synthetic-campus"}) == env_config("stu")
    with pytest.raises(RLLabelError, match="trained under the nba settings"):
        env_config_for_checkpoint({"dataset": "nba", "profile": "nba", "env": cfg.to_dict()}, dataset="stu")
