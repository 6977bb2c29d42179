"""The label-placement simulation in numpy: scenes, MuJoCo physics, geometry, rewards, observations.

This is the whole task without torch. The TorchRL environment (``label_env.py``) is a thin wrapper that
converts its arrays to tensordicts; baselines, the evaluation harness and the viewer drive it directly.
Each decision does one batched MuJoCo rollout and one batched geometry pass over all its physics samples.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import fields

import numpy as np

from rllabel.envs.config import LabelEnvConfig
from rllabel.envs.observations import SELF_DIM, build_observation, screen_extents
from rllabel.envs.residual import residual_base
from rllabel.envs.scene_bank import SceneBank
from rllabel.envs.types import Observation, Samples, SceneView, StepResult
from rllabel.geometry.camera import Camera, head_rotation
from rllabel.geometry.crossings import crossing_counts
from rllabel.geometry.metrics import path_steps
from rllabel.geometry.occlusion import SceneState, covered_by_others, first_hits, project_state
from rllabel.scene.sim import LabelPhysics, mocap_positions


class LabelWorld:
    """``num_envs`` scenes played in lockstep, each from its own recorded scene."""

    def __init__(self, bank: SceneBank, kind: str, config: LabelEnvConfig, num_envs: int, seed: int = 0,
                 nthread: int | None = None):
        self.bank, self.config, self.kind = bank, config, kind
        self.num_envs, self.num_slots = num_envs, bank.num_slots
        self.physics = LabelPhysics(kind, self.num_slots, num_envs, config.layout, nthread=nthread)
        self.rng = np.random.default_rng(seed)
        b, m = num_envs, self.num_slots
        self.scene_of = np.zeros(b, np.int64)
        self.k = np.zeros(b, np.int64)
        self.decision = np.zeros(b, np.int64)
        self.camera = Camera.default(b, distance=config.view_distance)
        self.rank = np.tile(np.arange(m), (b, 1))
        self.history = np.zeros((b, m, config.observation.frame_stack, SELF_DIM), np.float32)
        self.obs: Observation | None = None
        self.last: Samples | None = None
        self.force = None
        if config.residual_force:  # the base policy is injected (rllabel.baselines registers it): see residual.py
            self.force = residual_base(config)
            self.force_v_des = np.zeros((b, m, 2))
            self.force_action = np.zeros((b, m, 2))
        self._num_controlled = config.num_controlled
        self.profile: dict | None = None
        """Set to a dict to accumulate where a decision's wall time goes (``rllabel bench env``): seconds of
        MuJoCo stepping, geometry (and, as thread time, its rays and crossings), observation and the whole step."""
        # numpy releases the GIL inside its array loops, so the geometry of separate environments runs
        # in parallel threads (measured 2.3x on the 2-core machine for the occlusion rays).
        self.nthread = max(1, min(nthread or os.cpu_count() or 1, num_envs))
        self._pool = ThreadPoolExecutor(self.nthread) if self.nthread > 1 else None

    def _parallel(self, fn, *arrays):
        """Apply ``fn`` to env-chunks of ``arrays`` (leading axis B) in threads; concatenate the results."""
        b = self.num_envs
        if self._pool is None or b < 2 * self.nthread:
            return fn(np.arange(b), *arrays)
        chunks = np.array_split(np.arange(b), self.nthread)
        # Contiguous chunks: each thread reads views of the arrays (a slice), not fancy-indexed copies.
        futures = [self._pool.submit(fn, idx, *(a[idx[0]:idx[-1] + 1] for a in arrays)) for idx in chunks]
        parts = [f.result() for f in futures]
        if isinstance(parts[0], tuple):
            return tuple(np.concatenate(p, axis=0) for p in zip(*parts))
        return np.concatenate(parts, axis=0)

    # --- configuration that changes during training ------------------------------------------------------
    @property
    def num_controlled(self) -> int | None:
        return self._num_controlled

    @num_controlled.setter
    def num_controlled(self, value: int | None) -> None:
        """Curriculum: the number of labels the policy controls per scene (None = all)."""
        self._num_controlled = value

    def seed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    # --- helpers ---------------------------------------------------------------------------------------
    def _at(self, env_ids, ks):
        """Object positions, velocities, presence and occupant of ``env_ids`` at samples ``ks``."""
        s = self.scene_of[env_ids]
        bank = self.bank
        idx = (s[:, None], ks) if np.ndim(ks) == 2 else (s, ks)
        return bank.positions[idx], bank.velocities[idx], bank.present[idx], bank.occupant[idx]

    @property
    def own_dim(self) -> int:
        """Length of each label's own observation vector (the stacked self vectors, + the force proposal)."""
        return self.config.observation.frame_stack * SELF_DIM + (2 if self.force is not None else 0)

    def controlled_mask(self, present: np.ndarray) -> np.ndarray:
        n = self._num_controlled
        return present if n is None else present & (self.rank < n)

    def copy_from(self, src: "LabelWorld", src_ids: np.ndarray) -> None:
        """Make every environment j of this world an exact copy of ``src``'s environment ``src_ids[j]``
        (same scenes and configuration; used to branch the simulation and replay alternatives)."""
        for name in ("scene_of", "k", "decision", "rank", "history"):
            getattr(self, name)[:] = getattr(src, name)[src_ids]
        self.camera.pos[:] = src.camera.pos[src_ids]
        self.camera.rot[:] = src.camera.rot[src_ids]
        self.physics.state[:] = src.physics.state[src_ids]
        self.physics.mocap[:] = src.physics.mocap[src_ids]
        if src.force is not None:
            self.force_v_des[:] = src.force_v_des[src_ids]
            self.force_action[:] = src.force_action[src_ids]
        self.num_controlled = src.num_controlled
        self.obs = Observation(**{f.name: (None if getattr(src.obs, f.name) is None else getattr(src.obs, f.name)[src_ids])
                                  for f in fields(Observation)})

    # --- episode control -------------------------------------------------------------------------------
    def reset(self, env_ids=None, scene_ids=None, pool=None) -> Observation:
        """Start new episodes in ``env_ids`` (all by default) on ``scene_ids`` or random scenes of ``pool``."""
        env_ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids)
        if env_ids.size == 0:
            return self.obs
        cfg = self.config
        if scene_ids is None:
            pool = np.arange(len(self.bank.scenes)) if pool is None else np.asarray(pool)
            scene_ids = self.rng.choice(pool, size=env_ids.size)
        self.scene_of[env_ids] = scene_ids
        self.k[env_ids] = 0
        self.decision[env_ids] = 0
        yaw = self.rng.uniform(*cfg.yaw_range, size=env_ids.size) if cfg.yaw_range[0] != cfg.yaw_range[1] else np.full(env_ids.size, cfg.yaw_range[0])
        pitch = self.rng.uniform(*cfg.pitch_range, size=env_ids.size) if cfg.pitch_range[0] != cfg.pitch_range[1] else np.full(env_ids.size, cfg.pitch_range[0])
        self.camera.rot[env_ids] = head_rotation(yaw, pitch)
        self.rank[env_ids] = np.argsort(self.rng.random((env_ids.size, self.num_slots)), axis=1).argsort(axis=1)
        pos, vel, pres, _ = self._at(env_ids, self.k[env_ids])
        start = None
        if cfg.initial_offset > 0:  # exploring starts (training only)
            start = self.rng.uniform(-1.0, 1.0, (env_ids.size, self.num_slots, 2)) * cfg.initial_offset * cfg.layout.square_half
        self.physics.set_labels(env_ids, start)
        self.physics.set_mocap(env_ids, pos, pres)
        return self._observe(fresh=env_ids, advance=False)

    def _observe(self, fresh=None, advance: bool = True) -> Observation:
        """Observation of all environments at their current sample.

        ``advance`` pushes the new self vector into every environment's frame stack (a decision passed);
        ``fresh`` env ids (after a reset) or [B, M] slots (an object appeared) restart their stack from it.
        """
        cfg = self.config
        b = np.arange(self.num_envs)
        pos, vel, pres, _ = self._at(b, self.k)
        offsets, rel = self.physics.offsets, self.physics.velocities
        lay = cfg.layout
        oc = cfg.observation
        extents = screen_extents(lay) if oc.overlap else None

        def observe(env_ids, pos, vel, pres, offsets, rel):
            cam = self.camera.take(env_ids)
            if oc.frame == "aim":  # the policy's camera: the eye's, level towards the aim point (ObservationConfig.frame)
                cam = cam.aimed_at(oc.aim_point)
            label_pos = np.concatenate([pos + offsets, np.full(pos.shape[:-1] + (1,), lay.label_height)], -1)
            proj = project_state(cam, SceneState(label_pos, pos, pres), lay)
            vel3 = np.concatenate([vel, np.zeros(vel.shape[:-1] + (1,))], -1)
            lvel3 = vel3 + np.concatenate([rel, np.zeros(rel.shape[:-1] + (1,))], -1)
            return build_observation(cam, proj, lvel3, vel3, pres, oc.num_neighbours, oc.depth_scale,
                                     oc.velocity_scale, lay.panel_facing, extents, oc.crossing)

        self_feat, neigh, nmask = self._parallel(observe, pos, vel, pres, offsets, rel)
        if advance:
            self.history[:, :, 1:] = self.history[:, :, :-1]
            self.history[:, :, 0] = self_feat
        if fresh is not None:
            fresh = np.asarray(fresh)
            if fresh.dtype == bool:  # [B, M] slots whose object just appeared
                self.history[fresh] = self_feat[fresh][:, None, :]
            else:  # env ids that were reset
                self.history[fresh] = self_feat[fresh][:, :, None, :]
        own = self.history.reshape(self.num_envs, self.num_slots, -1)
        if self.force is not None:
            own = np.concatenate([own, self._force_proposal(fresh, advance)], -1, dtype=np.float32)
        self.obs = Observation(own.copy(), neigh, nmask, self.controlled_mask(pres), pres)
        return self.obs

    def _force_proposal(self, fresh, advance: bool) -> np.ndarray:
        """The tuned force baseline's action for every label now (residual variant only).

        Its smoothing state advances once per decision (``advance``); environments just reset start from
        a zero state and the others keep theirs.
        """
        if fresh is not None and np.asarray(fresh).dtype != bool:
            self.force_v_des[np.asarray(fresh)] = 0.0
        action, v_des = self.force.propose(self.view(), self.force_v_des)
        if advance:
            self.force_v_des, self.force_action = v_des, action
        elif fresh is not None and np.asarray(fresh).dtype != bool:
            ids = np.asarray(fresh)
            self.force_v_des[ids], self.force_action[ids] = v_des[ids], action[ids]
        return self.force_action

    # --- one decision ----------------------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> StepResult:
        """Apply one decision's actions [B, M, 2] in [-1, 1] and advance every scene by one decision."""
        prof = self.profile
        t_step = time.perf_counter() if prof is not None else 0.0
        cfg = self.config
        b_all = np.arange(self.num_envs)
        nsub = cfg.physics_steps_per_decision
        controlled = self.obs.agent_mask
        a = np.clip(np.asarray(actions, float), -1.0, 1.0)  # a new array; infinities become +-1
        a[np.isnan(a)] = 0.0
        if self.force is not None:  # residual variant: the action corrects the force proposal
            if cfg.residual_dead_band:
                a = np.where(np.linalg.norm(a, axis=-1, keepdims=True) < cfg.residual_dead_band, 0.0, a)
            a = np.clip(self.force_action + a, -1.0, 1.0)
        moved = (np.abs(a) >= cfg.no_move_threshold) & controlled[..., None]
        delta_v = np.where(moved, a * cfg.move_unit, 0.0)
        force = np.zeros((self.num_envs, nsub, self.num_slots, 2))
        force[:, 0] = self.physics.impulse_force(delta_v)
        priced = cfg.reward.offset_path_penalty or cfg.reward.label_path_penalty
        offsets_before = self.physics.offsets.copy() if priced else None
        start = self._at(b_all, self.k) if cfg.reward.label_path_penalty else None
        ks = self.k[:, None] + np.arange(1, nsub + 1)[None]
        pos, vel, pres, occ = self._at(b_all, ks)
        mocap = self.bank.mocap[self.scene_of[:, None], ks]
        t0 = time.perf_counter() if prof is not None else 0.0
        q, v = self.physics.step(force, mocap)
        if prof is not None:
            prof["mujoco_s"] = prof.get("mujoco_s", 0.0) + time.perf_counter() - t0
        # Labels of absent objects sit at their anchor (they restart there when an object appears).
        q = np.where(pres[..., None], q, 0.0)
        v = np.where(pres[..., None], v, 0.0)
        t0 = time.perf_counter() if prof is not None else 0.0
        samples = self.measure(pos, pres, q, v)
        if prof is not None:
            prof["geometry_s"] = prof.get("geometry_s", 0.0) + time.perf_counter() - t0
        rw = cfg.reward
        # Covers something behind it (its own object too, where the reward counts it, as the authors' does).
        cover_any = samples.first_hit >= 0
        covers = cover_any.any(-1)
        if samples.covers_own is not None:
            covers |= samples.covers_own
        n_occ = covers.astype(np.int64)  # covers something behind it
        n_occ += self._covered(samples.first_hit)  # is covered by a label in front
        n_int = samples.crossings
        r_occ = np.where(n_occ > 0, -rw.occlusion_penalty * n_occ, rw.occlusion_bonus) * pres
        r_int = np.where(n_int > 0, -rw.crossing_penalty * n_int, rw.crossing_bonus) * pres
        r_move = np.where(np.abs(a) >= cfg.no_move_threshold, -rw.movement_penalty, rw.movement_penalty).sum(-1)
        if priced:  # each label's offset at the decision's start, then after every physics step
            offset_path = np.concatenate([offsets_before[:, None], q], 1)
        if rw.offset_path_penalty:
            steps = np.linalg.norm(np.diff(offset_path, axis=1), axis=-1) * pres
            r_move = r_move - rw.offset_path_penalty * steps.sum(1)
        if rw.label_path_penalty:  # the DIST metric's extra path, over the same physics-step samples
            obj = np.concatenate([start[0][:, None], pos], 1)
            lab = obj + offset_path
            seen = np.concatenate([start[2][:, None], pres], 1)
            lab_step, obj_step = path_steps(lab, obj, seen, axis=1)
            r_move = r_move - rw.label_path_penalty * (lab_step - obj_step).sum(1)
        ctrl = controlled.astype(float)
        result = StepResult(
            reward_occlusion=r_occ.sum(1) * ctrl, reward_crossing=r_int.sum(1) * ctrl, reward_movement=r_move * ctrl,
            occlusions=(n_occ * pres).sum(1), crossings=(n_int * pres).sum(1), controlled=controlled,
            done=np.zeros(self.num_envs, bool),
        )
        # Advance time; reset the labels of slots that emptied or received a new object.
        prev_occ = self._at(b_all, self.k)[3]
        self.k = ks[:, -1]
        self.decision += 1
        now_occ = occ[:, -1]
        gone = now_occ < 0
        new = (now_occ >= 0) & (now_occ != prev_occ)
        if gone.any() or new.any():
            reset_mask = gone | new
            off, vv = self.physics.offsets.copy(), self.physics.velocities.copy()
            off[reset_mask] = 0.0
            vv[reset_mask] = 0.0
            self.physics.set_labels(b_all, off, vv)
        self.last = samples
        result.done = self.decision >= self.bank.num_decisions[self.scene_of]
        t0 = time.perf_counter() if prof is not None else 0.0
        self._observe(fresh=new if new.any() else None)
        if prof is not None:
            now = time.perf_counter()
            prof["observation_s"] = prof.get("observation_s", 0.0) + now - t0
            prof["step_s"] = prof.get("step_s", 0.0) + now - t_step
        return result

    def view(self, world_frame: bool = False) -> SceneView:
        """The current state of every scene (a cheap snapshot: arrays are copies).

        With ``world_frame``, objects are shown where they will be at the next physics step while labels
        stay where they are in the world (offsets re-expressed relative to the moved objects): the order
        of a Unity frame, in which players move first and a per-frame label script then reacts.
        """
        b = np.arange(self.num_envs)
        pos, vel, pres, _ = self._at(b, self.k)
        offsets = self.physics.offsets.copy()
        if world_frame:
            nxt, vel, pres_next, _ = self._at(b, np.minimum(self.k + 1, self.bank.positions.shape[1] - 1))
            offsets = np.where((pres & pres_next)[..., None], pos + offsets - nxt, 0.0)
            pos, pres = nxt, pres_next
        return SceneView(self.camera, pos, vel, pres, offsets, self.physics.velocities.copy(),
                         self.controlled_mask(pres))

    def step_offsets(self, targets: np.ndarray, square_half: float) -> np.ndarray:
        """Advance one physics step with labels placed kinematically at ``targets`` [B, M, 2].

        For policies that, like the authors' Force baseline, act every physics frame by writing label
        positions: the offsets are written into the slider joints (clamped to ``square_half``) with zero
        velocity, MuJoCo steps once, and the step is measured like any other. Observations are not
        recomputed (such policies do not read them); rewards are not given. Returns ``done`` [B].
        """
        b_all = np.arange(self.num_envs)
        prev = self.physics.offsets.copy()
        ks = self.k[:, None] + 1
        pos, _, pres, occ = self._at(b_all, ks)
        controlled = self.controlled_mask(self._at(b_all, self.k)[2])
        tgt = np.where(controlled[..., None], np.clip(targets, -square_half, square_half), 0.0)
        self.physics.set_labels(b_all, tgt, np.zeros_like(tgt))
        q, v = self.physics.step(np.zeros((self.num_envs, 1, self.num_slots, 2)), mocap_positions(pos, pres), square_half)
        q = np.where(pres[..., None], q, 0.0)
        v = ((q[:, 0] - prev) / self.config.layout.physics_dt)[:, None]
        self.last = self.measure(pos, pres, q, v)
        self.k = ks[:, 0]
        gone = occ[:, 0] < 0
        if gone.any():
            off = self.physics.offsets.copy()
            off[gone] = 0.0
            self.physics.set_labels(b_all, off, np.zeros_like(off))
        steps = self.config.physics_steps_per_decision
        self.decision = self.k // steps
        return self.k >= self.bank.num_decisions[self.scene_of] * steps

    def _covered(self, first_hit: np.ndarray) -> np.ndarray:
        b, s, m, r = first_hit.shape
        return covered_by_others(first_hit.reshape(b * s, m, r), m).reshape(b, s, m).astype(np.int64)

    def measure(self, object_pos, present, offsets, rel_vel) -> Samples:
        """Geometry of a batch of physics samples [B, S, M, ...]: occlusion rays and leader crossings."""
        lay = self.config.layout
        b, s, m, _ = object_pos.shape
        label_pos = np.concatenate([object_pos + offsets, np.full((b, s, m, 1), lay.label_height)], -1)
        own = self.config.reward.count_own_object  # the reward's rays also need the own object as a target

        prof = self.profile

        def geometry(env_ids, obj, lab, pres):
            n = len(env_ids)
            cam = self.camera.take(np.repeat(env_ids, s))
            state = SceneState(lab.reshape(n * s, m, 3), obj.reshape(n * s, m, 2), pres.reshape(n * s, m))
            proj = project_state(cam, state, lay)
            t0 = time.perf_counter()
            hits = first_hits(cam, state, lay, proj, grid=self.config.ray_grid, own_any=own)
            hits, covers_own = hits if own else (hits, None)
            t1 = time.perf_counter()
            cross = crossing_counts(proj.label_tan, proj.object_tan, state.present)
            if prof is not None:  # thread time (threads overlap): only the ratio of the two is used
                prof.setdefault("_rays_thread", []).append(t1 - t0)
                prof.setdefault("_crossings_thread", []).append(time.perf_counter() - t1)
            out = (hits.reshape(n, s, m, -1), cross.reshape(n, s, m))
            return out + (covers_own.reshape(n, s, m),) if own else out

        parts = self._parallel(geometry, object_pos, label_pos, present)
        return Samples(object_pos, present, offsets, rel_vel, label_pos, *parts)
