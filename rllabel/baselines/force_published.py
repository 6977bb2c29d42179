"""The Force baseline exactly as the RL-Label authors published it.

What their Unity script does, every physics frame (0.02 s), for each label:

1. Labels (panel centres) and objects (collider centres) are projected onto a view plane 1 m in front of
   the camera, in that plane's local units (the plane is a Unity plane scaled by 3, so a unit is 3 m on
   the plane: local = tangent-space / 3).
2. Every other label and every other object (not its own) repels it with magnitude 1000 / d^2 (d in plane
   units) away from the other. The pairwise bearing is computed by a quadrant-aware formula in which
   ``tanh`` was written where ``atan`` was meant: ``tanh(dy/dx)`` (or ``90 - tanh(dx/dy)``, whichever ratio
   is below 1) read as radians. The attraction to its own anchor is a Hooke spring whose rest length (100
   plane units) exceeds every distance on the plane, so it never pulls.
3. The forces are summed as vectors. The next point on the plane is the label's own plane position (in
   polar form with the same bearing formula) + 0.001 x the summed force; the label heads along the
   direction from its plane position to that point: the target is 1 m along it (a direction in the view
   plane), projected onto a horizontal 2.6 x 2.6 m square centred 2.2 m above its object's collider centre
   (0.3 m above the panel centre), and the label moves towards that target by at most 0.2 m per frame
   (``MoveTowards`` at 10 m/s, measured in 3D, so the 0.3 m height difference slows the final approach),
   keeping its height. Labels are positioned in the world: they do not ride along with their objects
   between frames. No velocity state, damping or look-ahead.

It therefore acts every physics step (``control_period = 1``) and writes label offsets (``output =
'offset'``) through the same slider joints as every other method, clamped to its own +-1.3 m square.
``bearing='atan'`` replaces the ``tanh`` by the intended ``atan`` for comparison.
"""

from __future__ import annotations

import numpy as np

from rllabel.envs.types import SceneView


def bearing_deg(dx: np.ndarray, dy: np.ndarray, fn=np.tanh) -> np.ndarray:
    """The authors' bearing of (dx, dy) in degrees, with ``fn`` (tanh as published, or arctan)."""
    dx = np.where(dx == 0, 0.001, dx)
    dy = np.where(dy == 0, 0.001, dy)
    wide = np.abs(dx) > np.abs(dy)
    a_wide = np.degrees(fn(dy / dx)) + np.where(dx < 0, 180.0, 0.0)
    a_tall = 90.0 - (np.degrees(fn(dx / dy)) + np.where(dy < 0, 180.0, 0.0))
    return np.where(wide, a_wide, a_tall)


class ForcePublished:
    name = "force-published"
    output = "offset"
    control_period = 1

    def __init__(self, layout, repulsion: float = 1000.0, plane_scale: float = 3.0, damping: float = 0.001,
                 step_m: float = 1.0, max_move_m: float = 0.2, square_half: float = 1.3, bearing: str = "tanh",
                 target_height_gap: float = 0.3):
        self.layout = layout
        self.repulsion, self.plane_scale, self.damping = repulsion, plane_scale, damping
        self.step_m, self.max_move_m, self.square_half = step_m, max_move_m, square_half
        self.fn = np.tanh if bearing == "tanh" else np.arctan
        self.gap = target_height_gap

    def reset(self, num_envs: int, num_slots: int) -> None:
        pass

    def __call__(self, obs, view: SceneView) -> np.ndarray:
        lay = self.layout
        cam = view.camera
        pos, pres = view.object_pos, view.present
        b, m, _ = pos.shape
        z = lambda h: np.full((b, m, 1), h)
        label_w = np.concatenate([pos + view.offsets, z(lay.label_height)], -1)
        obj_w = np.concatenate([pos, z(lay.collider_center_z)], -1)
        cc = cam.to_camera(np.concatenate([label_w, obj_w], 1))
        plane = cc[..., :2] / np.maximum(-cc[..., 2:3], 1e-6) / self.plane_scale  # view-plane local units
        lab, obj = plane[:, :m], plane[:, m:]
        valid = pres[:, :, None] & pres[:, None, :] & ~np.eye(m, dtype=bool)[None]

        def push(src):  # summed repulsion on each label i from every src j != i, as (x, y)
            half = (src[:, None, :, :] - lab[:, :, None, :]) / 2  # towards the other, half-way
            ang = np.radians(bearing_deg(half[..., 0], half[..., 1], self.fn) + 180.0)  # away from it
            d = 1e-8 + np.linalg.norm(src[:, None, :, :] - lab[:, :, None, :], axis=-1)
            mag = np.where(valid, self.repulsion / d ** 2, 0.0)
            return np.stack([(mag * np.cos(ang)).sum(2), (mag * np.sin(ang)).sum(2)], -1)

        force = push(lab) + push(obj)
        r = np.linalg.norm(lab, axis=-1)
        a = np.radians(bearing_deg(lab[..., 0], lab[..., 1], self.fn))
        own = np.stack([r * np.cos(a), r * np.sin(a)], -1)
        nxt = own + self.damping * force
        d = nxt - lab
        d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
        # The direction lies in the view plane: x along the camera's right, y along its up; only its
        # horizontal part moves the label (the clamp square is horizontal and the height is kept).
        right, up = cam.rot[:, None, :, 0], cam.rot[:, None, :, 1]
        move3 = d[..., :1] * right + d[..., 1:] * up
        target = view.offsets + self.step_m * move3[..., :2]
        target = np.clip(target, -self.square_half, self.square_half)
        delta = target - view.offsets
        dist = np.sqrt((delta ** 2).sum(-1, keepdims=True) + self.gap ** 2)  # 3D distance to the target
        scale = np.where(dist > self.max_move_m, self.max_move_m / np.maximum(dist, 1e-12), 1.0)
        return np.where(pres[..., None], view.offsets + delta * scale, 0.0)
