"""A strong, temporally coherent force-based placer (the baseline users would pick).

In the spirit of Vaaraniemi et al. (2012) and the label-management literature it cites, each label feels,
every decision, in screen space:

* repulsion from every other label panel and every other object it overlaps (or comes within a margin
  of), along the axis of least overlap, proportional to the overlap;
* a leader-crossing term that pushes a label whose leader line crosses another towards its own object's
  side of the other object (which uncrosses the pair);
* a screen-edge term that keeps the panel inside the image;

and, in the world, a spring pulling it back to its anchor above the object. All forces are evaluated at
positions predicted ``lookahead`` seconds ahead from the objects' velocities, so the label starts to make
way before a collision. The screen forces are mapped to horizontal world motion through each label's
own 2 x 2 projection Jacobian, turned into a desired relative velocity (capped, and smoothed over time:
the friction relative to the object's motion), and realised through the same label dynamics as the
learned policy (one velocity change per decision, with a dead band so a label at rest stays at rest).

The weights are tuned on the train and validation scenes only (``rllabel/baselines/tune_force.py``);
the chosen values are committed in ``TUNED`` below.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from rllabel.envs.config import DECISION_PERIOD
from rllabel.envs.types import SceneView
from rllabel.geometry.crossings import crossing_matrix


@dataclass(frozen=True)
class ForceWeights:
    """Weights of the force model; each may also be an array [B, 1] (one setting per environment)."""

    label_repulsion: float = 4.0
    """Gain on panel-panel overlap (screen space, metres at the label's depth)."""
    object_repulsion: float = 3.0
    """Gain on panel-object overlap."""
    margin: float = 0.1
    """Extra clearance (metres at the label's depth) kept around panels and objects."""
    anchor: float = 0.5
    """Spring towards the anchor (1/s^2 equivalent)."""
    crossing: float = 1.0
    """Push that uncrosses leader lines (metres)."""
    edge: float = 2.0
    """Gain keeping panels on screen."""
    lookahead: float = 0.4
    """Seconds ahead at which positions are predicted from the objects' velocities."""
    gain: float = 2.0
    """Desired relative velocity per unit force (1/s)."""
    max_speed: float = 2.5
    """Cap on the desired relative speed (m/s)."""
    smoothing: float = 0.5
    """Weight of the previous desired velocity (temporal coherence, 0 = none)."""
    deadband: float = 0.15
    """Action components below this (in units of move_unit) are not applied."""

    def as_arrays(self, batch: int) -> dict:
        """Every weight as an array [B, 1, 1] that broadcasts over labels (and label pairs)."""
        return {k: np.broadcast_to(np.asarray(v, float).reshape(-1, 1, 1), (batch, 1, 1))
                for k, v in asdict(self).items()}


TUNED = {
    # rllabel.baselines.tune_force --dataset nba --settings 511 --seed 0 (its scores: eval/force_search/nba.json at commit ff2515f)
    "nba": ForceWeights(label_repulsion=1.821, object_repulsion=15.4, margin=0.2141, anchor=0.07193, crossing=2.474, edge=0.5959, lookahead=0.3646, gain=3.406, max_speed=2.512, smoothing=0.08112, deadband=0.2882),
    # rllabel.baselines.tune_force --dataset stu --settings 255 --per-batch 16 --seed 0 (its scores: eval/force_search/stu.json at commit ff2515f)
    "stu": ForceWeights(label_repulsion=7.788, object_repulsion=5.909, margin=0.1846, anchor=0.1664, crossing=4.924, edge=9.442, lookahead=0.6855, gain=4.569, max_speed=2.91, smoothing=0.35, deadband=0.05404),
}
"""Weights chosen by the random search (docs/experiments.md, 'Baselines'); replaced when re-tuned."""


class ForceBaseline:
    """The tuned force model as a placement policy (``output='action'``, once per decision)."""

    name = "force"
    output = "action"
    control_period = DECISION_PERIOD
    square_half = None

    def __init__(self, config, weights: ForceWeights = ForceWeights()):
        self.config = config
        self.weights = weights
        self._v_des = None

    def reset(self, num_envs: int, num_slots: int) -> None:
        self._v_des = np.zeros((num_envs, num_slots, 2))

    def __call__(self, obs, view: SceneView) -> np.ndarray:
        b, m, _ = view.offsets.shape
        if self._v_des is None or self._v_des.shape[:2] != (b, m):
            self.reset(b, m)
        action, self._v_des = self.propose(view, self._v_des)
        return action

    def propose(self, view: SceneView, prev_v_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Actions [B, M, 2] and the new desired velocities, from the state and the previous desired velocities.

        Pure (no state kept), so that an environment can evaluate the force proposal for some environments
        without advancing the others (the residual policy's observation uses it).
        """
        cfg, lay = self.config, self.config.layout
        b, m, _ = view.offsets.shape
        w = self.weights.as_arrays(b)
        pres = view.present
        cam = view.camera
        tau = w["lookahead"]
        obj = view.object_pos + view.object_vel * tau
        off = view.offsets + view.rel_vel * tau * 0.5
        z = lambda h: np.full((b, m, 1), h)
        lab3 = np.concatenate([obj + off, z(lay.label_height)], -1)
        obj_c = np.concatenate([obj, z(lay.object_box[2] / 2)], -1)
        cc = cam.to_camera(np.concatenate([lab3, obj_c], 1))
        depth = np.maximum(-cc[..., 2], 1e-3)
        tan = cc[..., :2] / depth[..., None]
        lt, ot = tan[:, :m], tan[:, m:]
        ld, od = depth[:, :m], depth[:, m:]
        # Half extents in tangent units.
        lhw = (lay.panel_width / 2) / ld
        lhh = (lay.panel_height / 2) / ld
        ohw = (lay.object_box[0] / 2) / od
        ohh = (lay.object_box[2] / 2) * 0.8 / od  # a 1 m box seen from 45 degrees above
        margin = w["margin"][..., 0] / ld  # [B, M] in tangent units at label i's depth
        valid = pres[:, :, None] & pres[:, None, :] & ~np.eye(m, dtype=bool)[None]

        def overlap_push(ct, hw, hh, gainv):
            dx = lt[:, :, None, 0] - ct[:, None, :, 0]
            dy = lt[:, :, None, 1] - ct[:, None, :, 1]
            ox = lhw[:, :, None] + hw[:, None, :] + margin[:, :, None] - np.abs(dx)
            oy = lhh[:, :, None] + hh[:, None, :] + margin[:, :, None] - np.abs(dy)
            hit = (ox > 0) & (oy > 0) & valid
            along_x = ox * (1.0 / 1.0) < oy * 2.0  # prefer sideways pushes (panels are wide, not tall)
            sx = np.where(dx >= 0, 1.0, -1.0)
            sy = np.where(dy >= 0, 1.0, -1.0)
            fx = np.where(hit & along_x, sx * ox, 0.0).sum(2)
            fy = np.where(hit & ~along_x, sy * oy, 0.0).sum(2)
            return np.stack([fx, fy], -1) * gainv

        f_tan = overlap_push(lt, lhw, lhh, w["label_repulsion"]) + overlap_push(ot, ohw, ohh, w["object_repulsion"])
        # Leader crossings: push towards the own object's side of the other object.
        cross = crossing_matrix(lt, ot, pres)
        side = np.sign(ot[:, :, None, 0] - ot[:, None, :, 0])
        f_tan[..., 0] += (cross * side).sum(2) * w["crossing"][..., 0] / ld
        # Screen edges (tangent limits of the image).
        f = cam.focal
        lim = np.array([cam.aspect / f, 1.0 / f])
        over_hi = lt + np.stack([lhw, lhh], -1) - lim * 0.98
        over_lo = -lim * 0.98 - (lt - np.stack([lhw, lhh], -1))
        f_tan -= np.maximum(over_hi, 0.0) * w["edge"]
        f_tan += np.maximum(over_lo, 0.0) * w["edge"]
        # Screen (tangent) forces -> horizontal world displacement through the label's Jacobian.
        world = self._tangent_to_world(cam, lab3, f_tan)
        world -= w["anchor"] * view.offsets
        v_des = np.clip(w["gain"] * world / w["max_speed"], -1.0, 1.0) * w["max_speed"]
        s = w["smoothing"]
        v_des = s * prev_v_des + (1 - s) * v_des
        v_des = np.where(pres[..., None], v_des, 0.0)
        # The velocity the label will have after one decision of drag if nothing is done, and the
        # impulse that brings it to the desired velocity instead.
        decay = 1.0 / (1.0 + lay.drag * lay.physics_dt)
        coast = view.rel_vel * decay ** cfg.physics_steps_per_decision
        action = (v_des - coast) / cfg.move_unit
        action = np.where(np.abs(action) < w["deadband"], 0.0, action)
        return np.clip(action, -1.0, 1.0), v_des

    @staticmethod
    def _tangent_to_world(cam, lab3: np.ndarray, f_tan: np.ndarray, eps: float = 0.05) -> np.ndarray:
        """Horizontal world displacement [B, M, 2] that moves each label by ``f_tan`` in tangent space."""
        base = cam.to_camera(lab3)
        t0 = base[..., :2] / -base[..., 2:3]
        cols = []
        for axis in range(2):
            d = np.zeros(3)
            d[axis] = eps
            c = cam.to_camera(lab3 + d)
            cols.append((c[..., :2] / -c[..., 2:3] - t0) / eps)
        jac = np.stack(cols, -1)  # [B, M, 2 (tangent), 2 (world x, y)]
        det = jac[..., 0, 0] * jac[..., 1, 1] - jac[..., 0, 1] * jac[..., 1, 0]
        det = np.where(np.abs(det) < 1e-9, 1e-9, det)
        inv = np.stack([
            np.stack([jac[..., 1, 1], -jac[..., 0, 1]], -1),
            np.stack([-jac[..., 1, 0], jac[..., 0, 0]], -1),
        ], -2) / det[..., None, None]
        return (inv @ f_tan[..., None])[..., 0]


def weights_from_dict(d: dict) -> ForceWeights:
    names = {f.name for f in fields(ForceWeights)}
    return ForceWeights(**{k: v for k, v in d.items() if k in names})
