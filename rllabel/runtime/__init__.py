"""Deployable label placement: the trained policy as a per-frame call, with numpy and onnxruntime only.

``import rllabel.runtime`` loads neither torch nor MuJoCo (a test checks it); onnxruntime is imported
when a policy file is opened. See ``README.md`` in this folder for how Unity, WebXR and Python apps call it.
"""

from __future__ import annotations

from rllabel.runtime.conventions import (camera_from_unity, camera_from_webxr, fovy_from_projection,
                                         mujoco_to_unity, mujoco_to_webxr, unity_to_mujoco, webxr_to_mujoco)
from rllabel.runtime.errors import PlacerInputError, PolicyFileError
from rllabel.runtime.placer import LabelPlacer, Placement
from rllabel.runtime.policy import OnnxPolicy

__all__ = [
    "LabelPlacer", "Placement", "OnnxPolicy", "PlacerInputError", "PolicyFileError",
    "camera_from_unity", "camera_from_webxr", "fovy_from_projection",
    "unity_to_mujoco", "mujoco_to_unity", "webxr_to_mujoco", "mujoco_to_webxr",
]
