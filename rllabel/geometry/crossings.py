"""Leader-line crossings in screen space.

A leader line joins a label's panel centre to its object's centre. Projected to the screen, two lines
cross when their segments intersect strictly (touching endpoints or collinear overlap does not count, as
in the authors' code). Vectorised as orientation tests over all [B, N, N] pairs: N is at most a few
hundred, and the pairwise test is a handful of multiplications, cheaper than any spatial index.
"""

from __future__ import annotations

import numpy as np


def _orient_matrix(a: np.ndarray, d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """[B, N, N] orientation of point p_j relative to line i (through a_i, direction d_i).

    orient = d_i x (p_j - a_i) = d_i x p_j - d_i x a_i; the first term is a batched 2 x 2 matrix
    product, which is why this is several times faster than broadcasting every pair explicitly.
    """
    perp = np.stack([-d[..., 1], d[..., 0]], -1)  # d x q = perp . q
    return np.matmul(perp, np.swapaxes(p, -1, -2)) - (perp * a).sum(-1)[..., :, None]


def crossing_matrix(label_xy: np.ndarray, object_xy: np.ndarray, present: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """[B, N, N] bool: leader line i strictly crosses leader line j (symmetric, zero diagonal).

    Args:
        label_xy: [B, N, 2] screen (or tangent-space) position of each label's centre.
        object_xy: [B, N, 2] screen position of each object's centre.
        present: [B, N] bool.
        margin: how far (in the units of the positions) each end of one line must lie from the other line for
            a crossing to count. 0 (the metric and the reward, as the authors count): two lines that share an
            end, such as the lines of two objects at one position, are decided by the sign of a rounding
            residue. The crossing feature uses a small margin, so that such lines never cross whatever the
            rounding: the environment and the runtime then agree on it (``observations.CROSSING_MARGIN``).
    """
    d = object_xy - label_xy
    o_a = _orient_matrix(label_xy, d, label_xy)  # [b, i, j]: label end of j relative to line i
    o_b = _orient_matrix(label_xy, d, object_xy)  # object end of j relative to line i
    if margin > 0:  # orientations are |d_i| x the signed distance from line i: clear of it by the margin
        tol = margin * np.linalg.norm(d, axis=-1)[..., :, None]
        o_a = np.where(np.abs(o_a) > tol, o_a, 0.0)
        o_b = np.where(np.abs(o_b) > tol, o_b, 0.0)
    straddle = (o_a * o_b) < 0  # j's endpoints on opposite sides of line i
    cross = straddle & np.swapaxes(straddle, -1, -2)
    cross &= ~np.eye(cross.shape[-1], dtype=bool)  # a line never crosses itself (rounding can say so)
    return cross & present[:, :, None] & present[:, None, :]


def crossing_counts(label_xy: np.ndarray, object_xy: np.ndarray, present: np.ndarray) -> np.ndarray:
    """[B, N] number of other leader lines each label's leader line crosses."""
    return crossing_matrix(label_xy, object_xy, present).sum(-1)
