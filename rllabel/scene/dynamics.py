"""The label dynamics of the MuJoCo environment in numpy: the speed-capped impulse and one physics step.

Both the MuJoCo simulation (``rllabel.scene.sim``, which takes its impulse force from here) and the
deployable runtime (``rllabel.runtime``, which steps labels with :func:`substep` instead of MuJoCo) use
these, so the module sits in the scene layer and needs numpy only: the runtime may import it without
loading MuJoCo or torch, and the scene never imports the runtime.

What ``rllabel.scene.sim.LabelPhysics`` does with MuJoCo, per label and per axis:

* a decision's action changes the label's velocity relative to its object by ``a * move_unit``, through a
  motor force on the decision's first physics step only; the per-axis speed cap is folded into that force
  (``target = clip(v + dv, -cap, cap)``, ``f = (target - v) * m / dt``);
* joint damping ``b = drag * m`` gives the drag. MuJoCo's Euler integrator treats damping implicitly:
  ``(m + dt b) qacc = f - b v``, ``v' = v + dt qacc``, then ``q' = q + dt v'`` (semi-implicit Euler: the
  position uses the new velocity);
* the label stays in a square of half side ``square_half`` around its object: the position is clipped and
  the velocity component that hit the edge is zeroed.

The environment clips after each 5-step MuJoCo rollout (and reports clipped positions at every step);
this module clips after every step. The two agree exactly: between impulses only the drag acts, so each
velocity component keeps its sign and decays, and a label that reaches an edge stays on it either way.
Clipping every step is what makes the dynamics independent of how app frames fall on decisions.
"""

from __future__ import annotations

import numpy as np

from rllabel.scene.layout import Layout


def impulse_force(rel_vel: np.ndarray, delta_v: np.ndarray, layout: Layout) -> np.ndarray:
    """Motor force [..., 2] that changes ``rel_vel`` by ``delta_v`` in one physics step, speed-capped."""
    target = np.clip(rel_vel + delta_v, -layout.speed_cap, layout.speed_cap)
    return (target - rel_vel) * layout.label_mass / layout.physics_dt


def substep(offsets: np.ndarray, rel_vel: np.ndarray, force: np.ndarray | None, layout: Layout):
    """One physics step of every label: (offsets, velocities) -> new (offsets, velocities), clamped."""
    h, m = layout.physics_dt, layout.label_mass
    b = layout.drag * m
    f = -b * rel_vel if force is None else force - b * rel_vel
    v = rel_vel + h * (f / (m + h * b))
    q = offsets + h * v
    half = layout.square_half
    at_edge = ((q >= half) & (v > 0)) | ((q <= -half) & (v < 0))
    return np.clip(q, -half, half), np.where(at_edge, 0.0, v)
