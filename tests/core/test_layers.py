"""rllabel's layers import downwards only, read from the source with ``ast`` (nothing is imported to check it).

* the task (``rllabel/envs``) never imports its baselines: the residual variant's base policy is injected;
* the MuJoCo scene (``rllabel/scene``) never imports the deployable runtime that re-implements it;
* the runtime imports no torch, TorchRL, TensorDict or MuJoCo, and from rllabel only itself and the modules
  declared torch-free here, whose own import-time imports are checked to stay torch-free in turn.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "rllabel"
HEAVY = ("torch", "torchrl", "tensordict", "mujoco", "dm_control")
TORCH_FREE = {
    "rllabel", "rllabel.errors", "rllabel._util", "rllabel.profiles",
    "rllabel.envs", "rllabel.envs.config", "rllabel.envs.observations",
    "rllabel.geometry", "rllabel.geometry.camera", "rllabel.geometry.crossings", "rllabel.geometry.occlusion",
    "rllabel.scene", "rllabel.scene.layout", "rllabel.scene.dynamics",
}
"""rllabel modules outside ``rllabel.runtime`` that the runtime may import: numpy (and scipy) only."""


def _module(path: Path) -> str:
    return ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")


def _path(module: str) -> Path | None:
    base = PACKAGE.parent.joinpath(*module.split("."))
    for p in (base.with_suffix(".py"), base / "__init__.py"):
        if p.is_file():
            return p
    return None


def _imports(path: Path, import_time_only: bool = False) -> set[str]:
    """Modules ``path`` imports (``from a import b`` gives a.b too where b is a module). With
    ``import_time_only``, imports inside functions (run only when called) are left out."""
    out: set[str] = set()

    def visit(node) -> None:
        if import_time_only and isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            return
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names if _path(f"{node.module}.{a.name}"))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text()))
    return out


def _files(sub: str) -> list[Path]:
    files = sorted((PACKAGE / sub).glob("*.py"))
    assert files, f"no sources under rllabel/{sub}"
    return files


def _offenders(sub: str, bad) -> list[str]:
    return [f"{_module(p)} imports {d}" for p in _files(sub) for d in sorted(_imports(p)) if bad(d)]


def _under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def test_the_task_never_imports_the_baselines():
    offenders = _offenders("envs", lambda d: _under(d, "rllabel.baselines"))
    assert not offenders, "; ".join(offenders)


def test_the_scene_never_imports_the_runtime():
    offenders = _offenders("scene", lambda d: _under(d, "rllabel.runtime"))
    assert not offenders, "; ".join(offenders)


def test_the_runtime_imports_only_itself_and_declared_torch_free_modules():
    def bad(d: str) -> bool:
        if any(_under(d, h) for h in HEAVY):
            return True
        return _under(d, "rllabel") and not _under(d, "rllabel.runtime") and d not in TORCH_FREE

    offenders = _offenders("runtime", bad)
    assert not offenders, "; ".join(offenders)


def test_the_declared_torch_free_modules_stay_torch_free_when_imported():
    """What importing a declared module runs (its import-time imports, and its parent packages) is again
    declared torch-free or third-party and light, so the runtime's promise does not rot one import away."""
    offenders = []
    for mod in sorted(TORCH_FREE):
        path = _path(mod)
        assert path is not None, f"{mod} is declared torch-free but does not exist"
        parents = {".".join(mod.split(".")[:i]) for i in range(1, mod.count(".") + 1)}
        for d in sorted(_imports(path, import_time_only=True) | parents):
            if any(_under(d, h) for h in HEAVY) or (_under(d, "rllabel") and d not in TORCH_FREE):
                offenders.append(f"{mod} imports {d}")
    assert not offenders, "; ".join(offenders)


def test_the_checker_sees_an_offending_import(tmp_path):
    """The rules above can fail: an import inside a function, and ``from package import module``, count."""
    src = tmp_path / "mod.py"
    src.write_text("def f():\n    from rllabel import baselines\n    import torch\n")
    found = _imports(src)
    assert {"rllabel.baselines", "torch"} <= found
    assert not _imports(src, import_time_only=True)


RESIDUAL_WITHOUT_BASELINES = """
import sys
from rllabel.data.registry import load_dataset
from rllabel.envs.config import env_config
from rllabel.envs.factory import make_world
from rllabel.errors import RLLabelError
scenes = load_dataset("synthetic-court").scenes[:1]
cfg = env_config("nba", residual_force="nba")
assert "rllabel.baselines" not in sys.modules, "the task imported its baselines"
try:
    make_world(scenes, "court", cfg)
    raise SystemExit("a residual world was built without its base policy")
except RLLabelError as e:
    assert "import rllabel.baselines" in str(e), e
import rllabel.baselines
world = make_world(scenes, "court", cfg)
assert type(world.force).__name__ == "ForceBaseline", world.force
print("ok")
"""


def test_the_residual_base_policy_is_injected_by_the_baselines():
    """The task alone builds no residual world (a one-line error says what to import); once the baselines
    are imported, it gets the tuned force baseline as its base."""
    r = subprocess.run([sys.executable, "-c", RESIDUAL_WITHOUT_BASELINES], capture_output=True, text=True,
                       timeout=300, cwd=PACKAGE.parent)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:] + r.stdout[-500:]
