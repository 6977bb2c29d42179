"""Coordinate conventions: MuJoCo's frame (the placer's) and the frames of Unity and WebXR apps.

The placer works in the frame of the environment it was trained in: right-handed, z up,
metres, objects on the ground plane z = 0; a camera is a position and a world-from-camera rotation whose
columns are the camera's right, up and back axes (it looks along -back).

* Unity is left-handed and y up: Unity (x, y, z) = MuJoCo (x, z, y). The swap of y and z is a reflection,
  which is exactly what turns Unity's left-handed axes into right-handed ones, so a Unity camera's
  ``transform.right``, ``transform.up`` and ``-transform.forward`` become the camera columns after the swap.
* WebXR is right-handed and y up with -z forward: WebXR (x, y, z) = MuJoCo (x, -z, y) (a rotation). An
  ``XRView``'s ``transform.matrix`` is already world-from-camera with the camera looking along -z and y up,
  like MuJoCo's cameras, so only the world axes change.

These functions are vectorised over leading axes and allocate only their results.
"""

from __future__ import annotations

import numpy as np

from rllabel.runtime.errors import PlacerInputError

_WEBXR_TO_MJ = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""MuJoCo = A @ WebXR for points and directions."""


def _vec3(v) -> np.ndarray:
    """Points [..., 3] as floats; an empty input (no objects) is [0, 3]."""
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):
        raise PlacerInputError("points must be numeric, shape (..., 3)") from None
    if a.size == 0:
        return np.zeros((0, 3))
    if a.shape[-1] != 3:
        raise PlacerInputError(f"points must have 3 coordinates (shape (..., 3)), got shape {a.shape}")
    return a


def unity_to_mujoco(v) -> np.ndarray:
    """Unity points or vectors [..., 3] (x, y up, z) -> MuJoCo (x, y, z up); its own inverse."""
    return _vec3(v)[..., [0, 2, 1]]


mujoco_to_unity = unity_to_mujoco


def webxr_to_mujoco(v) -> np.ndarray:
    """WebXR points or vectors [..., 3] (x, y up, z towards the viewer) -> MuJoCo."""
    return _vec3(v) @ _WEBXR_TO_MJ.T


def mujoco_to_webxr(v) -> np.ndarray:
    """MuJoCo points or vectors [..., 3] -> WebXR."""
    return _vec3(v) @ _WEBXR_TO_MJ


def camera_from_unity(position, right, up, forward) -> tuple[np.ndarray, np.ndarray]:
    """(position [3], rotation [3, 3]) in MuJoCo's frame from a Unity camera's transform.

    Pass ``camera.transform.position``, ``.right``, ``.up`` and ``.forward`` (Unity world vectors).
    """
    r, u, f = unity_to_mujoco(right), unity_to_mujoco(up), unity_to_mujoco(forward)
    return unity_to_mujoco(position), np.stack([r, u, -f], axis=-1)


def camera_from_webxr(matrix) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation) in MuJoCo's frame from an ``XRView.transform.matrix``.

    ``matrix`` is either the 16 numbers of WebXR's Float32Array (column-major, as WebXR stores it) or a
    4 x 4 array indexed [row, column] in the mathematical sense.
    """
    m = np.asarray(matrix, float)
    if m.shape == (16,):
        m = m.reshape(4, 4).T  # column-major storage -> [row, column]
    if m.shape != (4, 4):
        raise PlacerInputError(f"a WebXR transform matrix has 16 numbers or shape (4, 4), got shape {m.shape}")
    return _WEBXR_TO_MJ @ m[:3, 3], _WEBXR_TO_MJ @ m[:3, :3]


def fovy_from_projection(projection) -> tuple[float, float]:
    """(vertical field of view in degrees, aspect width/height) of an OpenGL/WebXR projection matrix.

    Accepts WebXR's 16-number column-major array or a 4 x 4 [row, column] array. Off-centre (asymmetric)
    frusta are approximated by their symmetric field of view.
    """
    p = np.asarray(projection, float)
    if p.shape == (16,):
        p = p.reshape(4, 4).T
    if p.shape != (4, 4) or p[0, 0] <= 0 or p[1, 1] <= 0:
        raise PlacerInputError("not a perspective projection matrix (expected positive P[0][0] and P[1][1])")
    return float(np.degrees(2.0 * np.arctan(1.0 / p[1, 1]))), float(p[1, 1] / p[0, 0])
