"""Pinhole projection of the viewer's camera, batched over environments.

Conventions: the camera looks along -z of its frame with y up, like MuJoCo's cameras;
screen coordinates are normalised to [0, 1] with u to the right and v upwards (pixel row = (1 - v) * H);
depth is the distance along the viewing direction. Everything is plain numpy so that the environment,
the evaluation, the viewer and the torch-free runtime share one implementation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SCREEN_W, SCREEN_H = 1920, 1080
DEFAULT_POS = (0.0, -12.0, 11.0)
DEFAULT_FOVY = 60.0
AIM_POINT = (0.0, -1.0, 0.0)
"""The ground point the authors' camera looks at: from :data:`DEFAULT_POS`, 45 degrees down along +y."""


def head_rotation(yaw_deg, pitch_deg) -> np.ndarray:
    """World-from-camera rotations [..., 3, 3] (columns right, up, back) for head yaw/pitch in degrees.

    Yaw 0 looks along +y; pitch is downwards (45 = the authors' camera). Vectorised over any shape.
    """
    yaw, pitch = np.deg2rad(np.asarray(yaw_deg, float)), np.deg2rad(np.asarray(pitch_deg, float))
    fwd = np.stack([np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), -np.sin(pitch)], -1)
    right = np.stack([np.cos(yaw), -np.sin(yaw), np.zeros_like(yaw)], -1)
    up = np.cross(right, fwd)
    return np.stack([right, up, -fwd], axis=-1)


def aim_rotation(eye, point) -> np.ndarray:
    """World-from-camera rotations [..., 3, 3] of cameras at ``eye`` [..., 3] looking at ``point`` [3], level
    (no roll), as :func:`head_rotation` builds them: from the authors' camera position to :data:`AIM_POINT`
    this is exactly their camera's rotation (yaw 0, pitch 45)."""
    d = np.asarray(point, float) - np.asarray(eye, float)
    yaw = np.rad2deg(np.arctan2(d[..., 0], d[..., 1]))
    pitch = np.rad2deg(np.arctan2(-d[..., 2], np.hypot(d[..., 0], d[..., 1])))
    return head_rotation(yaw, pitch)


def viewer_position(distance: float = 0.0) -> np.ndarray:
    """[3] world position of a viewer ``distance`` m farther (negative: nearer) than the authors' camera,
    moved along the authors' line of sight (yaw 0, pitch 45 degrees down), so that the point it looks at on
    the ground stays where it is. 0 gives :data:`DEFAULT_POS` exactly."""
    pos = np.array(DEFAULT_POS, float)
    if distance:
        pos = pos + float(distance) * head_rotation(0.0, 45.0)[:, 2]  # column 2 = back (away from the scene)
    return pos


@dataclass
class Camera:
    """A batch of B cameras sharing one intrinsic (fovy, aspect)."""

    pos: np.ndarray
    """[B, 3] world position."""
    rot: np.ndarray
    """[B, 3, 3] world-from-camera rotation, columns = camera right, up, back."""
    fovy: float = DEFAULT_FOVY
    width: int = SCREEN_W
    height: int = SCREEN_H

    @classmethod
    def default(cls, batch: int = 1, yaw_deg=0.0, pitch_deg=45.0, distance: float = 0.0) -> "Camera":
        """The authors' camera, optionally with the head turned per environment and the viewer moved
        ``distance`` m farther along the line of sight (:func:`viewer_position`)."""
        rot = np.broadcast_to(head_rotation(yaw_deg, pitch_deg), (batch, 3, 3)).copy()
        return cls(pos=np.tile(viewer_position(distance), (batch, 1)), rot=rot)

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def focal(self) -> float:
        """1 / tan(fovy / 2): tangent-space to normalised-device scale."""
        return 1.0 / np.tan(np.deg2rad(self.fovy) / 2)

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points [B, ..., 3] to camera coordinates (right, up, back)."""
        b = self.pos.shape[0]
        flat = points.reshape(b, -1, 3) - self.pos[:, None, :]
        return np.matmul(flat, self.rot).reshape(points.shape)

    def project(self, points: np.ndarray):
        """World points [B, ..., 3] -> (uv [B, ..., 2] in [0, 1], depth [B, ...])."""
        cam = self.to_camera(points)
        depth = -cam[..., 2]
        return self.tangent_to_uv(cam[..., :2] / depth[..., None]), depth

    def tangent_to_uv(self, tan_xy: np.ndarray) -> np.ndarray:
        """Tangent-space (x/depth, y/depth) to normalised screen coordinates."""
        f = self.focal
        return np.stack([0.5 + 0.5 * f * tan_xy[..., 0] / self.aspect, 0.5 + 0.5 * f * tan_xy[..., 1]], -1)

    def uv_to_pixels(self, uv: np.ndarray) -> np.ndarray:
        """Normalised screen coordinates to pixel (column, row) with row 0 at the top."""
        return np.stack([uv[..., 0] * self.width, (1.0 - uv[..., 1]) * self.height], -1)

    def aimed_at(self, point) -> "Camera":
        """The same eyes and intrinsics, each looking at the world point ``point`` [3] (:func:`aim_rotation`):
        a frame that turns when the viewer walks and stays put when the viewer only turns the head."""
        return Camera(self.pos, aim_rotation(self.pos, point), self.fovy, self.width, self.height)

    def take(self, idx) -> "Camera":
        """The cameras of a subset (or repetition) of environments."""
        return Camera(self.pos[idx], self.rot[idx], self.fovy, self.width, self.height)
