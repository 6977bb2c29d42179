"""Offscreen MuJoCo renders of recorded rollouts for the report: frames, clips and pixel-accurate occlusion.

A rollout (``rollouts/<method>/<scene>.npz``, written by :func:`rllabel.evaluation.harness.save_rollout`) is
replayed pose by pose: players' mocap bodies at ``object_pos`` (absent ones parked under the floor), label
slide joints at ``offsets``, ``mj_forward``, then :func:`~rllabel.scene.build.face_panels` turns every panel
towards the camera exactly as the metric geometry does, and the viewer's camera is set to the recorded one.

Two models are compiled for the renders, both private copies (the cached model that the environment uses is never
touched): a *picture* model with multi-sampling and thicker leader lines (the physical 1.5 cm tendon is under a
pixel wide at 960 x 540), and a *segmentation* model without multi-sampling, because a resolved multi-sample buffer
blends the id colours at geom edges.

Pixel-accurate occlusion, per label and frame (see :func:`pixel_occlusion`):

* ``hidden``: fraction of the label's panel hidden from the viewer = 1 - visible panel pixels / pixels of its
  projected quadrilateral (clipped to the screen), with the drawn player boxes and the other panels as occluders.
  Its ray-cast counterpart is the harness's ``occluded_area`` (8 x 8 lines of sight).
* ``occ``: the number of distinct other panels and other players' ray colliders that the label hides (at least
  ``min_pixels`` of each), from a render without that label: what appears where the panel was. Its ray-cast
  counterpart is the harness's ``OCC`` (3 x 3 rays, first hit, own object not counted).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen by default (only effective before mujoco's first import)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from rllabel.geometry.camera import Camera
from rllabel.geometry.occlusion import SceneState, distinct_count, first_hits, panel_frames
from rllabel.scene import names
from rllabel.scene.build import PARKED_Z, TEAM_MATERIALS, build_spec, face_panels, index_model
from rllabel.scene.layout import Layout

LEADER_WIDTH = 0.04
"""Leader-line radius (m) in pictures only, so that lines stay visible at modest resolutions."""
OCCLUDING_RGBA = (0.86, 0.12, 0.12, 0.9)
"""A panel whose occlusion rays hit another label or player (the viewer's red)."""
CROSSING_RGBA = (0.86, 0.12, 0.12, 1.0)
"""A leader line that crosses another one."""
_GEOM = int(mujoco.mjtObj.mjOBJ_GEOM)


def load_rollout(path) -> dict:
    """A rollout npz as a plain dict of arrays."""
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def team_materials(teams) -> tuple | None:
    """Dataset team names -> the scene builder's 'home' / 'away' (first two distinct teams, in order)."""
    if not teams:
        return None
    order = [t for t in dict.fromkeys(teams) if t]
    lookup = {t: ("home", "away")[k] for k, t in enumerate(order[:2])}
    return tuple(lookup.get(t) for t in teams)


@dataclass
class Timer:
    """Wall time of each kind of render, for the report's ms/frame."""

    seconds: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)

    def add(self, key: str, dt: float, n: int = 1) -> None:
        self.seconds[key] = self.seconds.get(key, 0.0) + dt
        self.counts[key] = self.counts.get(key, 0) + n

    def ms_per_frame(self) -> dict:
        return {k: 1000 * self.seconds[k] / max(self.counts[k], 1) for k in self.seconds}


class RolloutRenderer:
    """Renders frames of one kind of scene (court / campus, N slots) from the recorded camera."""

    def __init__(self, kind: str, num_objects: int, layout: Layout, teams=None, segmentation: bool = False):
        spec = build_spec(kind, num_objects, layout, team_materials(teams))
        self.model = spec.compile()
        self.layout = layout
        if segmentation:
            self.model.vis.quality.offsamples = 0
            # Opaque everything: MuJoCo draws translucent geoms (panels, colliders) in a later pass without
            # depth writes, which would make the id of whatever is drawn last win instead of the nearest.
            self.model.mat_rgba[:, 3] = 1.0
            self.model.geom_rgba[:, 3] = 1.0
        else:
            self.model.tendon_width[:] = LEADER_WIDTH
        self.index = index_model(self.model, num_objects)
        self.leader_tendons = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_TENDON, names.leader_line(i))
                                        for i in range(num_objects)])
        self.data = mujoco.MjData(self.model)
        self.num_objects = num_objects
        self._renderers: dict = {}
        self.timer = Timer()

    def set_teams(self, teams, num: int | None = None) -> None:
        """Colour the player boxes by team (dataset team names; the first two distinct ones get the two colours)."""
        mats = team_materials(teams) or ()
        lookup = {k: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_MATERIAL, v) for k, v in TEAM_MATERIALS.items()}
        for i, g in enumerate(self.index.boxes):
            self.model.geom_matid[g] = lookup.get(mats[i] if i < len(mats) else None, lookup[None])

    def renderer(self, width: int, height: int) -> mujoco.Renderer:
        key = (width, height)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(self.model, height=height, width=width)
        return self._renderers[key]

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def pose(self, rollout: dict, t: int) -> None:
        """Put the scene in the state of physics step ``t`` of ``rollout`` (and point the camera)."""
        n = self.num_objects
        obj = np.nan_to_num(np.asarray(rollout["object_pos"][t], float))
        pres = np.asarray(rollout["present"][t], bool)
        off = np.asarray(rollout["offsets"][t], float)
        mocap = np.zeros((n, 3))
        mocap[:, :2] = np.where(pres[:, None], obj, 0.0)
        mocap[:, 2] = np.where(pres, 0.0, PARKED_Z)
        d, idx = self.data, self.index
        d.mocap_pos[idx.mocap] = mocap
        d.qpos[idx.qpos_adr[:, 0]] = off[:, 0]
        d.qpos[idx.qpos_adr[:, 1]] = off[:, 1]
        d.qvel[:] = 0
        cam_rot = np.asarray(rollout["cam_rot"], float)
        self.model.cam_pos[idx.camera] = rollout["cam_pos"]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(cam_rot).reshape(-1))
        self.model.cam_quat[idx.camera] = quat
        mujoco.mj_forward(self.model, d)
        face_panels(d, idx, np.asarray(rollout["cam_pos"], float), self.layout.panel_facing, cam_rot)

    def picture(self, rollout: dict, t: int, width: int, height: int, highlight: bool = False,
                grid=None) -> np.ndarray:
        """RGB frame [H, W, 3] uint8: floor, players, label panels and leader lines.

        ``highlight`` colours, as the viewer does, the panels that occlude or are occluded (the harness's rays,
        ``grid``) and the leader lines that cross another one red, so a still shows what the metrics count.
        """
        t0 = time.perf_counter()
        self.pose(rollout, t)
        restore = self._highlight(rollout, t, grid) if highlight else None
        r = self.renderer(width, height)
        r.update_scene(self.data, camera=self.index.camera)
        img = r.render().copy()
        if restore is not None:
            restore()
        self.timer.add(f"picture {width}x{height}", time.perf_counter() - t0)
        return img

    def _highlight(self, rollout: dict, t: int, grid):
        """Recolour occluding panels and crossing leader lines of step ``t``; returns the undo."""
        from rllabel.geometry.crossings import crossing_counts
        from rllabel.geometry.occlusion import DEFAULT_GRID, project_state

        _, cam, state = frame_state(rollout, [t], self.layout)
        state = SceneState(state.label_pos, np.nan_to_num(state.object_pos), state.present)
        proj = project_state(cam, state, self.layout)
        pres = state.present[0]
        occluding = distinct_count(first_hits(cam, state, self.layout, proj, grid=tuple(grid or DEFAULT_GRID)))[0] > 0
        crossing = crossing_counts(proj.label_tan, proj.object_tan, state.present)[0] > 0
        m, panels, tendons = self.model, self.index.panels, self.leader_tendons
        saved = (m.geom_matid[panels].copy(), m.geom_rgba[panels].copy(), m.tendon_matid[tendons].copy(),
                 m.tendon_rgba[tendons].copy())
        for i in np.flatnonzero(occluding & pres):
            m.geom_matid[panels[i]] = -1
            m.geom_rgba[panels[i]] = OCCLUDING_RGBA
        for i in np.flatnonzero(crossing & pres):
            m.tendon_matid[tendons[i]] = -1
            m.tendon_rgba[tendons[i]] = CROSSING_RGBA

        def undo():
            m.geom_matid[panels], m.geom_rgba[panels], m.tendon_matid[tendons], m.tendon_rgba[tendons] = saved

        return undo

    def _segment(self, r, option) -> np.ndarray:
        r.update_scene(self.data, camera=self.index.camera, scene_option=option)
        seg = r.render()
        return np.where(seg[..., 1] == _GEOM, seg[..., 0], -1)

    def pixel_occlusion(self, rollout: dict, t: int, width: int, height: int, min_pixels: int = 3) -> dict:
        """Pixel-accurate occlusion of every label at physics step ``t`` (see the module docstring).

        Returns ``{"hidden": [N] float (NaN where absent or not on screen), "occ": [N] float (NaN where absent)}``.
        """
        t0 = time.perf_counter()
        self.pose(rollout, t)
        idx = self.index
        pres = np.asarray(rollout["present"][t], bool)
        r = self.renderer(width, height)
        r.enable_segmentation_rendering()
        try:
            # 1. What hides each panel: drawn boxes and panels, no leader lines.
            opt = mujoco.MjvOption()
            opt.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = 0
            opt.geomgroup[:] = 0
            opt.geomgroup[names.GROUP_PLAYER] = opt.geomgroup[names.GROUP_PANEL] = 1
            seg = self._segment(r, opt)
            quads, boxes = self._projected(rollout, width, height)
            expected = np.array([_clipped_area(q, width, height) for q in quads])
            visible = np.array([(seg == g).sum() for g in idx.panels], float)
            ok = pres & (expected >= 20.0)
            hidden = np.where(ok, 1.0 - np.minimum(visible / np.maximum(expected, 1e-9), 1.0), np.nan)
            # 2. What each panel hides: panels and ray colliders (the metric's targets), one render per label
            #    whose panel overlaps a target on screen, with that label moved away.
            opt.geomgroup[names.GROUP_PLAYER] = 0
            opt.geomgroup[names.GROUP_COLLIDER] = 1
            full = self._segment(r, opt)
            occ = np.where(pres, 0.0, np.nan)
            lo = np.concatenate([quads.min(1), boxes.min(1)])  # [2N, 2]: panels then colliders
            hi = np.concatenate([quads.max(1), boxes.max(1)])
            target_pres = np.concatenate([pres, pres])
            target_geom = np.concatenate([idx.panels, idx.colliders])
            for i in np.nonzero(pres)[0]:
                cand = (lo[:, 0] <= hi[i, 0]) & (lo[i, 0] <= hi[:, 0]) & (lo[:, 1] <= hi[i, 1]) & (lo[i, 1] <= hi[:, 1])
                cand &= target_pres
                cand[i] = cand[self.num_objects + i] = False  # itself and its own object
                mine = full == idx.panels[i]
                if not cand.any() or not mine.any():
                    continue
                keep = self.data.geom_xpos[idx.panels[i]].copy()
                self.data.geom_xpos[idx.panels[i]] = (0.0, 0.0, PARKED_Z)
                behind = self._segment(r, opt)[mine]
                self.data.geom_xpos[idx.panels[i]] = keep
                ids, counts = np.unique(behind, return_counts=True)
                hit = set(ids[counts >= min_pixels].tolist())
                occ[i] = float(sum(1 for g in target_geom[cand] if int(g) in hit))
        finally:
            r.disable_segmentation_rendering()
        self.timer.add(f"segmentation {width}x{height}", time.perf_counter() - t0)
        return {"hidden": hidden, "occ": occ}

    def _projected(self, rollout: dict, width: int, height: int):
        """Pixel corners of every panel [N, 4, 2] (in order around it) and ray collider [N, 8, 2]."""
        lay = self.layout
        cam = Camera(np.asarray(rollout["cam_pos"], float)[None], np.asarray(rollout["cam_rot"], float)[None],
                     width=width, height=height)
        centre = self.data.geom_xpos[self.index.panels][None]
        right, up, _ = panel_frames(cam, centre, lay.panel_facing)
        hw, hh = lay.panel_width / 2, lay.panel_height / 2
        signs = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
        corners = np.stack([centre + sx * hw * right + sy * hh * up for sx, sy in signs], 2)  # [1, N, 4, 3]
        uv, _ = cam.project(corners)
        quads = cam.uv_to_pixels(uv)[0]
        half = np.array(lay.collider_box) / 2
        bsigns = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
        bc = self.data.geom_xpos[self.index.colliders]
        buv, _ = cam.project((bc[:, None, :] + bsigns * half)[None])
        return quads, cam.uv_to_pixels(buv)[0]


def _clipped_area(poly: np.ndarray, width: int, height: int) -> float:
    """Area (px^2) of a convex polygon [K, 2] clipped to the screen rectangle (Sutherland-Hodgman)."""
    pts = [tuple(p) for p in poly]
    for axis, bound, keep_less in ((0, 0.0, False), (0, float(width), True), (1, 0.0, False), (1, float(height), True)):
        out = []
        for k in range(len(pts)):
            a, b = pts[k - 1], pts[k]
            ina = (a[axis] <= bound) if keep_less else (a[axis] >= bound)
            inb = (b[axis] <= bound) if keep_less else (b[axis] >= bound)
            if inb:
                if not ina:
                    out.append(_cut(a, b, axis, bound))
                out.append(b)
            elif ina:
                out.append(_cut(a, b, axis, bound))
        pts = out
        if not pts:
            return 0.0
    p = np.array(pts)
    return float(0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], 1)) - np.dot(p[:, 1], np.roll(p[:, 0], 1))))


def _cut(a, b, axis, bound):
    s = (bound - a[axis]) / (b[axis] - a[axis])
    return (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))


def frame_state(rollout: dict, steps, layout: Layout) -> tuple[Camera, Camera, SceneState]:
    """The recorded camera (once, and once per step) and the metric geometry's scene state of ``steps``."""
    steps = np.asarray(steps, int)
    obj = np.asarray(rollout["object_pos"][steps], float)
    pres = np.asarray(rollout["present"][steps], bool)
    label = np.concatenate([obj + rollout["offsets"][steps], np.full(pres.shape + (1,), layout.label_height)], -1)
    cam1 = Camera(np.asarray(rollout["cam_pos"], float)[None], np.asarray(rollout["cam_rot"], float)[None])
    return cam1, cam1.take(np.zeros(len(steps), int)), SceneState(label, obj, pres)


def ray_occlusion(rollout: dict, steps, layout: Layout, grid) -> dict:
    """The harness's ray-cast per-label numbers on the given physics steps: ``occ`` (OCC) and ``area``
    (occluded_area), each [F, N], NaN where the label is absent."""
    from rllabel.geometry.metrics import occluded_area

    cam1, cam, state = frame_state(rollout, steps, layout)
    occ = distinct_count(first_hits(cam, state, layout, grid=tuple(grid))).astype(float)
    area = occluded_area(cam1, state, layout)
    return {"occ": np.where(state.present, occ, np.nan), "area": np.where(state.present, area, np.nan)}


def save_gif(frames, path, fps: float = 10.0) -> None:
    """An animated GIF (looping) from RGB frames, with one shared adaptive palette for a stable picture."""
    from PIL import Image

    imgs = [Image.fromarray(f) for f in frames]
    palette = imgs[len(imgs) // 2].quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    quant = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in imgs]
    quant[0].save(path, save_all=True, append_images=quant[1:], duration=int(round(1000 / fps)), loop=0)


def save_jpeg(frame, path, quality: int = 85) -> None:
    from PIL import Image

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(frame).save(path, quality=quality)
