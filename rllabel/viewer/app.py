"""``rllabel view``: a viser web page that plays one scene with each placement method.

The module is deliberately thin: a :class:`~rllabel.viewer.playback.Playback` (recorded or run live, with
every occlusion and crossing already computed by :mod:`rllabel.geometry`) becomes viser scene nodes, and a
playback thread moves them. What a user sees:

* the floor, players as team-coloured boxes with their ids, labels as camera-facing panels with a data
  table, leader lines;
* highlights: a red frame on a label whose rays hit another label or player, red leader lines where they
  cross, players hit by a label turned orange; per-frame and running OCC / INT per method in the panel;
* play / pause, step, a time slider, speed; one method at a time or all overlaid ("side by side");
* the camera at the scene's viewpoint (free to orbit; "reset view" returns to it);
* for a learned method, the critic's value heatmap over a chosen label's action space, drawn under it.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from rllabel.errors import RLLabelError
from rllabel.geometry.camera import DEFAULT_FOVY, Camera
from rllabel.geometry.occlusion import panel_frames
from rllabel.viewer.panels import TEAM_COLOURS, nba_box_score, table_image, table_rows, team_index
from rllabel.viewer.playback import Playback

METHOD_COLOURS = [(60, 60, 60), (0, 140, 200), (230, 150, 0), (90, 170, 60), (150, 80, 200), (200, 70, 120)]
"""Panel frame and leader colour of each method (in order given)."""
OCCLUDING = (220, 30, 30)
CROSSING = (220, 30, 30)
HIT_OBJECT = (255, 150, 0)
DISPLAY_FPS = 20.0
FLOOR = {"court": ((28.65, 15.24), (0.33, 0.62), (196, 152, 100)), "campus": ((32.0, 18.0), (0.0, 0.0), (170, 170, 165))}


def court_markings() -> np.ndarray:
    """Line segments [S, 2, 3] of the NBA court as the MJCF scene draws it (assets/mjcf/court.xml): sidelines,
    baselines, the centre line and circle (1.83 m) and the two keys (4.88 m wide, 5.79 m deep)."""
    (w, h), (cx, cy), _ = FLOOR["court"]
    x0, x1, y0, y1 = cx - w / 2, cx + w / 2, cy - h / 2, cy + h / 2

    def rect(a, b, c, d):
        return [((a, c), (b, c)), ((b, c), (b, d)), ((b, d), (a, d)), ((a, d), (a, c))]

    segs = rect(x0, x1, y0, y1) + [((cx, y0), (cx, y1))]
    segs += rect(x0, x0 + 5.79, cy - 2.44, cy + 2.44) + rect(x1 - 5.79, x1, cy - 2.44, cy + 2.44)
    t = np.linspace(0, 2 * np.pi, 49)
    ring = np.stack([cx + 1.83 * np.cos(t), cy + 1.83 * np.sin(t)], -1)
    segs += [(tuple(ring[i]), tuple(ring[i + 1])) for i in range(48)]
    out = np.zeros((len(segs), 2, 3))
    out[:, :, :2] = np.asarray(segs, float)
    out[:, :, 2] = 0.015
    return out




def _quat(right, up, normal) -> np.ndarray:
    """Quaternions (wxyz) [..., 4] of frames whose local x, y, z are ``right``, ``up``, ``normal``."""
    from viser import transforms as tf

    return tf.SO3.from_matrix(np.stack([right, up, normal], -1)).wxyz


class LabelViewer:
    """A running viser server showing ``playback``; ``stop()`` frees its port."""

    def __init__(self, playback: Playback, host: str = "127.0.0.1", port: int = 8080, data_root=None,
                 heatmap_source=None, heatmap_grid: int = 30):
        import viser

        self.pb = playback
        self.heatmap_source = heatmap_source
        """Callable (method name) -> (dataset, checkpoint) for heatmaps, or None when unavailable."""
        self.heatmap_grid = int(heatmap_grid)
        """Actions per side of the heatmap: its cost is a rollout of grid x grid copies of the scene."""
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.frame = 0
        self._frame_f = 0.0
        self.playing = False
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._cache: dict = {}
        self._precompute()
        self._build_scene(data_root)
        self._build_gui()
        self._set_camera()
        self.show(0)
        self._thread = threading.Thread(target=self._loop, name="rllabel-view-playback", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ set-up
    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.port}"

    def _precompute(self) -> None:
        pb = self.pb
        cam = Camera(pb.cam_pos[None], pb.cam_rot[None])
        self.quats = {}
        self.normals = {}
        for name, tr in pb.methods.items():
            r, u, n = panel_frames(cam, tr.label_pos.reshape(1, -1, 3), pb.layout.panel_facing)
            shape = tr.label_pos.shape
            # viser lays images out like camera frames (OpenCV: x right, y down, seen looking along +z).
            self.quats[name] = _quat(r.reshape(shape), -u.reshape(shape), -n.reshape(shape))
            self.normals[name] = n.reshape(shape)

    def _build_scene(self, data_root) -> None:
        pb, scene = self.pb, self.server.scene
        scene.set_up_direction("+z")
        (fw, fh), (fx, fy), colour = FLOOR.get(pb.kind, FLOOR["campus"])
        if pb.kind != "court":  # size the campus floor to where people walk
            xy = pb.object_pos[pb.present]
            if xy.size:
                lo, hi = xy.min(0) - 2, xy.max(0) + 2
                (fw, fh), (fx, fy) = tuple(hi - lo), tuple((hi + lo) / 2)
        scene.add_box("/floor", colour, (fw, fh, 0.02), position=(fx, fy, -0.011), cast_shadow=False)
        scene.add_grid("/floor/grid", fw, fh, cell_size=1.0, section_size=5.0, position=(0, 0, 0.012),
                       shadow_opacity=0.0)
        if pb.kind == "court":
            scene.add_line_segments("/floor/markings", court_markings(), (250, 250, 250), thickness=0.05)
        lay = pb.layout
        bw, bd, bh = lay.object_box
        self.object_nodes, self.object_text = [], []
        for j in range(pb.num_slots):
            self.object_nodes.append(scene.add_box(f"/objects/{j}", (90, 90, 90), (bw, bd, bh), cast_shadow=False,
                                                   position=(0, 0, -5), visible=False))
            self.object_text.append(scene.add_label(f"/objects/{j}/id", "", position=(0, 0, bh / 2 + 0.15),
                                                    anchor="bottom-center", font_screen_scale=0.8))
        self.textures = {}
        for k, name in enumerate(pb.ids):
            team = team_index(pb.teams, k)
            box = nba_box_score(data_root, name, pb.meta.get("pos_data_start_row")) if pb.dataset == "nba" else None
            self.textures[k] = table_image(*table_rows(name, box), lay.panel_width, lay.panel_height,
                                           TEAM_COLOURS.get(team, TEAM_COLOURS[None]))
        blank = np.full((8, 8, 3), 235, np.uint8)
        self.panels, self.halos, self.leaders = {}, {}, {}
        for i, name in enumerate(pb.methods):
            col = METHOD_COLOURS[i % len(METHOD_COLOURS)]
            self.panels[name], self.halos[name] = [], []
            for j in range(pb.num_slots):
                self.halos[name].append(scene.add_box(
                    f"/methods/{name}/halo/{j}", col, (lay.panel_width + 0.08, lay.panel_height + 0.08, 0.01),
                    cast_shadow=False, receive_shadow=False, visible=False))
                self.panels[name].append(scene.add_image(
                    f"/methods/{name}/panel/{j}", blank, lay.panel_width, lay.panel_height, cast_shadow=False,
                    receive_shadow=False, visible=False))
            self.leaders[name] = scene.add_line_segments(
                f"/methods/{name}/leaders", np.zeros((pb.num_slots, 2, 3)), col, thickness=0.03)
        self.heatmap_node = None

    def _build_gui(self) -> None:
        gui, pb = self.server.gui, self.pb
        names = list(pb.methods)
        # A fixed side bar: the 3D view keeps the whole window left of it (a floating panel hides the court's side).
        gui.configure_theme(control_layout="fixed", control_width="medium", show_share_button=False)
        gui.add_markdown(f"**rllabel** · {pb.dataset or 'scene'} scene {pb.scene} · {pb.num_slots} labels")
        self.status = gui.add_markdown(self._status_text(0))
        with gui.add_folder("Playback"):
            self.play_button = gui.add_button("Play", icon=None)
            self.step_back = gui.add_button("Step back")
            self.step_fwd = gui.add_button("Step forward")
            self.slider = gui.add_slider("Frame", 0, pb.num_frames - 1, 1, 0)
            self.speed = gui.add_slider("Speed", 0.25, 4.0, 0.25, 1.0)
        with gui.add_folder("Methods"):
            self.method_choice = gui.add_button_group("Method", names)
            self.current = names[0]
            self.side_by_side = gui.add_checkbox("Side by side (all methods)", False)
            self.highlight = gui.add_checkbox("Highlight occlusions and crossings", True)
            self.reset_view = gui.add_button("Reset view")
        self.metrics_md = gui.add_markdown("")
        with gui.add_folder("Policy value", expand_by_default=False):
            learned = [n for n, t in pb.methods.items() if t.checkpoint and Path(t.checkpoint).is_file()]
            missing = [t.checkpoint for t in pb.methods.values() if t.checkpoint and not Path(t.checkpoint).is_file()]
            note = "" if learned else "No learned method in this view (add rl=CKPT)."
            if missing:
                note += f" Checkpoint {missing[0]} (recorded in the evaluation) is not here: no heatmap for it."
            self.hm_method = gui.add_dropdown("Policy", learned or ["(no learned method)"])
            self.hm_label = gui.add_dropdown("Label", [self._slot_option(j) for j in range(pb.num_slots)])
            self.hm_button = gui.add_button("Value heatmap at this frame", disabled=not learned or self.heatmap_source is None)
            self.hm_clear = gui.add_button("Hide heatmap")
            self.hm_status = gui.add_markdown(note.strip())

        @self.play_button.on_click
        def _(_event) -> None:
            self.set_playing(not self.playing)

        @self.step_fwd.on_click
        def _(_event) -> None:
            self.set_playing(False)
            self.show(self.frame + 1)

        @self.step_back.on_click
        def _(_event) -> None:
            self.set_playing(False)
            self.show(self.frame - 1)

        @self.slider.on_update
        def _(_event) -> None:
            if int(self.slider.value) != self.frame:
                self.show(int(self.slider.value), from_slider=True)

        @self.method_choice.on_click
        def _(event) -> None:
            self.select_method(event.target.value)

        @self.side_by_side.on_update
        def _(_event) -> None:
            self.show(self.frame)

        @self.highlight.on_update
        def _(_event) -> None:
            self.show(self.frame)

        @self.reset_view.on_click
        def _(event) -> None:
            if event.client is not None:
                self._set_camera(event.client.camera)

        @self.hm_button.on_click
        def _(_event) -> None:
            threading.Thread(target=self._heatmap, daemon=True).start()

        @self.hm_clear.on_click
        def _(_event) -> None:
            if self.heatmap_node is not None:
                self.heatmap_node.remove()
                self.heatmap_node = None

    def _slot_option(self, slot: int) -> str:
        """'3 Stephen Curry': a label slot and the first object it shows (slots are reused in campus scenes)."""
        held = self.pb.occupant[:, slot]
        first = held[held >= 0]
        return f"{slot} {self.pb.ids[int(first[0])]}" if first.size else f"{slot}"

    def _set_camera(self, camera=None) -> None:
        """The scene's own viewpoint: the recorded camera position, looking where it looked, field of view 60."""
        target = self.server.initial_camera if camera is None else camera
        forward = -self.pb.cam_rot[:, 2]
        target.position = tuple(self.pb.cam_pos)
        target.look_at = tuple(self.pb.cam_pos + forward * float(self.pb.cam_pos[2] / max(-forward[2], 1e-3)))
        if camera is None:
            target.up = (0.0, 0.0, 1.0)
        else:
            target.up_direction = (0.0, 0.0, 1.0)
        target.fov = float(np.deg2rad(DEFAULT_FOVY))

    # ------------------------------------------------------------------ playback
    def set_playing(self, playing: bool) -> None:
        self.playing = bool(playing)
        self.play_button.label = "Pause" if self.playing else "Play"
        if self.playing and self.frame >= self.pb.num_frames - 1:
            self.show(0)
        self._frame_f = float(self.frame)

    def select_method(self, name: str) -> None:
        if name not in self.pb.methods:
            raise RLLabelError(f"unknown method {name!r}")
        self.current = name
        self.show(self.frame)

    def _loop(self) -> None:
        period = 1.0 / DISPLAY_FPS
        while not self._stop.wait(period):
            if not self.playing:
                continue
            self._frame_f += float(self.speed.value) * period / self.pb.dt
            nxt = int(self._frame_f)
            if nxt >= self.pb.num_frames - 1:
                self.show(self.pb.num_frames - 1)
                self.set_playing(False)
            elif nxt != self.frame:
                self.show(nxt)

    def _status_text(self, frame: int) -> str:
        return (f"frame {frame} / {self.pb.num_frames - 1} · t = {frame * self.pb.dt:.2f} s · "
                f"showing {getattr(self, 'current', '')}")

    def _set(self, node, attr: str, value) -> None:
        """Send a property only when it changed (a frame touches hundreds of nodes)."""
        key = (node.name, attr)
        old = self._cache.get(key)
        if old is not None and np.array_equal(old, value):
            return
        self._cache[key] = np.copy(value) if isinstance(value, np.ndarray) else value
        setattr(node, attr, value)

    def visible_methods(self) -> list[str]:
        return list(self.pb.methods) if self.side_by_side.value else [self.current]

    def show(self, frame: int, from_slider: bool = False) -> None:
        """Put every node where it is at ``frame`` (clamped to the scene)."""
        pb = self.pb
        frame = int(np.clip(frame, 0, pb.num_frames - 1))
        with self.lock, self.server.atomic():
            self.frame = frame
            if not from_slider:
                self.slider.value = frame
            shown = self.visible_methods()
            pres = pb.present[frame]
            highlight = bool(self.highlight.value)
            hit_objects = np.zeros(pb.num_slots, bool)
            bh = pb.layout.object_box[2]
            for name, tr in pb.methods.items():
                on = name in shown
                colour = METHOD_COLOURS[list(pb.methods).index(name) % len(METHOD_COLOURS)]
                occ = tr.events["occ"][frame] > 0
                cross = tr.events["crossing"][frame]
                if on:
                    hit_objects |= tr.events["hits"][frame][:, pb.num_slots:].any(0)
                seg = np.zeros((pb.num_slots, 2, 3))
                seg_col = np.tile(np.array(colour, np.uint8), (pb.num_slots, 2, 1))
                for j in range(pb.num_slots):
                    vis = bool(on and pres[j])
                    self._set(self.panels[name][j], "visible", vis)
                    self._set(self.halos[name][j], "visible", vis)
                    if not vis:
                        continue
                    k = int(pb.occupant[frame, j])
                    if self._cache.get((name, j, "tex")) != k:
                        self.panels[name][j].image = self.textures.get(k, np.full((8, 8, 3), 235, np.uint8))
                        self._cache[(name, j, "tex")] = k
                    p = tr.label_pos[frame, j]
                    q = self.quats[name][frame, j]
                    self._set(self.panels[name][j], "position", p)
                    self._set(self.panels[name][j], "wxyz", q)
                    self._set(self.halos[name][j], "position", p - 0.01 * self.normals[name][frame, j])
                    self._set(self.halos[name][j], "wxyz", q)
                    self._set(self.halos[name][j], "color", OCCLUDING if highlight and occ[j] else colour)
                    seg[j, 0] = p - np.array([0, 0, pb.layout.panel_height / 2])
                    seg[j, 1] = (*pb.object_pos[frame, j], bh)
                    if highlight and cross[j].any():
                        seg_col[j] = CROSSING
                self._set(self.leaders[name], "visible", on)
                if on:
                    self.leaders[name].points = seg
                    self.leaders[name].colors = seg_col
            for j in range(pb.num_slots):
                vis = bool(pres[j])
                self._set(self.object_nodes[j], "visible", vis)
                if not vis:
                    continue
                k = int(pb.occupant[frame, j])
                self._set(self.object_nodes[j], "position", np.array([*pb.object_pos[frame, j], bh / 2]))
                team = TEAM_COLOURS.get(team_index(pb.teams, k), TEAM_COLOURS[None])
                self._set(self.object_nodes[j], "color", HIT_OBJECT if highlight and hit_objects[j] else team)
                self._set(self.object_text[j], "text", pb.slot_name(frame, j))
            self.status.content = self._status_text(frame)
            self.metrics_md.content = self._metrics_text(frame)

    def _metrics_text(self, frame: int) -> str:
        s = self.pb.frame_summary(frame)
        rows = ["OCC / INT per label: this frame, so far, whole scene (+ DIST m)", "",
                "| method | frame | so far | scene |", "|---|---|---|---|"]
        for name, v in s.items():
            m = self.pb.methods[name].metrics
            rows.append(f"| {name} | {v['OCC_frame']:.2f} / {v['INT_frame']:.2f} | {v['OCC_so_far']:.3f} / "
                        f"{v['INT_so_far']:.3f} | {m['OCC']:.3f} / {m['INT']:.3f} / {m['DIST_m']:+.1f} |")
        return "\n".join(rows)

    # ------------------------------------------------------------------ value heatmap
    def _heatmap(self) -> None:
        method, slot = self.hm_method.value, int(str(self.hm_label.value).split()[0])
        frame = self.frame
        self.hm_status.content = f"computing the value heatmap of label {slot} at frame {frame}…"
        self.hm_button.disabled = True  # one request at a time
        try:
            hm = self.heatmap_values(method, slot, frame)
        except RLLabelError as err:
            self.hm_status.content = f"**Cannot compute the heatmap:** {err}"
            return
        except Exception as err:  # noqa: BLE001 - a bug must show in the panel, not kill the thread silently
            self.hm_status.content = f"**Cannot compute the heatmap** (internal error, please report): {err!r}"[:400]
            raise
        finally:
            self.hm_button.disabled = False
        self.draw_heatmap(hm, method, slot, frame)

    def heatmap_values(self, method: str, slot: int, frame: int) -> dict:
        from rllabel.envs import config_for
        from rllabel.evaluation.heatmap import value_heatmap

        if self.heatmap_source is None or method not in self.pb.methods or not self.pb.methods[method].checkpoint:
            raise RLLabelError("no learned method with a checkpoint and data set to replay")
        dataset = self.heatmap_source()
        cfg = config_for(dataset)
        return value_heatmap(self.pb.methods[method].checkpoint, dataset, cfg, self.pb.scene, slot,
                             frame // cfg.physics_steps_per_decision, grid=self.heatmap_grid)

    def draw_heatmap(self, hm: dict, method: str, slot: int, frame: int) -> None:
        import matplotlib

        v = hm["values"]
        span = float(np.ptp(v)) or 1.0
        rgb = (matplotlib.colormaps["viridis"]((v - v.min()) / span)[..., :3] * 255).astype(np.uint8)
        rgb = np.repeat(np.repeat(rgb[::-1], 4, 0), 4, 1)  # row 0 = +y (top of the image)
        half = self.pb.layout.square_half
        centre = self.pb.methods[method].label_pos[frame, slot]
        if self.heatmap_node is not None:
            self.heatmap_node.remove()
        self.heatmap_node = self.server.scene.add_image("/heatmap", rgb, 2 * half, 2 * half,
                                                        position=(centre[0], centre[1], 0.03), cast_shadow=False)
        best = np.unravel_index(int(np.argmax(v)), v.shape)
        ax = hm["axis"]
        self.hm_status.content = (
            f"label {slot} ({self.pb.slot_name(frame, slot)}) at frame {frame}: value {v.min():.3f} … {v.max():.3f}; "
            f"best action ({ax[best[1]]:+.2f}, {ax[best[0]]:+.2f}), policy's ({hm['policy_action'][0]:+.2f}, "
            f"{hm['policy_action'][1]:+.2f}). Drawn on the floor under the label: x = world x, y = world y.")

    # ------------------------------------------------------------------ shutdown
    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.server.stop()
