"""The 9-ray occlusion test, vectorised over [batch, labels].

From a 3 x 3 grid of points on each label's panel, a ray leaves in the direction (point - camera): it is
the line of sight through that point, continued behind the panel. The first label panel or object ray
collider it hits is what the label hides there.

Panels face the camera: by default each one turns towards the camera's position (Unity's ``LookAt``, as
in the authors' metric code: its normal points at the camera, its right edge stays horizontal); the
``screen`` option makes them parallel to the image plane instead. Every ray projects to a single screen
point, so a 2D bounding-box overlap test in tangent space (x/depth, y/depth) prunes almost all (label,
target) pairs; the exact tests (ray-rectangle for panels, slab test for the axis-aligned object
colliders) then run only on the surviving candidates.

Target ids in the returned ``first_hit`` arrays: 0..N-1 are labels, N..2N-1 are objects, -1 is nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rllabel.geometry.camera import Camera
from rllabel.scene.layout import Layout

DEFAULT_GRID = (-0.5, 0.0, 0.5)
"""Ray grid as fractions of the panel's width and height: the corners, edge midpoints and centre."""


@dataclass
class SceneState:
    """Where everything is at one sample time, batched: the input of every geometry function."""

    label_pos: np.ndarray
    """[B, N, 3] world position of each label panel's centre."""
    object_pos: np.ndarray
    """[B, N, 2] ground position of each object."""
    present: np.ndarray
    """[B, N] bool: object (and so its label) is in the scene."""


def panel_frames(cam: Camera, label_pos: np.ndarray, facing: str = "camera"):
    """World axes (right, up, normal) [B, N, 3] of every panel.

    ``camera``: the normal points from the panel to the camera and the right axis is horizontal (Unity's
    ``LookAt`` with world up). ``screen``: the camera's own right, up and back axes.
    """
    if facing == "screen":
        shape = label_pos.shape
        return tuple(np.broadcast_to(cam.rot[:, None, :, k], shape) for k in range(3))
    v = cam.pos[:, None, :] - label_pos
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    inv = 1.0 / np.sqrt(vx * vx + vy * vy + vz * vz)
    nx, ny, nz = vx * inv, vy * inv, vz * inv
    inv_h = 1.0 / np.maximum(np.sqrt(nx * nx + ny * ny), 1e-12)
    rx, ry = -ny * inv_h, nx * inv_h  # right = z x normal, normalised (horizontal)
    # up = normal x right
    up = np.stack([-nz * ry, nz * rx, nx * ry - ny * rx], -1)
    return np.stack([rx, ry, np.zeros_like(rx)], -1), up, np.stack([nx, ny, nz], -1)


@dataclass
class Projected:
    """Camera-space quantities computed once per sample and shared by occlusion, crossings and observations."""

    label_cam: np.ndarray
    """[B, N, 3] panel centres in camera coordinates (right, up, back)."""
    label_depth: np.ndarray
    """[B, N]"""
    label_tan: np.ndarray
    """[B, N, 2] tangent-space centre (x/depth, y/depth)."""
    object_cam: np.ndarray
    """[B, N, 3] object centres (at collider height) in camera coordinates."""
    object_depth: np.ndarray
    object_tan: np.ndarray


def project_state(cam: Camera, state: SceneState, layout: Layout) -> Projected:
    """Project labels and object centres once; all later geometry reuses the result."""
    obj3 = np.concatenate([state.object_pos, np.full(state.object_pos.shape[:-1] + (1,), layout.collider_center_z)], -1)
    both = cam.to_camera(np.concatenate([state.label_pos, obj3], axis=1))
    depth = np.maximum(-both[..., 2], 1e-6)
    tan = both[..., :2] / depth[..., None]
    n = state.label_pos.shape[1]
    return Projected(both[:, :n], depth[:, :n], tan[:, :n], both[:, n:], depth[:, n:], tan[:, n:])


def _box_corners(state: SceneState, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """World min and max corners [B, N, 3] of each object's ray collider."""
    half = np.array(layout.collider_box) / 2
    centre = np.concatenate(
        [state.object_pos, np.full(state.object_pos.shape[:-1] + (1,), layout.collider_center_z)], -1
    )
    return centre - half, centre + half


def _box_tangent_bounds(proj: Projected, layout: Layout):
    """Conservative tangent-space bounds [B, N, 2] (min, max) and max depth [B, N] of the ray colliders.

    Uses the collider's bounding sphere around its centre: a few operations instead of projecting eight
    corners, and only the broad phase depends on it (the exact slab test follows).
    """
    r = 0.5 * float(np.linalg.norm(layout.collider_box))
    d = proj.object_depth
    near = np.maximum(d - r, 1e-3)
    # A sphere of radius r at depth d subtends at most r / (d - r) in tangent units around its centre's
    # tangent position scaled for the depth change; pad by the centre's own tangent drift as well.
    t = proj.object_tan
    pad = r * (1.0 + np.maximum(np.abs(t[..., 0]), np.abs(t[..., 1]))) / near
    return proj.object_tan - pad[..., None], proj.object_tan + pad[..., None], d + r


def _nonzero(mask: np.ndarray):
    """``np.nonzero`` of a 2D or 3D bool array via one ``flatnonzero`` (several times faster in numpy)."""
    flat = np.flatnonzero(mask)
    if mask.ndim == 2:
        return np.divmod(flat, mask.shape[1])
    ij, k = np.divmod(flat, mask.shape[2])
    i, j = np.divmod(ij, mask.shape[1])
    return i, j, k


def first_hits(
    cam: Camera,
    state: SceneState,
    layout: Layout,
    proj: Projected | None = None,
    grid: tuple[float, ...] = DEFAULT_GRID,
    with_own: bool = False,
    own_any: bool = False,
):
    """First target hit by each of each label's grid rays.

    Returns ``first_hit`` [B, N, G*G] (own object never counted) and, when ``with_own`` is set, a second
    array in which each label's own object is a target too (the authors' code as written). With
    ``own_any``, the second array is instead [B, N] bool: some ray of the label hits its own object (all
    the reward needs, since a label covers something, its own object included, iff ``first_hit`` has a hit
    or this is set; much cheaper than resolving every ray twice).
    """
    proj = project_state(cam, state, layout) if proj is None else proj
    b, n = state.present.shape
    g = np.asarray(grid, float)
    gx, gy = np.meshgrid(g * layout.panel_width, g * layout.panel_height, indexing="xy")
    off = np.stack([gx.ravel(), gy.ravel()], -1)  # [R, 2] offsets along the panel's right/up
    nr = off.shape[0]
    hw, hh = layout.panel_width / 2, layout.panel_height / 2
    present = state.present
    right, up, normal = panel_frames(cam, state.label_pos, layout.panel_facing)

    # Broad phase in tangent space: each panel (and so its rays) lies within its bounding sphere.
    d_l = proj.label_depth
    rho = float(np.hypot(hw, hh))
    near = np.maximum(d_l - rho, 1e-3)
    tl = proj.label_tan
    pad = (rho * (1.0 + np.maximum(np.abs(tl[..., 0]), np.abs(tl[..., 1]))) / near)[..., None]
    pan_lo, pan_hi = proj.label_tan - pad, proj.label_tan + pad
    ray_lo, ray_hi = pan_lo, pan_hi
    lo, hi = _box_corners(state, layout)
    box_lo, box_hi, box_dmax = _box_tangent_bounds(proj, layout)

    def overlap(tlo, thi):
        return (
            (ray_lo[:, :, None, 0] <= thi[:, None, :, 0]) & (tlo[:, None, :, 0] <= ray_hi[:, :, None, 0])
            & (ray_lo[:, :, None, 1] <= thi[:, None, :, 1]) & (tlo[:, None, :, 1] <= ray_hi[:, :, None, 1])
        )

    both = present[:, :, None] & present[:, None, :]
    eye = np.eye(n, dtype=bool)[None]
    cand_lab = overlap(pan_lo, pan_hi) & both & ~eye & (d_l[:, None, :] + rho > d_l[:, :, None] - rho)
    cand_obj = overlap(box_lo, box_hi) & both & (box_dmax[:, None, :] > d_l[:, :, None] - rho)
    if not (with_own or own_any):
        cand_obj &= ~eye

    # Rays are written from the camera: the ray of label i through grid offset (ox, oy) is cam + s * D with
    # D = (c_i - cam) + ox * right_i + oy * up_i, its origin at s = 1. All directions are built once with
    # one matrix product, then gathered per candidate pair; dot products with a target's axes are again
    # batched matrix products, never sums over short axes (slow in numpy).
    rel_c = state.label_pos - cam.pos[:, None, :]  # [B, N, 3]
    basis = np.stack([rel_c, right, up], axis=-2)  # [B, N, 3, 3]: rows c_i - cam, right_i, up_i
    coeff = np.concatenate([np.ones((nr, 1)), off], 1)  # [R, 3]
    rays = coeff @ basis  # [B, N, R, 3]: D of every ray

    ids, params, flat = [], [], []
    # Panels: intersect the line of sight with panel j's plane beyond the ray's origin, then test the rectangle.
    bb, ii, jj = _nonzero(cand_lab)
    if bb.size:
        axes = np.stack([normal[bb, jj], right[bb, jj], up[bb, jj]], axis=-1)  # [K, 3, 3] columns n, r, u
        proj_d = rays[bb, ii] @ axes  # [K, R, 3]: D . n, D . r, D . u
        proj_c = (rel_c[bb, jj][:, None, :] @ axes)[:, 0]  # [K, 3]: (c_j - cam) . n, . r, . u
        dn = proj_d[..., 0]
        s_hit = proj_c[:, :1] / np.where(np.abs(dn) < 1e-12, 1e-12, dn)
        lx = s_hit * proj_d[..., 1] - proj_c[:, 1:2]
        ly = s_hit * proj_d[..., 2] - proj_c[:, 2:3]
        inside = (s_hit > 1.0 + 1e-9) & (np.abs(lx) <= hw) & (np.abs(ly) <= hh)
        kk, rr = _nonzero(inside)
        ids.append(jj[kk]); params.append(s_hit[kk, rr] - 1.0); flat.append((bb[kk] * n + ii[kk]) * nr + rr)
    # Object colliders: slab test of the ray beyond its origin (s >= 1) against the axis-aligned box.
    bb, ii, jj = _nonzero(cand_obj)
    if bb.size:
        d = rays[bb, ii]  # [K, R, 3]
        d = np.where(np.abs(d) < 1e-12, 1e-12, d)
        inv = 1.0 / d
        c = cam.pos[bb][:, None, :]
        s1 = (lo[bb, jj][:, None, :] - c) * inv
        s2 = (hi[bb, jj][:, None, :] - c) * inv
        near, far = np.minimum(s1, s2), np.maximum(s1, s2)
        enter = np.maximum(np.maximum(near[..., 0], near[..., 1]), near[..., 2])
        leave = np.minimum(np.minimum(far[..., 0], far[..., 1]), far[..., 2])
        hit = leave >= np.maximum(enter, 1.0)
        kk, rr = _nonzero(hit)
        ids.append(n + jj[kk]); params.append(np.maximum(enter[kk, rr], 1.0) - 1.0)
        flat.append((bb[kk] * n + ii[kk]) * nr + rr)

    size = b * n * nr
    if not ids:
        empty = np.full((b, n, nr), -1, np.int64)
        if own_any:
            return empty, np.zeros((b, n), bool)
        return (empty, empty.copy()) if with_own else empty
    ids, params, flat = np.concatenate(ids), np.concatenate(params), np.concatenate(flat)

    def resolve(keep):
        out = np.full(size, -1, np.int64)
        f, p, t = flat[keep], params[keep], ids[keep]
        order = np.lexsort((p, f))
        f, t = f[order], t[order]
        first = np.ones(f.size, bool)
        first[1:] = f[1:] != f[:-1]
        out[f[first]] = t[first]
        return out.reshape(b, n, nr)

    src = (flat // nr) % n
    not_own = ids != (n + src)
    hits = resolve(not_own)
    if own_any:
        covers_own = np.zeros(b * n, bool)
        covers_own[flat[~not_own] // nr] = True
        return hits, covers_own.reshape(b, n)
    if with_own:
        return hits, resolve(np.ones_like(not_own))
    return hits


def distinct_count(first_hit: np.ndarray, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """Number of distinct target ids in [lo, hi) hit by each label's rays: [B, N] int."""
    hi = np.iinfo(np.int64).max if hi is None else hi
    h = np.where((first_hit >= lo) & (first_hit < hi), first_hit, -1)
    s = np.sort(h, axis=-1)
    new = np.ones_like(s, bool)
    new[..., 1:] = s[..., 1:] != s[..., :-1]
    return (new & (s >= 0)).sum(-1)


def covered_by_others(first_hit: np.ndarray, num_labels: int) -> np.ndarray:
    """[B, N] bool: some other label's ray hits this label first (it is behind another label)."""
    b = first_hit.shape[0]
    hits = first_hit.reshape(b, -1)
    flat = np.flatnonzero((hits >= 0) & (hits < num_labels))
    out = np.zeros(b * num_labels, bool)
    out[(flat // hits.shape[1]) * num_labels + hits.ravel()[flat]] = True
    return out.reshape(b, num_labels)
