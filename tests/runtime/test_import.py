"""``import rllabel.runtime`` (and using it) loads neither torch nor MuJoCo."""

from __future__ import annotations

import subprocess
import sys

CODE = """
import sys
import numpy as np
import rllabel.runtime
heavy = [m for m in ("torch", "mujoco", "torchrl", "tensordict", "dm_control") if m in sys.modules]
assert not heavy, f"import rllabel.runtime imported {heavy}"
if len(sys.argv) > 1:  # a whole frame loop with a real ONNX policy
    placer = rllabel.runtime.LabelPlacer(sys.argv[1])
    for f in range(20):
        placer.update(["a", "b", "c"], np.array([[0, 0], [0.5, 0], [-0.5, 0.3]]) + f * 0.01, np.full((3, 2), 0.9), dt=1 / 90)
    heavy = [m for m in ("torch", "mujoco", "torchrl", "tensordict", "dm_control") if m in sys.modules]
    assert not heavy, f"running a LabelPlacer imported {heavy}"
print("ok")
"""


def test_import_is_light():
    r = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


def test_running_is_light(tiny_onnx):
    r = subprocess.run([sys.executable, "-c", CODE, str(tiny_onnx)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
