"""What the viewer plays: one scene's recorded rollouts of several methods, checked and annotated.

A :class:`Playback` is built either from an ``rllabel eval --out DIR`` folder (``from_eval_dir``) or by
running the methods on the scene now (``run_live``, the same recording code the harness uses). Every
problem a user can cause (unknown scene or method, a missing or mismatched checkpoint, a folder that is
not an evaluation) is an :class:`~rllabel.errors.RLLabelError` raised here, before any server starts.
Nothing in this module imports viser: it is the viewer's data, testable without a browser.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rllabel.errors import RLLabelError
from rllabel.geometry.camera import Camera
from rllabel.geometry.metrics import frame_events, scene_metrics
from rllabel.scene.layout import Layout
from rllabel.profiles import NBA, profile


@dataclass
class MethodTrack:
    """One method's placement of the scene's labels, per physics step."""

    name: str
    label_pos: np.ndarray
    """[T, M, 3] panel centres (world)."""
    offsets: np.ndarray
    """[T, M, 2] label offsets from their objects."""
    events: dict
    """:func:`rllabel.geometry.metrics.frame_events` of this placement."""
    metrics: dict
    """Whole-scene :func:`rllabel.geometry.metrics.scene_metrics`."""
    checkpoint: str | None = None


@dataclass
class Playback:
    """One scene, several methods, the same players and camera."""

    dataset: str
    scene: int
    kind: str
    """'court' or 'campus'."""
    dt: float
    object_pos: np.ndarray
    """[T, M, 2] object positions per slot."""
    present: np.ndarray
    """[T, M] bool."""
    occupant: np.ndarray
    """[T, M] index into ``ids`` of the object each slot holds (-1 = empty)."""
    ids: tuple
    teams: tuple | None
    cam_pos: np.ndarray
    cam_rot: np.ndarray
    """[3, 3] camera-to-world rotation (columns: right, up, backwards), as :class:`Camera` keeps it."""
    layout: Layout
    methods: dict[str, MethodTrack] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    """The scene's metadata from its loader (e.g. where an NBA scene starts in the quarter's tracks)."""

    @property
    def num_frames(self) -> int:
        return int(self.object_pos.shape[0])

    @property
    def num_slots(self) -> int:
        return int(self.object_pos.shape[1])

    def slot_name(self, frame: int, slot: int) -> str:
        k = int(self.occupant[frame, slot])
        return str(self.ids[k]) if k >= 0 else ""

    def frame_summary(self, frame: int) -> dict:
        """Per method: OCC and INT per present label in this frame, and the running means up to it."""
        pres = self.present[: frame + 1]
        out = {}
        for name, tr in self.methods.items():
            n_now = max(int(self.present[frame].sum()), 1)
            n_all = max(int(pres.sum()), 1)
            out[name] = {
                "OCC_frame": float(tr.events["occ"][frame].sum() / n_now),
                "INT_frame": float(tr.events["int"][frame].sum() / n_now),
                "OCC_so_far": float((tr.events["occ"][: frame + 1] * pres).sum() / n_all),
                "INT_so_far": float((tr.events["int"][: frame + 1] * pres).sum() / n_all),
                "occluding": [int(i) for i in np.nonzero(tr.events["occ"][frame])[0]],
                "crossing": [int(i) for i in np.nonzero(tr.events["int"][frame])[0]],
            }
        return out


def _track(name: str, object_pos, present, offsets, rel_vel, cam_pos, cam_rot, layout: Layout,
           checkpoint=None) -> MethodTrack:
    cam = Camera(np.asarray(cam_pos, float)[None], np.asarray(cam_rot, float)[None])
    t, m, _ = offsets.shape
    label_pos = np.concatenate([object_pos + offsets, np.full((t, m, 1), layout.label_height)], -1)
    events = frame_events(cam, object_pos, present, offsets, layout)
    metrics = scene_metrics(cam, object_pos, present, offsets, rel_vel, layout, layout.physics_dt)
    metrics = {k: v for k, v in metrics.items() if not k.startswith("_")}
    return MethodTrack(name, label_pos, offsets, events, metrics, checkpoint)


def _parse_wanted(methods: str | None) -> list[str] | None:
    if not methods:
        return None
    return [m.split("=", 1)[0].strip() for m in methods.split(",") if m.strip()]


def from_eval_dir(folder, scene: int | None = None, methods: str | None = None) -> Playback:
    """The rollouts an ``rllabel eval --out DIR`` run recorded for one scene (its first scene by default)."""
    root = Path(folder)
    meta_file = root / "metrics.json"
    if not meta_file.is_file():
        raise RLLabelError(f"{root} is not an evaluation folder (no metrics.json; write one with rllabel eval --out)")
    try:
        meta = json.loads(meta_file.read_text())
        scenes = [int(s) for s in meta["scenes"]]
        recorded = list(meta["methods"])
    except (ValueError, KeyError, TypeError) as err:
        raise RLLabelError(f"{meta_file} is not a valid metrics.json ({type(err).__name__}: {err})") from None
    scene = scenes[0] if scene is None else int(scene)
    if scene not in scenes:
        raise RLLabelError(f"scene {scene} is not in {root} (its scenes: {', '.join(map(str, scenes))})")
    wanted = _parse_wanted(methods) or recorded
    unknown = [m for m in wanted if m not in recorded]
    if unknown:
        raise RLLabelError(f"method {unknown[0]!r} was not evaluated in {root} (recorded: {', '.join(recorded)})")
    tracks, base = {}, None
    for name in wanted:
        path = root / "rollouts" / name / f"{scene}.npz"
        if not path.is_file():
            raise RLLabelError(f"{path} is missing (rllabel eval writes rollouts only with --out)")
        try:
            with np.load(path) as z:
                ro = {k: z[k] for k in z.files}
            obj, pres, off = ro["object_pos"], ro["present"].astype(bool), ro["offsets"]
        except Exception as err:  # a truncated or foreign file
            raise RLLabelError(f"{path} cannot be read as a rollout ({type(err).__name__}: {err})") from None
        if obj.ndim != 3 or obj.shape[-1] != 2 or off.shape != obj.shape or pres.shape != obj.shape[:2]:
            raise RLLabelError(f"{path} has inconsistent shapes: object_pos {obj.shape}, offsets {off.shape}")
        if base is None:
            default = Layout()  # the panel's one home; a rollout records the sizes it was played with
            w, h = (float(v) for v in ro.get("panel_size", (default.panel_width, default.panel_height)))
            layout = replace(default, panel_width=w, panel_height=h,
                             square_half=float(ro.get("square_half", default.square_half)))
            base = dict(obj=obj, pres=pres, occupant=ro.get("occupant", np.zeros(pres.shape, int)),
                        ids=tuple(str(i) for i in ro.get("ids", np.arange(obj.shape[1]))),
                        cam_pos=ro["cam_pos"].reshape(3), cam_rot=ro["cam_rot"].reshape(3, 3),
                        dt=float(ro.get("dt", 0.02)), layout=layout)
        elif obj.shape != base["obj"].shape or not np.allclose(obj, base["obj"]):
            raise RLLabelError(f"{path} does not show the same players as the other methods' rollouts of scene {scene}")
        ckpt = meta["methods"][name].get("checkpoint") if isinstance(meta["methods"][name], dict) else None
        rel = ro.get("rel_vel", np.zeros_like(off))
        tracks[name] = _track(name, obj, pres, off, rel, base["cam_pos"], base["cam_rot"], base["layout"], ckpt)
    kind = profile(str(meta.get("dataset", "")), default=NBA).kind
    teams, scene_meta = _scene_info(meta.get("dataset"), scene)
    return Playback(str(meta.get("dataset", "")), scene, kind, base["dt"], base["obj"], base["pres"],
                    np.asarray(base["occupant"], int), base["ids"], teams, base["cam_pos"], base["cam_rot"],
                    base["layout"], tracks, scene_meta)


def _scene_info(dataset_name, scene: int) -> tuple:
    """Team names and metadata of a recorded scene when its data set is at hand (for colours and tables only)."""
    if dataset_name not in ("nba", "stu"):
        return None, {}
    try:
        from rllabel.data import load_dataset

        sc = load_dataset(dataset_name).scenes[scene]
        return sc.teams, dict(sc.meta or {})
    except Exception:  # noqa: BLE001 - missing data only costs colours and box scores
        return None, {}


def run_live(dataset, scene: int | None = None, methods: str = "no,force") -> Playback:
    """Run ``methods`` (the harness's syntax: no, force-published, force, rl=CKPT, NAME=rl:CKPT) on one scene now."""
    from rllabel.envs import config_for, split_indices
    from rllabel.evaluation.harness import make_policy, parse_methods
    from rllabel.envs.factory import make_world
    from rllabel.evaluation.rollout import record

    if scene is None:
        test = split_indices(dataset, "test")
        scene = test[0] if test else 0
    if not 0 <= int(scene) < len(dataset.scenes):
        raise RLLabelError(f"scene {scene} does not exist in {dataset.name} (scenes 0-{len(dataset.scenes) - 1})")
    scene = int(scene)
    spec = parse_methods(methods)
    cfg = config_for(dataset)
    tracks, base = {}, None
    for name, kind, ckpt in spec:
        policy = make_policy(kind, cfg, dataset, ckpt, dataset.scenes)
        world = make_world([dataset.scenes[scene]], dataset.kind, replace(cfg, **getattr(policy, "env_overrides", {})))
        rec = record(world, policy)
        t = int(rec.steps[0])
        if base is None:
            base = dict(obj=rec.object_pos[0, :t], pres=rec.present[0, :t], occupant=rec.occupant[0, :t],
                        cam_pos=rec.cam_pos[0], cam_rot=rec.cam_rot[0])
        tracks[name] = _track(name, base["obj"], base["pres"], rec.offsets[0, :t], rec.rel_vel[0, :t],
                              base["cam_pos"], base["cam_rot"],
                              cfg.layout, ckpt)
    sc = dataset.scenes[scene]
    return Playback(dataset.name, scene, dataset.kind, cfg.layout.physics_dt, base["obj"], base["pres"],
                    np.asarray(base["occupant"], int), tuple(str(i) for i in sc.ids), sc.teams, base["cam_pos"],
                    base["cam_rot"], cfg.layout, tracks, dict(sc.meta or {}))
