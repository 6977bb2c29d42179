"""Scenes resampled to the physics rate and packed into a fixed number of agent slots.

Why slots: students enter and leave, so a 15 s campus scene may contain 40 different people but never more
than ~20 at once. Packing objects whose presence intervals do not overlap into the same slot (greedy interval
colouring, with a one-row gap so the slot is seen empty in between) lets every scene of a batch share one
MuJoCo model padded to the largest *simultaneous* count, not the largest total.

A slot is only reused after it has stood empty for ``SLOT_GAP_ROWS`` rows (0.12 s at 25 Hz): longer than
one 0.1 s decision, so some decision boundary always sees it empty and resets its label before the next
object arrives (a label never inherits the previous occupant's offset).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from rllabel.data.trajectories import Trajectories
from rllabel.errors import RLLabelError
from rllabel.scene.sim import mocap_positions

SLOT_GAP_ROWS = 3


def pack_slots(traj: Trajectories) -> np.ndarray:
    """Slot of each object [N] such that objects sharing a slot are separated by ``SLOT_GAP_ROWS`` empty rows."""
    pres = traj.present
    first = np.argmax(pres, axis=0)
    last = pres.shape[0] - 1 - np.argmax(pres[::-1], axis=0)
    free_after: list[int] = []  # per slot: last row used
    slot = np.empty(traj.num_objects, np.int64)
    for obj in np.argsort(first, kind="stable"):
        for s, end in enumerate(free_after):
            if first[obj] > end + SLOT_GAP_ROWS:
                slot[obj] = s
                free_after[s] = last[obj]
                break
        else:
            slot[obj] = len(free_after)
            free_after.append(last[obj])
    # An object with gaps in its presence keeps its slot; the check above used its whole span.
    return slot


@dataclass
class SceneBank:
    """Physics-rate arrays of S scenes padded to ``num_slots`` agents and ``num_samples`` samples."""

    positions: np.ndarray
    """[S, K, M, 2] object ground position at physics sample k (time k * physics_dt)."""
    velocities: np.ndarray
    """[S, K, M, 2] object velocity (m/s) from the data."""
    present: np.ndarray
    """[S, K, M] bool."""
    occupant: np.ndarray
    """[S, K, M] index of the scene object in each slot (-1 = empty)."""
    num_decisions: np.ndarray
    """[S] decisions in each scene's episode."""
    scenes: list

    @functools.cached_property
    def mocap(self) -> np.ndarray:
        """[S, K, M, 3] the players' mocap positions (absent ones parked under the floor), built once: the
        world reads a decision's five samples from here instead of rebuilding them every step."""
        return mocap_positions(self.positions, self.present)

    @property
    def num_slots(self) -> int:
        return int(self.positions.shape[2])


def make_bank(scenes: list[Trajectories], physics_dt: float, steps_per_decision: int, steps_per_row: int,
              interpolate: bool, num_slots: int | None = None) -> SceneBank:
    """Resample every scene to physics samples and pack it into slots."""
    if not scenes:
        raise RLLabelError("no scenes to simulate")
    packed, lengths = [], []
    for sc in scenes:
        slots = pack_slots(sc)
        rows = sc.num_frames
        # The data row rate follows the scene's own dt: one row lasts dt/physics_dt physics steps
        # (2 for the 25 Hz data, as in the authors' code).
        per_row = steps_per_row if abs(sc.dt - steps_per_row * physics_dt) < 1e-9 else sc.dt / physics_dt
        decisions = int(np.floor((rows - 1) * per_row / steps_per_decision + 1e-9))
        if decisions < 1:
            raise RLLabelError(f"scene {sc.source or '?'} is too short for one decision ({sc.duration:.2f} s)")
        k = np.arange(decisions * steps_per_decision + 1)
        rowf = k / per_row
        if interpolate:
            r0 = np.minimum(np.floor(rowf).astype(int), rows - 1)
            r1 = np.minimum(r0 + 1, rows - 1)
            w = (rowf - r0)[:, None, None]
            pos = sc.positions[r0] * (1 - w) + sc.positions[r1] * w
            pres = sc.present[r0] & sc.present[r1]
        else:
            r0 = np.minimum(np.floor(rowf + 1e-9).astype(int), rows - 1)
            r1 = np.minimum(r0 + 1, rows - 1)
            pos, pres = sc.positions[r0], sc.present[r0]
        # Object velocity from the data: forward difference from the current row, backward where the
        # object is about to leave or the scene ends.
        rp = np.maximum(r0 - 1, 0)
        rn = np.minimum(r0 + 1, rows - 1)
        fwd_ok = (sc.present[r0] & sc.present[rn]) & (rn > r0)[:, None]
        bwd_ok = (sc.present[r0] & sc.present[rp]) & (rp < r0)[:, None]
        fwd = (sc.positions[rn] - sc.positions[r0]) / sc.dt
        bwd = (sc.positions[r0] - sc.positions[rp]) / sc.dt
        vel = np.where(fwd_ok[..., None], fwd, np.where(bwd_ok[..., None], bwd, 0.0))
        packed.append((slots, pos, vel, pres))
        lengths.append(decisions)
    m = max(int(p[0].max()) + 1 for p in packed)
    if num_slots is not None:
        if num_slots < m:
            raise RLLabelError(f"scenes need {m} agent slots but only {num_slots} were allowed")
        m = num_slots
    kmax = max(p[1].shape[0] for p in packed)
    s = len(scenes)
    positions = np.zeros((s, kmax, m, 2))
    velocities = np.zeros((s, kmax, m, 2))
    present = np.zeros((s, kmax, m), bool)
    occupant = np.full((s, kmax, m), -1, np.int64)
    for i, (slots, pos, vel, pres) in enumerate(packed):
        kk = pos.shape[0]
        for obj, sl in enumerate(slots):
            here = pres[:, obj]
            positions[i, :kk, sl][here] = pos[here, obj]
            velocities[i, :kk, sl][here] = vel[here, obj]
            present[i, :kk, sl] |= here
            occupant[i, :kk, sl][here] = obj
    return SceneBank(positions, velocities, present, occupant, np.array(lengths), list(scenes))
