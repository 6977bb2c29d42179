"""The paper's metrics and rllabel's extra ones, computed from a recorded rollout.

Definitions: every physics step is a sample; only label-frames whose object is present count.

* ``OCC``: distinct other labels and objects first hit by the label's 3 x 3 grid of rays (own object not
  counted), mean over label-frames; ``OCC_labels`` / ``OCC_objects`` count only labels / only objects;
  ``OCC_own`` counts the own object too (the authors' code as written).
* ``OCC_union``: the authors' logged aggregation (``PlayerGroup.SaveMetricToJson``): per frame, the union
  of the ids occluded by any label (own object counted, as their ray filter does), divided by the labels
  present; an object hidden by two labels counts once.
* ``INT``: other leader lines strictly crossed by the label's leader line, mean over label-frames.
* ``DIST_m``: label path length minus its object's path length, per label per scene (metres, physics-step
  sampling); ``DIST_pct`` = sum of extra paths / sum of object paths x 100.
* ``occluded_area``: fraction of the panel's screen area hidden by panels or object boxes in front of it
  (an 8 x 8 sample grid on the panel, lines of sight towards the camera).
* ``jitter``: mean magnitude of the label's screen-space acceleration relative to its object's screen
  position (pixels / s^2 at 1920 x 1080). Relative, because the objects' own motion (each 25 Hz data row
  held for two physics steps) would otherwise swamp what the placement method does.
* ``leader_length``: mean screen length of the leader line (pixels).
* ``offscreen``: fraction of label-frames whose panel is not entirely on screen.
* ``readable``: fraction of label-frames inside a run of at least ``READABLE_SECONDS`` during which the
  label is unoccluded (``occluded_area`` below 2 %) and nearly still relative to its object (relative
  speed below ``STILL_SPEED`` m/s), i.e. a viewer has time to read it.

All functions take arrays shaped [T, M, ...] for one scene, and a single camera.
"""

from __future__ import annotations

import numpy as np

from rllabel.geometry.camera import Camera
from rllabel.geometry.crossings import crossing_counts, crossing_matrix
from rllabel.geometry.occlusion import DEFAULT_GRID, SceneState, distinct_count, first_hits, project_state
from rllabel.scene.layout import Layout

METRICS = ("OCC", "OCC_labels", "OCC_objects", "OCC_own", "OCC_union", "INT", "DIST_m", "DIST_pct", "occluded_area",
           "jitter", "leader_length", "offscreen", "readable")
DIST_WEIGHT = 0.01
"""Weight of DIST (m) in the one objective every selection uses: OCC + INT + 0.01 DIST_m."""


def objective(occ: float, inter: float, dist_m: float) -> float:
    """OCC + INT + 0.01 DIST_m (lower is better): how force settings, checkpoints and configurations are chosen."""
    return occ + inter + DIST_WEIGHT * dist_m


READABLE_SECONDS = 0.5
STILL_SPEED = 0.25
AREA_GRID = 8
UNOCCLUDED_AREA = 0.02


def path_steps(label_xy: np.ndarray, object_xy: np.ndarray, present: np.ndarray, axis: int = 0):
    """Per-sample step lengths of each label and of its object along ``axis`` (the DIST metric's paths).

    A step counts only where the label's object is present at both of its samples, so a label that leaves
    and re-enters is not charged for the jump. DIST's extra path of a label is the sum of its label steps
    minus the sum of its object steps; the metric, the in-loop quick metrics and the reward's
    ``label_path_penalty`` all take their steps from here so that they price exactly the same path.

    Args:
        label_xy, object_xy: [..., T, ..., 2] ground positions, ``axis`` indexing the samples.
        present: the same shape without the last axis.

    Returns:
        (label steps, object steps), each shaped like ``present`` with ``axis`` one shorter; 0 where not counted.
    """
    axis = axis % present.ndim  # a position axis counted from the end would miss the trailing (x, y) axis
    n = present.shape[axis]
    both = np.take(present, np.arange(1, n), axis) & np.take(present, np.arange(n - 1), axis)
    lab = np.linalg.norm(np.diff(label_xy, axis=axis), axis=-1) * both
    obj = np.linalg.norm(np.diff(object_xy, axis=axis), axis=-1) * both
    return lab, obj


def _chunks(n: int, size: int):
    for s in range(0, n, size):
        yield slice(s, min(n, s + size))


def occluded_area(cam1: Camera, state: SceneState, layout: Layout, grid: int = AREA_GRID) -> np.ndarray:
    """[T, M] fraction of each panel's samples hidden by another panel or an object box in front of it."""
    t, m = state.present.shape
    cam = cam1.take(np.zeros(t, int))
    proj = project_state(cam, state, layout)
    g = (np.arange(grid) + 0.5) / grid - 0.5
    gx, gy = np.meshgrid(g * layout.panel_width, g * layout.panel_height, indexing="xy")
    off = np.stack([gx.ravel(), gy.ravel()], -1)  # [G, 2]
    d = proj.label_depth
    pts_tan = (proj.label_cam[:, :, None, :2] + off[None, None]) / d[..., None, None]  # [T, M, G, 2]
    half = np.array([layout.panel_width, layout.panel_height]) / 2
    lo = (proj.label_cam[..., :2] - half) / d[..., None]
    hi = (proj.label_cam[..., :2] + half) / d[..., None]
    hidden = np.zeros(pts_tan.shape[:3], bool)
    pres = state.present
    for j in range(m):  # panels in front (smaller depth) covering the sample's line of sight
        front = pres[:, j, None] & (d[:, j, None] < d) & pres
        front[:, j] = False
        inside = ((pts_tan >= lo[:, None, None, j]) & (pts_tan <= hi[:, None, None, j])).all(-1)
        hidden |= inside & front[..., None]
    # Object boxes between the camera and the sample point: slab test on the segment camera -> point.
    box_half = np.array(layout.object_box) / 2
    centre = np.concatenate([state.object_pos, np.full((t, m, 1), layout.object_box[2] / 2)], -1)
    blo, bhi = centre - box_half, centre + box_half
    right, up = cam1.rot[0, :, 0], cam1.rot[0, :, 1]
    pts_w = state.label_pos[:, :, None, :] + off[..., :1] * right + off[..., 1:] * up  # [T, M, G, 3]
    direc = pts_w - cam1.pos[0]
    direc = np.where(np.abs(direc) < 1e-12, 1e-12, direc)
    inv = 1.0 / direc
    for j in range(m):
        t1 = (blo[:, None, None, j] - cam1.pos[0]) * inv
        t2 = (bhi[:, None, None, j] - cam1.pos[0]) * inv
        near, far = np.minimum(t1, t2), np.maximum(t1, t2)
        tmin = near.max(-1)
        tmax = far.min(-1)
        hit = (tmax >= np.maximum(tmin, 0.0)) & (tmin < 1.0)
        hidden |= hit & pres[:, j, None, None] & pres[..., None]
    return hidden.mean(-1) * pres


def union_count(first_hit: np.ndarray, present: np.ndarray, num_targets: int) -> np.ndarray:
    """[T] distinct targets hit by the rays of any present label in each frame (first_hit [T, M, R])."""
    t = first_hit.shape[0]
    hit = np.where(present[..., None], first_hit, -1).reshape(t, -1)
    seen = np.zeros((t, num_targets + 1), bool)
    seen[np.arange(t)[:, None], np.where(hit >= 0, hit, num_targets)] = True
    return seen[:, :num_targets].sum(-1)


def _runs_at_least(ok: np.ndarray, length: int) -> np.ndarray:
    """[T, M] bool: the sample lies in a run of ``ok`` at least ``length`` samples long (per column)."""
    t, m = ok.shape
    out = np.zeros_like(ok)
    for j in range(m):
        col = np.concatenate([[0], ok[:, j].astype(np.int8), [0]])
        starts = np.nonzero(np.diff(col) == 1)[0]
        ends = np.nonzero(np.diff(col) == -1)[0]
        for s, e in zip(starts, ends):
            if e - s >= length:
                out[s:e, j] = True
    return out


def scene_metrics(cam1: Camera, object_pos: np.ndarray, present: np.ndarray, offsets: np.ndarray,
                  rel_vel: np.ndarray, layout: Layout, dt: float, grid=DEFAULT_GRID, chunk: int = 256) -> dict:
    """Every metric of one recorded scene, plus the sums needed to pool scenes (``_label_frames`` etc.).

    Args:
        cam1: a single camera (batch 1).
        object_pos, offsets, rel_vel: [T, M, 2]; present: [T, M] bool; sampled every physics step.
    """
    t, m, _ = object_pos.shape
    label_pos = np.concatenate([object_pos + offsets, np.full((t, m, 1), layout.label_height)], -1)
    occ = np.zeros((t, m)); occ_l = np.zeros((t, m)); occ_o = np.zeros((t, m)); occ_own = np.zeros((t, m))
    union = np.zeros(t)
    cross = np.zeros((t, m))
    label_px = np.zeros((t, m, 2)); object_px = np.zeros((t, m, 2)); offscreen = np.zeros((t, m), bool)
    area = np.zeros((t, m))
    for sl in _chunks(t, chunk):
        n = sl.stop - sl.start
        cam = cam1.take(np.zeros(n, int))
        st = SceneState(label_pos[sl], object_pos[sl], present[sl])
        proj = project_state(cam, st, layout)
        hits, hits_own = first_hits(cam, st, layout, proj, grid=grid, with_own=True)
        occ[sl] = distinct_count(hits)
        occ_l[sl] = distinct_count(hits, 0, m)
        occ_o[sl] = distinct_count(hits, m)
        occ_own[sl] = distinct_count(hits_own)
        union[sl] = union_count(hits_own, st.present, 2 * m)
        cross[sl] = crossing_counts(proj.label_tan, proj.object_tan, st.present)
        label_px[sl] = cam.uv_to_pixels(cam.tangent_to_uv(proj.label_tan))
        object_px[sl] = cam.uv_to_pixels(cam.tangent_to_uv(proj.object_tan))
        half = np.array([layout.panel_width, layout.panel_height]) / 2
        corner_lo = cam.tangent_to_uv((proj.label_cam[..., :2] - half) / proj.label_depth[..., None])
        corner_hi = cam.tangent_to_uv((proj.label_cam[..., :2] + half) / proj.label_depth[..., None])
        offscreen[sl] = (corner_lo < 0).any(-1) | (corner_hi > 1).any(-1)
        area[sl] = occluded_area(cam1, st, layout)
    pres = present
    frames = int(pres.sum())
    # Paths: consecutive present samples of the same label.
    lab_step, obj_step = path_steps(label_pos[..., :2], object_pos, pres)
    ever = pres.any(0)
    extra = (lab_step.sum(0) - obj_step.sum(0))[ever]
    # Jitter: screen acceleration where the label is present at t-1, t, t+1.
    three = pres[2:] & pres[1:-1] & pres[:-2]
    rel_px = label_px - object_px
    acc = np.linalg.norm(rel_px[2:] - 2 * rel_px[1:-1] + rel_px[:-2], axis=-1) / dt ** 2
    leader = np.linalg.norm(label_px - object_px, axis=-1)
    still = np.linalg.norm(rel_vel, axis=-1) < STILL_SPEED
    ok = pres & (area < UNOCCLUDED_AREA) & still
    readable = _runs_at_least(ok, int(round(READABLE_SECONDS / dt)))
    mean = lambda x: float((x * pres).sum() / max(frames, 1))
    out = {
        "OCC": mean(occ), "OCC_labels": mean(occ_l), "OCC_objects": mean(occ_o), "OCC_own": mean(occ_own),
        "OCC_union": float(union.sum() / max(frames, 1)),
        "INT": mean(cross),
        "DIST_m": float(extra.mean()) if extra.size else 0.0,
        "DIST_pct": float(100 * extra.sum() / max(obj_step.sum(), 1e-9)),
        "occluded_area": mean(area),
        "jitter": float((acc * three).sum() / max(three.sum(), 1)),
        "leader_length": mean(leader),
        "offscreen": mean(offscreen),
        "readable": mean(readable),
        # Sums for pooling scenes (mean over all label-frames / labels of a split).
        "_label_frames": frames, "_labels": int(ever.sum()), "_extra_m": float(extra.sum()),
        "_object_path_m": float(obj_step.sum()), "_jitter_frames": int(three.sum()),
    }
    return out


def pool(per_scene: list[dict]) -> dict:
    """Aggregate scene metrics: frame-weighted means for per-frame metrics, label means for DIST."""
    frames = np.array([s["_label_frames"] for s in per_scene], float)
    out = {}
    for key in ("OCC", "OCC_labels", "OCC_objects", "OCC_own", "OCC_union", "INT", "occluded_area", "leader_length",
                "offscreen", "readable"):
        if all(key in s for s in per_scene):  # records written before a metric existed lack it
            out[key] = float((np.array([s[key] for s in per_scene]) * frames).sum() / max(frames.sum(), 1))
    jf = np.array([s["_jitter_frames"] for s in per_scene], float)
    out["jitter"] = float((np.array([s["jitter"] for s in per_scene]) * jf).sum() / max(jf.sum(), 1))
    labels = sum(s["_labels"] for s in per_scene)
    out["DIST_m"] = float(sum(s["_extra_m"] for s in per_scene) / max(labels, 1))
    out["DIST_pct"] = float(100 * sum(s["_extra_m"] for s in per_scene) / max(sum(s["_object_path_m"] for s in per_scene), 1e-9))
    for key in METRICS:
        if all(key in s for s in per_scene):
            out[f"{key}_ci95"] = t_interval([s[key] for s in per_scene])
    return out


def t_interval(values, level: float = 0.95) -> list[float]:
    """Two-sided Student-t confidence interval of the mean over scenes."""
    from scipy import stats

    v = np.asarray(values, float)
    if v.size < 2:
        return [float(v.mean()) if v.size else 0.0] * 2
    mean, sem = v.mean(), v.std(ddof=1) / np.sqrt(v.size)
    h = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * sem)
    return [float(mean - h), float(mean + h)]


def frame_events(cam1: Camera, object_pos: np.ndarray, present: np.ndarray, offsets: np.ndarray,
                 layout: Layout, grid=DEFAULT_GRID, chunk: int = 256) -> dict:
    """What happens in each frame of one recorded scene, for showing it (the viewer) rather than averaging it.

    Uses the same rays and leader lines as :func:`scene_metrics`, so a highlighted occlusion is exactly one
    the OCC metric counts.

    Returns:
        ``hits`` [T, M, 2M] bool: label i's rays first hit target j (0..M-1 labels, M..2M-1 objects; own
        object never counted); ``occ`` [T, M] the OCC count (distinct targets); ``crossing`` [T, M, M] bool
        leader line i crosses leader line j; ``int`` [T, M] crossings per label.
    """
    t, m, _ = object_pos.shape
    label_pos = np.concatenate([object_pos + offsets, np.full((t, m, 1), layout.label_height)], -1)
    hits = np.zeros((t, m, 2 * m), bool)
    crossing = np.zeros((t, m, m), bool)
    for sl in _chunks(t, chunk):
        cam = cam1.take(np.zeros(sl.stop - sl.start, int))
        st = SceneState(label_pos[sl], object_pos[sl], present[sl])
        proj = project_state(cam, st, layout)
        first = first_hits(cam, st, layout, proj, grid=grid)
        for r in range(first.shape[-1]):
            ok = first[..., r] >= 0
            tt, ii = np.nonzero(ok)
            hits[sl.start + tt, ii, first[tt, ii, r]] = True
        crossing[sl] = crossing_matrix(proj.label_tan, proj.object_tan, st.present)
    hits &= present[..., None]
    return {"hits": hits, "occ": hits.sum(-1), "crossing": crossing, "int": crossing.sum(-1)}
