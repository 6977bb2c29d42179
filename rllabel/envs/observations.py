"""Ray-space observations of every label, vectorised over [batch, agents].

A point in ray space is (u, v, depth / depth_scale): its normalised screen position and its camera depth,
which keeps both what the viewer sees and how far away it is (paper, Sec. 4.1). Velocities and normals are
expressed in the camera frame. Per label:

* self (18 values): label ray position, label velocity, panel normal, own object position relative to
  the label, object velocity minus label velocity, object normal (heading);
* neighbours (K x 13): the K nearest other labels and objects by screen distance, each with a type flag
  (1 object, 0 label), position, velocity and normal relative to the label, and for labels the position of
  their leader line's object end relative to the label (zeros for objects);
* with ``ObservationConfig.overlap`` (rllabel's option, not the authors'), a 14th neighbour value: the share
  of the label's panel that the neighbour's screen rectangle overlaps, positive when the neighbour is nearer
  the camera (it covers the label) and negative when it is farther (the label covers it);
* with ``ObservationConfig.crossing`` (rllabel's option), one more: 1 when the neighbour is a label whose
  leader line crosses this label's on screen (the INT metric's test), else 0.

The self vector of the last ``frame_stack`` decisions is stacked by the caller.

Features come back as float32, the precision every policy reads them in: the geometry is computed in
float64, and the [B, N, K, 13] neighbour table (the largest array of a decision) is gathered and made
relative in float32, which halves its memory traffic and spares the TorchRL wrapper a float64 -> float32
copy of it every step.
"""

from __future__ import annotations

import importlib.util
from functools import lru_cache

import numpy as np

from rllabel.geometry.camera import Camera
from rllabel.geometry.crossings import crossing_matrix
from rllabel.geometry.occlusion import Projected, panel_frames

SELF_DIM = 18
NEIGHBOUR_DIM = 13
"""Neighbour features of the authors' layout; :func:`neighbour_dim` adds the optional overlap value."""
HEADING_MIN_SPEED = 0.05
"""Objects slower than this (m/s) have no heading: their normal is zero."""


KD_TREE_MIN_LABELS = 64
"""Scenes with more labels than this find neighbours with a k-d tree instead of the all-pairs distance matrix
(the quadratic cost dominated a placer frame from a few hundred objects on)."""


def neighbour_dim(overlap: bool = False, crossing: bool = False) -> int:
    """Values per neighbour: the authors' 13, and one more for each of the overlap and crossing features."""
    return NEIGHBOUR_DIM + (1 if overlap else 0) + (1 if crossing else 0)


def observed_neighbour_dim(observation) -> int:
    """Values per neighbour of an ``ObservationConfig``."""
    return neighbour_dim(observation.overlap, observation.crossing)


CROSSING_MARGIN = 1e-9
"""Tangent-space distance (about a nanometre per metre of depth) each end of a leader line must keep from
another line for the crossing feature to count a crossing: far below any real placement, far above the
rounding residue of lines that share an end, whose sign the environment and the runtime would decide apart."""


def _crossing(proj: Projected, present, order, mask) -> np.ndarray:
    """[B, N, K] 1.0 where neighbour k is a label whose leader line crosses the label's own, else 0.

    Why: leader crossings are the metric the learned policies lose to the force baseline on (docs/unseen.md).
    Whether two leader lines cross is a product of four orientation signs of the endpoints the neighbour
    features already hold, which the encoder otherwise has to learn; this is the INT metric's test, with a margin
    (:data:`CROSSING_MARGIN`) so that lines sharing an end never count.
    """
    b, n = present.shape
    cm = crossing_matrix(proj.label_tan, proj.object_tan, present, CROSSING_MARGIN)  # [B, N, N]
    cand = np.concatenate([cm, np.zeros_like(cm)], -1)  # candidates: labels, then objects (never crossed)
    rows = np.arange(b * n).reshape(b, n, 1) * (2 * n)
    return (np.take(cand.reshape(-1), (rows + order).ravel()).reshape(order.shape) & mask).astype(np.float32)


def screen_extents(layout) -> tuple[tuple[float, float], tuple[float, float, float]]:
    """What the overlap feature needs of the layout: panel and ray-collider half sizes (m)."""
    return (layout.panel_width / 2, layout.panel_height / 2), tuple(c / 2 for c in layout.collider_box)


def _tangent_box(centre: np.ndarray, axes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Tangent-space bounds (min, max) [..., 2] of the box ``centre`` +- each of ``axes`` (camera frame)."""
    corners = centre[..., None, :]
    for a in axes:
        corners = np.concatenate([corners + a[..., None, :], corners - a[..., None, :]], -2)
    tan = corners[..., :2] / np.maximum(-corners[..., 2:], 1e-6)
    return tan.min(-2), tan.max(-2)


def _overlap(cam: Camera, proj: Projected, order, mask, extents, panel_facing: str) -> np.ndarray:
    """Signed share [B, N, K] of each label's screen rectangle that each neighbour's rectangle overlaps.

    Why: a label covered by another label is most of what separates rllabel's trained policies from the
    authors' (docs/experiments.md). On screen, an overlap is a product of thresholds on relative positions
    scaled by both depths and by how the panels turn towards the camera, which the encoder otherwise has to
    learn from the raw features. Each rectangle is the tangent-space bounding box of the panel (turned as
    the rays see it: ``panel_frames``) or of the object's ray collider; the share is of the label's own
    rectangle, and the sign says which of the two is nearer the camera (+ it covers the label, - the label
    covers it).
    """
    b, n = proj.label_depth.shape
    (pw, ph), (cx, cy, cz) = extents
    c = proj.label_cam
    label_world = cam.pos[:, None, :] + np.matmul(c, np.swapaxes(cam.rot, -1, -2))
    right, up, _ = panel_frames(cam, label_world, panel_facing)
    right, up = np.matmul(right, cam.rot), np.matmul(up, cam.rot)  # world axes -> camera coordinates
    lab_lo, lab_hi = _tangent_box(c, [right * pw, up * ph])
    world_axes = [np.broadcast_to(cam.rot[:, None, k, :] * h, proj.object_cam.shape)
                  for k, h in enumerate((cx, cy, cz))]
    obj_lo, obj_hi = _tangent_box(proj.object_cam, world_axes)
    lo = np.concatenate([lab_lo, obj_lo], 1).reshape(-1, 2)  # candidates: labels, then objects
    hi = np.concatenate([lab_hi, obj_hi], 1).reshape(-1, 2)
    # Nearer = closer to the camera along the line of sight (panels turn to face the camera, so off-axis the
    # depth along the view direction can order two overlapping panels the wrong way round).
    dist_l = np.linalg.norm(c, axis=-1)
    dist = np.concatenate([dist_l, np.linalg.norm(proj.object_cam, axis=-1)], 1).reshape(-1)
    flat = (np.arange(b)[:, None, None] * (2 * n) + order).ravel()
    lo_j, hi_j = lo[flat].reshape(order.shape + (2,)), hi[flat].reshape(order.shape + (2,))
    lo_i, hi_i = lab_lo[:, :, None], lab_hi[:, :, None]
    side = np.clip(np.minimum(hi_i, hi_j) - np.maximum(lo_i, lo_j), 0.0, None)
    own = hi_i - lo_i
    share = side[..., 0] * side[..., 1] / np.maximum(own[..., 0] * own[..., 1], 1e-12)
    sign = np.where(dist[flat].reshape(order.shape) < dist_l[:, :, None], 1.0, -1.0)
    return np.where(mask, sign * share, 0.0).astype(np.float32)


def _nearest_dense(p_l, p_o, present, k, aspect):
    """The K nearest candidates of every label [B, N, K'] (in no particular order) and their validity."""
    b, n = present.shape
    du = p_l[:, None, :, 0] - p_l[:, :, None, 0]
    dv = p_l[:, None, :, 1] - p_l[:, :, None, 1]
    ou = p_o[:, None, :, 0] - p_l[:, :, None, 0]
    ov = p_o[:, None, :, 1] - p_l[:, :, None, 1]
    a2 = aspect ** 2
    dist = np.concatenate([a2 * du * du + dv * dv, a2 * ou * ou + ov * ov], -1)  # squared, [B, N, 2N]
    valid = np.concatenate([present, present], 1)[:, None, :] & present[:, :, None]
    eye = np.eye(n, dtype=bool)
    valid &= ~np.concatenate([eye, eye], 1)[None]
    dist = np.where(valid, dist, np.inf)
    if 2 * n > k:  # the K nearest in no particular order: the encoder is permutation invariant
        order = np.argpartition(dist, k - 1, axis=-1)[..., :k]
    else:
        order = np.argsort(dist, axis=-1)
    # The mask by one flat take (np.take_along_axis measured 3x slower for 256 NBA scenes).
    rows = np.arange(b * n).reshape(b, n, 1) * (2 * n)
    return order, np.take(valid.reshape(-1), (rows + order).ravel()).reshape(order.shape)


@lru_cache(maxsize=1)
def _have_scipy() -> bool:
    """Whether the k-d tree is available. scipy is optional for the torch-free runtime (``rllabel-runtime``
    needs numpy and onnxruntime only): without it a large scene takes the all-pairs search, which finds the
    same neighbours, only slower."""
    return importlib.util.find_spec("scipy") is not None


def _nearest_kd(p_l, p_o, present, k, aspect):
    """The same as :func:`_nearest_dense` for one scene, with a k-d tree over the present candidates."""
    from scipy.spatial import cKDTree

    n = present.shape[1]
    pts = np.concatenate([p_l[0, :, :2], p_o[0, :, :2]], 0) * np.array([aspect, 1.0])
    cand = np.flatnonzero(np.concatenate([present[0], present[0]]))
    order = np.zeros((1, n, k), np.int64)
    mask = np.zeros((1, n, k), bool)
    labels = np.flatnonzero(present[0])
    if cand.size == 0 or labels.size == 0:
        return order, mask
    q = min(k + 2, cand.size)  # the own label and the own object may be among the nearest
    _, idx = cKDTree(pts[cand]).query(pts[labels], k=q)
    found = cand[np.asarray(idx).reshape(labels.size, q)]
    own = (found == labels[:, None]) | (found == labels[:, None] + n)
    for r, j in enumerate(labels):
        keep = found[r][~own[r]][:k]
        order[0, j, :keep.size] = keep
        mask[0, j, :keep.size] = True
    return order, mask


def ray_points(cam: Camera, cam_xyz: np.ndarray, depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """Camera coordinates [..., 3] -> ray space (u, v, depth / depth_scale)."""
    uv = cam.tangent_to_uv(cam_xyz[..., :2] / depth[..., None])
    return np.concatenate([uv, (depth / depth_scale)[..., None]], -1)


def build_observation(cam: Camera, proj: Projected, label_vel: np.ndarray, object_vel: np.ndarray,
                      present: np.ndarray, num_neighbours: int, depth_scale: float, velocity_scale: float,
                      panel_facing: str = "camera", overlap_extents=None, crossing: bool = False):
    """Self features [B, N, 18] and neighbour features [B, N, K, 13] (float32), and neighbour mask [B, N, K].

    Args:
        label_vel, object_vel: [B, N, 3] world velocities (m/s).
        present: [B, N] bool; absent agents get zero features and no neighbours, and are never neighbours.
        overlap_extents: :func:`screen_extents` of the layout to append the overlap value (14 per
            neighbour); None for the authors' 13.
        crossing: append the crossing value (after the overlap value where both are on).
    """
    b, n = present.shape
    rot = cam.rot
    p_l = ray_points(cam, proj.label_cam, proj.label_depth, depth_scale)
    p_o = ray_points(cam, proj.object_cam, proj.object_depth, depth_scale)
    v_l = np.matmul(label_vel, rot) / velocity_scale
    v_o = np.matmul(object_vel, rot) / velocity_scale
    if panel_facing == "screen":
        n_l = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (b, n, 3))  # parallel to the image plane
    else:  # the panel normal points at the camera: in camera coordinates, towards the origin
        n_l = -proj.label_cam / np.linalg.norm(proj.label_cam, axis=-1, keepdims=True)
    speed = np.linalg.norm(object_vel[..., :2], axis=-1, keepdims=True)
    heading = np.where(speed > HEADING_MIN_SPEED, object_vel / np.maximum(speed, 1e-9), 0.0)
    n_o = np.matmul(heading, rot)
    self_feat = np.concatenate([p_l, v_l, n_l, p_o - p_l, v_o - v_l, n_o], -1, dtype=np.float32)
    self_feat *= present[..., None]

    # Candidates: other labels (0..N-1) then other objects (N..2N-1), by screen distance in pixel-like units.
    k = num_neighbours
    if b == 1 and n > KD_TREE_MIN_LABELS and _have_scipy():  # one large scene (a placer): k-d tree, ~N log N
        order, mask = _nearest_kd(p_l, p_o, present, k, cam.aspect)
    else:
        order, mask = _nearest_dense(p_l, p_o, present, k, cam.aspect)
    kk = order.shape[-1]
    # One table of absolute candidate features, gathered once, then made relative to the label:
    # [is_object, position, velocity, normal, leader end].
    zeros3 = np.zeros_like(p_l)
    cand = np.concatenate([
        np.concatenate([np.zeros((b, n, 1)), p_l, v_l, n_l, p_o], -1),
        np.concatenate([np.ones((b, n, 1)), p_o, v_o, n_o, zeros3], -1),
    ], 1, dtype=np.float32)  # [B, 2N, 13]
    # One flat take instead of broadcast fancy indexing (measured 4-6x faster for a batch of 512 NBA scenes).
    flat = (np.arange(b)[:, None, None] * (2 * n) + order).ravel()
    neigh = np.take(cand.reshape(b * 2 * n, NEIGHBOUR_DIM), flat, axis=0).reshape(order.shape + (NEIGHBOUR_DIM,))
    # What each candidate is made relative to, by the label and the candidate's type (0 label, 1 object): a
    # label's leader end is relative to this label, an object has none (zeros). Gathered the same way, so
    # that the subtraction runs over two contiguous arrays of the same shape (broadcasting a [13] row over K
    # and masking the leader columns cost 2-3x more: the inner loops are only 3-13 values long).
    rel = np.zeros((b, n, 2, NEIGHBOUR_DIM), np.float32)
    rel[..., 1:4] = p_l[:, :, None]
    rel[..., 4:7] = v_l[:, :, None]
    rel[:, :, 0, 10:13] = p_l
    by_type = (np.arange(b * n).reshape(b, n, 1) * 2 + (order >= n)).ravel()
    neigh -= np.take(rel.reshape(b * n * 2, NEIGHBOUR_DIM), by_type, axis=0).reshape(neigh.shape)
    neigh[~mask] = 0.0  # empty slots (assignment: cheaper than multiplying by the mask)
    if overlap_extents is not None:
        neigh = np.concatenate([neigh, _overlap(cam, proj, order, mask, overlap_extents, panel_facing)[..., None]], -1)
    if crossing:
        neigh = np.concatenate([neigh, _crossing(proj, present, order, mask)[..., None]], -1)
    if kk < k:  # fewer candidates than slots: pad
        neigh = np.concatenate([neigh, np.zeros((b, n, k - kk, neigh.shape[-1]), np.float32)], 2)
        mask = np.concatenate([mask, np.zeros((b, n, k - kk), bool)], 2)
    return self_feat, neigh, mask
