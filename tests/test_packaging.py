"""rllabel installs as a package: the wheel carries the scenes, recipes and shipped policies, and runs from anywhere.

An editable install (the project's ``.venv``) reads the repository's folders, so it cannot show that a wheel
works. These tests build the real wheels from a copy of the source tree (``pip wheel --no-index --no-deps
--no-build-isolation``: nothing is downloaded, the checkout gets no ``build/`` folder), install them into fresh
virtual environments and run them from a folder outside the repository:

* ``rllabel``: a venv whose only extra path is the project venv's ``site-packages`` (torch, MuJoCo, ... come
  from there; a plain path entry does not run that folder's ``.pth`` files, so the editable install of rllabel
  stays invisible), then ``rllabel eval --dataset synthetic-court --split test --methods no``;
* ``rllabel-runtime`` (``runtime/pyproject.toml``): see ``test_runtime_distribution_runs_without_torch``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import missing

REPO = Path(__file__).resolve().parents[1]
SOURCE_ITEMS = ("rllabel", "assets", "recipes", "runtime", "pyproject.toml", "setup.py", "MANIFEST.in",
                "README.md", "LICENSE")


def _run(cmd, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.setdefault("MUJOCO_GL", "egl")
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, (f"{' '.join(map(str, cmd))} exited {res.returncode}:\n"
                                 f"{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
    return res


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """A copy of the source tree (what a release is built from), with the policies folder's own files only."""
    from importlib import metadata

    try:
        setuptools_major = int(metadata.version("setuptools").split(".")[0])
    except metadata.PackageNotFoundError:
        setuptools_major = 0
    if setuptools_major < 77:
        missing("building rllabel's wheels offline needs setuptools>=77 in this venv (pip install -e '.[test]')")
    root = tmp_path_factory.mktemp("pkg")
    src = root / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build", "_resources")
    for item in SOURCE_ITEMS:
        path = REPO / item
        if path.is_dir():
            shutil.copytree(path, src / item, ignore=ignore)
        elif path.is_file():
            shutil.copy2(path, src / item)
    (src / "policies").mkdir()
    for f in (REPO / "policies").iterdir():
        if f.is_file():
            shutil.copy2(f, src / "policies" / f.name)
    (src / "policies" / "records").mkdir()  # run records must never reach the wheel, even when present
    (src / "policies" / "records" / "checkpoint.pt").write_bytes(b"not for the wheel")
    return root


def build_wheel(project: Path, out: Path) -> Path:
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-index", "--no-deps", "--no-build-isolation",
          "-w", out, project])
    wheels = sorted(out.glob("*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def make_venv(path: Path, extra_paths=()) -> Path:
    """A fresh venv without pip (pip runs from the project venv with ``--python``), plus ``extra_paths``."""
    _run([sys.executable, "-m", "venv", "--without-pip", path])
    python = path / "bin" / "python"
    purelib = _run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip()
    if extra_paths:
        Path(purelib, "rllabel-test-paths.pth").write_text("".join(f"{p}\n" for p in extra_paths))
    return python


def install(python: Path, wheel: Path) -> None:
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--quiet", "--no-index", "--no-deps", wheel])


@pytest.mark.slow
def test_wheel_carries_resources_and_runs_eval_outside_the_repository(work):
    wheel = build_wheel(work / "src", work / "dist")
    names = zipfile.ZipFile(wheel).namelist()
    res = "rllabel/_resources/"
    recipes = sorted(p.name for p in (REPO / "recipes").glob("*.toml"))
    expected = ["assets/mjcf/court.xml", "assets/mjcf/campus.xml", "assets/mjcf/common/visual.xml",
                "policies/nba.pt", "policies/stu.pt", "policies/nba.onnx", "policies/stu.onnx"]
    for name in expected + [f"recipes/{r}" for r in recipes]:
        assert res + name in names, f"{name} missing from {wheel.name}"
    data_files = [f.relative_to(REPO).as_posix() for f in (REPO / "rllabel").rglob("*")
                  if f.is_file() and f.suffix not in (".py", ".pyc") and f.name != "README.md"]
    assert not [f for f in data_files if f not in names], "package data missing: declare it in pyproject.toml"
    assert not [n for n in names if "records" in n], "run records went into the wheel"
    assert wheel.stat().st_size < 5 * 2**20

    python = make_venv(work / "venv", [sysconfig.get_paths()["purelib"]])
    install(python, wheel)
    outside = work / "elsewhere"
    outside.mkdir()
    probe = ("import json, rllabel, rllabel.resources as r; print(json.dumps({'file': rllabel.__file__, "
             "'root': str(r.repo_root()), 'assets': str(r.assets_dir()), 'recipes': sorted(p.name for p in "
             "r.recipes_dir().glob('*.toml')), 'nba': str(r.shipped_policy('nba')), "
             "'stu_onnx': r.shipped_policy('stu', '.onnx').is_file()}))")
    found = json.loads(_run([python, "-c", probe], cwd=outside).stdout)
    venv = str((work / "venv").resolve())
    assert found["file"].startswith(venv), f"imported {found['file']}, not the installed wheel"
    assert found["root"] == "None" and found["assets"].startswith(venv) and found["nba"].startswith(venv)
    assert found["recipes"] == recipes and found["stu_onnx"]
    _run([work / "venv" / "bin" / "rllabel", "eval", "--dataset", "synthetic-court", "--split", "test",
          "--methods", "no", "--out", outside / "eval"], cwd=outside)
    metrics = json.loads((outside / "eval" / "metrics.json").read_text())
    assert metrics["split"] == "test" and 0.0 < metrics["methods"]["no"]["OCC"] < 1.0


PLACE_FRAMES = """
import json, sys
import numpy as np
from rllabel.runtime import LabelPlacer

placer = LabelPlacer(sys.argv[1])
ids = ["a", "b", "c", 7, 8]
pos = np.array([[-1.0, 0.0], [-0.5, 0.2], [0.0, 0.0], [0.5, -0.2], [1.0, 0.1]])
vel = np.array([[1.0, 0.0], [0.8, 0.1], [0.6, 0.0], [0.4, -0.1], [0.2, 0.0]])
frames = []
for f in range(45):  # 0.73 s at 60 Hz: decisions at 0, 0.1, ..., 0.7 s
    out = placer.update(ids, pos + vel * f / 60, vel, dt=1 / 60)
    frames.append({"ids": out.ids, "offsets": out.offsets.tolist(), "uv": out.label_uv.tolist(),
                   "decided": out.decided})
crowd = LabelPlacer(sys.argv[1])  # more than 64 objects: the k-d tree search where scipy is installed
rng = np.random.default_rng(0)
many, many_vel = rng.uniform([-12, -8], [12, 8], (80, 2)), rng.normal(0, 1, (80, 2))
for f in range(12):
    big = crowd.update(list(range(80)), many + many_vel * f / 60, many_vel, dt=1 / 60)
print(json.dumps({"frames": frames, "crowd": big.offsets.tolist(),
                  "modules": sorted(m for m in sys.modules if m.startswith("rllabel"))}))
"""


def _closure(names) -> list:
    """``names`` and the distributions they require (extras left out), as installed in this environment."""
    from importlib import metadata

    from packaging.requirements import Requirement

    todo, seen = list(names), {}
    while todo:
        dist = metadata.distribution(todo.pop())
        key = dist.metadata["Name"].lower().replace("_", "-")
        if key in seen:
            continue
        seen[key] = dist
        for req in map(Requirement, dist.requires or []):
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                todo.append(req.name)
    return list(seen.values())


def _link_distributions(dists, folder: Path) -> None:
    """Symlink each distribution's top-level files (packages, ``.libs``, ``.dist-info``) into ``folder``."""
    folder.mkdir()
    for dist in dists:
        for top in {Path(str(f)).parts[0] for f in dist.files or [] if not str(f).startswith("..")}:
            src = Path(dist.locate_file(top))
            if src.exists() and not (folder / top).exists():
                (folder / top).symlink_to(src)


@pytest.mark.slow
def test_runtime_distribution_runs_without_torch(work, tmp_path):
    """``rllabel-runtime`` declares numpy and onnxruntime only, and places labels in an environment that has
    exactly those (and what they require) and no torch, MuJoCo or TorchRL, as the full install places them.

    The torch-free venv is honest and fast: a fresh venv without system site packages whose one extra path is
    a folder of symlinks to the installed numpy, onnxruntime and their own requirements, nothing else (no
    download; the test checks ``import torch`` fails there). The policy is exported in the full environment
    with ``rllabel export``.
    """
    from rllabel.cli import main

    onnx = tmp_path / "nba.onnx"
    assert main(["export", "--checkpoint", str(REPO / "policies" / "nba.pt"), "--out", str(onnx)]) == 0
    wheel = build_wheel(work / "src" / "runtime", work / "rtdist")
    meta = zipfile.ZipFile(wheel).read(f"{wheel.name.split('-')[0]}-{wheel.name.split('-')[1]}.dist-info/METADATA")
    lines = [line for line in meta.decode().splitlines() if line.startswith("Requires-Dist:") and "extra" not in line]
    requires = sorted(line.split(":", 1)[1].split(">")[0].split("=")[0].strip().lower() for line in lines)
    assert requires == ["numpy", "onnxruntime"], requires
    version = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    assert f"-{version}-" in wheel.name, f"{wheel.name}: rllabel-runtime must follow rllabel's version {version}"

    _link_distributions(_closure(["numpy", "onnxruntime"]), work / "rtdeps")
    python = make_venv(work / "rtvenv", [work / "rtdeps"])
    install(python, wheel)
    blocked = _run([python, "-c", "import importlib.util as u; print([m for m in ('torch', 'torchrl', 'mujoco', "
                    "'tensordict', 'scipy', 'dm_control') if u.find_spec(m)])"], cwd=tmp_path).stdout.strip()
    assert blocked == "[]", f"the runtime venv can import {blocked}"
    script = tmp_path / "place.py"
    script.write_text(PLACE_FRAMES)
    got = json.loads(_run([python, script, onnx], cwd=tmp_path).stdout)
    full = json.loads(_run([sys.executable, script, onnx], cwd=tmp_path).stdout)

    shipped = {n.removesuffix(".py").replace("/", ".").removesuffix(".__init__")
               for n in zipfile.ZipFile(wheel).namelist() if n.endswith(".py")}
    assert set(got["modules"]) == shipped, "runtime/pyproject.toml's py-modules must be the import closure"
    assert sum(f["decided"] for f in got["frames"]) == 8
    last = np.array(got["frames"][-1]["offsets"])
    assert last.shape == (5, 2) and np.isfinite(last).all() and np.abs(last).max() <= 1.2 + 1e-9
    assert np.abs(last).max() > 1e-3, "the policy never moved a label"
    for a, b in zip(got["frames"], full["frames"]):
        assert a["ids"] == b["ids"] == ["a", "b", "c", 7, 8]
        np.testing.assert_allclose(a["offsets"], b["offsets"], atol=1e-9)
    np.testing.assert_allclose(got["crowd"], full["crowd"], atol=1e-9)  # all-pairs search (no scipy) = k-d tree
