"""The vectorised numpy ray test (``first_hits``) against MuJoCo's own ray casting (``mj_ray``).

The tolerance: the same per-label OCC count on at least 99 % of label-frames, on
scenes with OCC >= 0.2. The reference casts, for every label and each of its 9 grid points, one ``mj_ray``
from the point on the panel along (point - camera position), seeing only label panels and object ray
colliders and excluding the label's own body (so its own panel). That single ray counts the label's own
object too (``first_hits(..., with_own=True)[1]``); the primary reading (own object not counted) is obtained
by casting again from just past a hit on the own collider with the own player's body excluded.

MuJoCo's panel is a thin box (half thickness 4 mm) where the numpy test uses a plane, so a ray from one
panel that starts inside another panel's slab (two labels at the same depth, overlapping on screen) hits
it in MuJoCo and not in numpy; real data with two players recorded at exactly the same spot produces such
pairs, which is why label-frames of coincident objects are reported separately below.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from rllabel.geometry.camera import Camera
from rllabel.geometry.occlusion import DEFAULT_GRID, SceneState, distinct_count, first_hits, panel_frames
from rllabel.scene import names
from rllabel.scene.build import build_scene, face_panels
from rllabel.scene.layout import Layout
from rllabel.data.paths import data_root
from tests.conftest import IN_CI

_ROOT = data_root()
NBA_CSV = (_ROOT or Path("/nonexistent")) / "nba" / "rl_label_processed" / "nba_full_split.csv"
"""The authors' NBA scenes where the public data is present (CI); synthetic crowds otherwise, except under CI=true."""
ROWS_PER_PLAYER = 376
LAYOUT = Layout()
TOLERANCE = 0.99
MIN_OCC = 0.2


# --- data -----------------------------------------------------------------------------------------------
def _nba_scene(scene: int) -> np.ndarray:
    """[T, N, 2] ground positions of one scene of the authors' processed NBA file."""
    # Rows are grouped by scene then player, 376 per player; scenes 0..K hold 10 players each, so reading
    # the first (scene + 1) * 10 * 376 rows is enough (and much faster than the whole file).
    rows = np.loadtxt(NBA_CSV, delimiter=",", max_rows=(scene + 1) * 10 * ROWS_PER_PLAYER)
    rows = rows[rows[:, 0].astype(int) == scene]
    players = np.unique(rows[:, 1].astype(int))
    assert len(rows) == len(players) * ROWS_PER_PLAYER
    return rows[:, 2:4].reshape(len(players), ROWS_PER_PLAYER, 2).transpose(1, 0, 2)


def _synthetic_scene(seed: int, frames: int = 200, n: int = 10) -> np.ndarray:
    """[T, N, 2] a crowded random walk, used where the NBA file is not available."""
    rng = np.random.default_rng(seed)
    start = rng.uniform([-4.0, -2.5], [4.0, 2.5], (n, 2))
    steps = rng.normal(0.0, 0.05, (frames, n, 2)).cumsum(0)
    return start[None] + steps


def _frames(scene: int, seed: int, random_offsets: bool, stride: int = 2):
    """Object positions [F, N, 2] and label offsets [F, N, 2] of a set of label-frames."""
    if not NBA_CSV.exists() and IN_CI:
        pytest.fail(f"{NBA_CSV} is missing (CI=true: the ray test must run on the real scenes)")
    objs = _nba_scene(scene) if NBA_CSV.exists() else _synthetic_scene(seed + scene)
    objs = objs[::stride]
    offsets = np.zeros_like(objs)
    if random_offsets:
        rng = np.random.default_rng(seed)
        offsets = rng.uniform(-LAYOUT.square_half, LAYOUT.square_half, objs.shape)
    return objs, offsets


# --- the two ray tests ----------------------------------------------------------------------------------
def _grid_offsets() -> np.ndarray:
    """[9, 2] grid offsets along the camera's right and up axes, in the order ``first_hits`` uses."""
    g = np.asarray(DEFAULT_GRID, float)
    gx, gy = np.meshgrid(g * LAYOUT.panel_width, g * LAYOUT.panel_height, indexing="xy")
    return np.stack([gx.ravel(), gy.ravel()], -1)


def _numpy_hits(objs: np.ndarray, offsets: np.ndarray):
    f, n, _ = objs.shape
    label_pos = np.concatenate([objs + offsets, np.full((f, n, 1), LAYOUT.label_height)], -1)
    state = SceneState(label_pos=label_pos, object_pos=objs, present=np.ones((f, n), bool))
    primary, own = first_hits(Camera.default(f), state, LAYOUT, with_own=True)
    return primary, own, label_pos


def _mj_ray_hits(objs: np.ndarray, offsets: np.ndarray, label_pos: np.ndarray):
    """(primary, with_own) first-hit target ids [F, N, 9] from ``mujoco.mj_ray``."""
    f, n, _ = objs.shape
    model, index = build_scene("court", n, LAYOUT)
    data = mujoco.MjData(model)
    cam = Camera.default()
    cam_pos = cam.pos[0]
    off = _grid_offsets()
    group = np.zeros(6, np.uint8)
    group[names.GROUP_PANEL] = 1
    group[names.GROUP_COLLIDER] = 1
    target = np.full(model.ngeom, -1, np.int64)
    target[index.panels] = np.arange(n)
    target[index.colliders] = n + np.arange(n)
    geomid = np.zeros(1, np.int32)
    own_out = np.full((f, n, off.shape[0]), -1, np.int64)
    primary_out = own_out.copy()
    for k in range(f):
        data.mocap_pos[index.mocap] = np.concatenate([objs[k], np.zeros((n, 1))], -1)
        for i in range(n):
            data.qpos[index.qpos_adr[i]] = offsets[k, i]
        mujoco.mj_kinematics(model, data)
        face_panels(data, index, cam_pos, LAYOUT.panel_facing)
        # The MuJoCo scene puts each panel where the numpy geometry thinks it is.
        np.testing.assert_allclose(data.geom_xpos[index.panels], label_pos[k], atol=1e-9)
        right, up, _ = panel_frames(cam, label_pos[k][None], LAYOUT.panel_facing)
        for i in range(n):
            for r in range(off.shape[0]):
                pnt = label_pos[k, i] + off[r, 0] * right[0, i] + off[r, 1] * up[0, i]
                vec = pnt - cam_pos
                dist = mujoco.mj_ray(model, data, pnt, vec, group, 1, int(index.label_bodies[i]), geomid)
                hit = int(target[geomid[0]]) if dist >= 0 else -1
                own_out[k, i, r] = hit
                if hit == n + i:  # own collider: look on past it for the primary reading
                    again = pnt + (dist + 1e-6) * vec
                    dist = mujoco.mj_ray(model, data, again, vec, group, 1, int(index.player_bodies[i]), geomid)
                    hit = int(target[geomid[0]]) if dist >= 0 else -1
                primary_out[k, i, r] = hit
    return primary_out, own_out


def _coincident(objs: np.ndarray, tol: float = 1e-3) -> np.ndarray:
    """[F, N] bool: the label's object sits (within ``tol``) exactly where another object is."""
    d = np.linalg.norm(objs[:, :, None] - objs[:, None, :], axis=-1)
    d += np.eye(objs.shape[1])[None] * 1e9
    return (d < tol).any(-1)


def _compare(objs, offsets):
    primary, own, label_pos = _numpy_hits(objs, offsets)
    mj_primary, mj_own = _mj_ray_hits(objs, offsets, label_pos)
    return {
        "occ_numpy": distinct_count(primary).mean(),
        "occ_mj": distinct_count(mj_primary).mean(),
        "agree_primary": distinct_count(primary) == distinct_count(mj_primary),
        "agree_own": distinct_count(own) == distinct_count(mj_own),
        "ray_agree": (primary == mj_primary).mean(),
        # Label-frames where the label's own object is hit (so the two readings differ).
        "own_hits": int((distinct_count(mj_own) != distinct_count(mj_primary)).sum()),
    }


# --- tests ----------------------------------------------------------------------------------------------
CASES = [
    # (scene, random offsets, seed). NBA scenes 4 and 21 have OCC >= 0.2 with labels at offset 0 (no
    # management); scene 0 is below that (0.19) with labels at offset 0, above it with random offsets
    # (offsets uniform in the label's square, +-1.2 m).
    pytest.param(4, False, 0, id="nba4-offset0"),
    pytest.param(21, False, 0, id="nba21-offset0"),
    pytest.param(0, True, 1, id="nba0-random"),
    pytest.param(6, True, 2, id="nba6-random"),
]


@pytest.mark.parametrize("scene,random_offsets,seed", CASES)
def test_numpy_rays_match_mj_ray(scene, random_offsets, seed):
    objs, offsets = _frames(scene, seed, random_offsets)
    res = _compare(objs, offsets)
    # Precondition of the contract's tolerance: a crowded scene.
    assert res["occ_numpy"] >= MIN_OCC, res["occ_numpy"]
    assert res["occ_mj"] >= MIN_OCC, res["occ_mj"]
    rate_primary, rate_own = res["agree_primary"].mean(), res["agree_own"].mean()
    print(f"scene {scene} random={random_offsets}: OCC numpy {res['occ_numpy']:.3f} mj {res['occ_mj']:.3f}; "
          f"agreement primary {rate_primary:.4f} own {rate_own:.4f} rays {res['ray_agree']:.4f}")
    assert rate_primary >= TOLERANCE, rate_primary
    assert rate_own >= TOLERANCE, rate_own
    if random_offsets:
        # Labels pulled towards the camera sometimes hide their own object: the re-cast path is exercised.
        assert res["own_hits"] > 0


def test_scene0_unmanaged_agrees_except_for_coincident_players():
    """NBA scene 0, labels at offset 0 (OCC 0.19, just under the contract's 0.2 precondition).

    The processed file records some players at exactly the same spot as another (about 5 % of scene 0's
    label-frames). Their labels then coincide: MuJoCo's thin panel boxes hit each other (each ray starts
    inside the twin's slab), the numpy planes at equal depth do not. Every other label-frame must agree.
    """
    objs, offsets = _frames(0, 0, False)
    res = _compare(objs, offsets)
    twins = _coincident(objs)
    rate_all = res["agree_primary"].mean()
    rate_rest = res["agree_primary"][~twins].mean()
    print(f"scene 0 offset 0: OCC numpy {res['occ_numpy']:.3f} mj {res['occ_mj']:.3f}; agreement all "
          f"{rate_all:.4f}, without coincident players {rate_rest:.4f} ({twins.mean():.3f} coincident)")
    assert rate_rest >= TOLERANCE, rate_rest
    assert res["agree_own"][~twins].mean() >= TOLERANCE
