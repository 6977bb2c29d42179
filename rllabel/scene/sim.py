"""Batched MuJoCo stepping of many labelled scenes at once.

All scenes of a batch share one compiled model (padded to the largest object count). Each decision, one
call to ``mujoco.rollout`` advances every scene by the decision's physics steps on a thread pool, with the
labels' motor forces and the players' mocap positions given as open-loop controls. The per-step label
offsets come back in the rollout's state array, so metrics can be sampled at every physics step without
a Python loop over steps or scenes.

Label dynamics: a decision's action changes the label's velocity relative to its object by
``a * move_unit`` through a motor force on the decision's first physics step; joint damping gives the drag;
the per-axis speed cap is folded into that force (drag only slows a label between impulses, so capping the
velocity the impulse produces caps it at every step); the square is the joints' range, and after each
rollout positions are clamped to it and the velocity component that hit the edge is zeroed.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco import rollout

from rllabel.scene.dynamics import impulse_force
from rllabel.scene.build import PARKED_Z, build_scene
from rllabel.scene.layout import Layout

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
CONTROL_SPEC = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS


class LabelPhysics:
    """MuJoCo state of ``num_envs`` scenes with ``num_objects`` (padded) players and labels each."""

    def __init__(self, kind: str, num_objects: int, num_envs: int, layout: Layout = Layout(), nthread: int | None = None):
        self.layout = layout
        self.model, self.index = build_scene(kind, num_objects, layout)
        self.num_envs, self.num_objects = num_envs, num_objects
        self.nthread = max(1, min(nthread or os.cpu_count() or 1, num_envs))
        self.datas = [mujoco.MjData(self.model) for _ in range(self.nthread)]
        self.nstate = mujoco.mj_stateSize(self.model, STATE_SPEC)
        self._qpos_slice = self._state_slice(mujoco.mjtState.mjSTATE_QPOS)
        self._qvel_slice = self._state_slice(mujoco.mjtState.mjSTATE_QVEL)
        data = self.datas[0]
        mujoco.mj_resetData(self.model, data)
        init = np.empty(self.nstate)
        mujoco.mj_getState(self.model, data, init, STATE_SPEC)
        self.state = np.tile(init, (num_envs, 1))
        # Mocap positions are controls, not part of the FULLPHYSICS state that rollout carries.
        self.mocap = np.tile(mocap_positions(np.zeros((num_objects, 2)), np.zeros(num_objects, bool)), (num_envs, 1, 1))
        idx = self.index
        # Label i's joints are created consecutively (x then y), so qpos/qvel/ctrl index as [2i, 2i+1].
        assert (idx.qpos_adr.ravel() == np.arange(2 * num_objects)).all()
        assert (idx.actuators.ravel() == np.arange(2 * num_objects)).all()
        assert (idx.mocap == np.arange(num_objects)).all()

    def _state_slice(self, component) -> slice:
        """Where ``component`` sits inside a FULLPHYSICS state vector."""
        start = 0
        for bit in (1 << k for k in range(16)):
            if not (STATE_SPEC & bit):
                continue
            size = mujoco.mj_stateSize(self.model, bit)
            if bit == int(component):
                return slice(start, start + size)
            start += size
        raise KeyError(component)

    # --- state access ---------------------------------------------------------------------------------
    @property
    def offsets(self) -> np.ndarray:
        """[B, N, 2] label offsets from the point above each object (joint positions)."""
        return self.state[:, self._qpos_slice].reshape(self.num_envs, self.num_objects, 2)

    @property
    def velocities(self) -> np.ndarray:
        """[B, N, 2] label velocities relative to their objects (joint velocities)."""
        return self.state[:, self._qvel_slice].reshape(self.num_envs, self.num_objects, 2)

    def set_labels(self, env_ids, offsets: np.ndarray | None = None, velocities: np.ndarray | None = None, mask=None):
        """Overwrite label offsets/velocities of some environments (reset, appearing objects, force-published)."""
        q = self.state[:, self._qpos_slice].reshape(self.num_envs, self.num_objects, 2)
        v = self.state[:, self._qvel_slice].reshape(self.num_envs, self.num_objects, 2)
        sel = (env_ids,) if mask is None else (env_ids, mask)
        q[sel] = 0.0 if offsets is None else offsets
        v[sel] = 0.0 if velocities is None else velocities
        self.state[:, self._qpos_slice] = q.reshape(self.num_envs, -1)
        self.state[:, self._qvel_slice] = v.reshape(self.num_envs, -1)

    def set_mocap(self, env_ids, object_pos: np.ndarray, present: np.ndarray):
        """Place players (absent ones parked under the floor) without stepping, e.g. after a reset."""
        self.mocap[env_ids] = mocap_positions(object_pos, present)

    # --- stepping -------------------------------------------------------------------------------------
    def impulse_force(self, delta_v: np.ndarray) -> np.ndarray:
        """Motor force [B, N, 2] that changes relative velocity by ``delta_v`` in one step, speed-capped."""
        return impulse_force(self.velocities, delta_v, self.layout)

    def step(self, force: np.ndarray, mocap: np.ndarray, square_half: float | None = None):
        """Advance every scene by ``mocap.shape[1]`` physics steps.

        Args:
            force: [B, S, N, 2] motor force per physics step (zeros except the decision's first step).
            mocap: [B, S, N, 3] player positions during each physics step.
            square_half: the square to clamp to, if not the layout's (the published Force baseline
                uses its own 2.6 m square).

        Returns:
            offsets [B, S, N, 2] and relative velocities [B, S, N, 2] after each physics step, clamped
            to the label's square.
        """
        b, s, n, _ = mocap.shape
        control = np.concatenate([force.reshape(b, s, 2 * n), mocap.reshape(b, s, 3 * n)], axis=-1)
        states, _ = rollout.rollout(
            self.model, self.datas, self.state, control, control_spec=CONTROL_SPEC,
            persistent_pool=True,
        )
        q = states[..., self._qpos_slice].reshape(b, s, n, 2)
        v = states[..., self._qvel_slice].reshape(b, s, n, 2)
        half = self.layout.square_half if square_half is None else square_half
        at_edge = ((q >= half) & (v > 0)) | ((q <= -half) & (v < 0))
        q = np.clip(q, -half, half)
        v = np.where(at_edge, 0.0, v)
        final = states[:, -1].copy()
        final[:, self._qpos_slice] = q[:, -1].reshape(b, -1)
        final[:, self._qvel_slice] = v[:, -1].reshape(b, -1)
        self.state = final
        self.mocap = mocap[:, -1].copy()
        return q, v

    def data_for(self, env: int) -> mujoco.MjData:
        """A fresh MjData holding environment ``env``'s current state, forward-computed (for rays, renders)."""
        data = mujoco.MjData(self.model)
        mujoco.mj_setState(self.model, data, self.state[env], STATE_SPEC)
        data.mocap_pos[:] = self.mocap[env]
        mujoco.mj_forward(self.model, data)
        return data


def mocap_positions(object_pos: np.ndarray, present: np.ndarray) -> np.ndarray:
    """Ground positions [..., N, 2] -> mocap positions [..., N, 3]; absent objects parked under the floor."""
    z = np.where(present, 0.0, PARKED_Z)[..., None]
    xy = np.where(present[..., None], object_pos, 0.0)
    return np.concatenate([xy, z], axis=-1)
