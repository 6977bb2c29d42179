"""The viser app without a browser: nodes follow the recording, bad GUI requests are reported, stop frees the port."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from rllabel.data.registry import Dataset
from rllabel.errors import RLLabelError
from rllabel.viewer import run_live, serve
from tests.conftest import free_port, line_scene


@pytest.fixture(scope="module")
def viewer():
    ds = Dataset("tiny-court", "court", [line_scene(4, frames=51, spacing=0.7)], {"train": [], "val": [], "test": [0]},
                 synthetic=True)
    v = serve(run_live(ds, 0, "no,force"), port=free_port())
    yield v
    v.stop()


def test_nodes_follow_the_recording(viewer):
    pb = viewer.pb
    viewer.select_method("force")
    viewer.show(60)
    assert viewer.frame == 60 and viewer.slider.value == 60
    for j in range(pb.num_slots):
        assert np.allclose(viewer.panels["force"][j].position, pb.methods["force"].label_pos[60, j])
        assert viewer.panels["force"][j].visible and not viewer.panels["no"][j].visible
    viewer.show(10 ** 6)  # clamped to the last frame
    assert viewer.frame == pb.num_frames - 1
    viewer.side_by_side.value = True
    viewer.show(5)
    assert all(viewer.panels[m][0].visible for m in pb.methods)
    viewer.side_by_side.value = False


def test_highlights_are_the_metric_events(viewer):
    pb = viewer.pb
    viewer.select_method("no")
    frame = int(np.argmax(pb.methods["no"].events["occ"].sum(1)))
    viewer.show(frame)
    occluding = pb.methods["no"].events["occ"][frame] > 0
    assert occluding.any()
    for j in range(pb.num_slots):
        red = tuple(viewer.halos["no"][j].color) == (220, 30, 30)
        assert red == bool(occluding[j])
    assert f"frame {frame} /" in viewer.status.content


def test_bad_gui_requests(viewer):
    with pytest.raises(RLLabelError, match="unknown method"):
        viewer.select_method("teleport")
    with pytest.raises(RLLabelError, match="no learned method"):
        viewer.heatmap_values("force", 0, 0)


def test_stop_frees_the_port():
    ds = Dataset("tiny-court", "court", [line_scene(2, frames=21)], {"train": [], "val": [], "test": [0]}, synthetic=True)
    port = free_port()
    v = serve(run_live(ds, 0, "no"), port=port)
    assert v.port == port
    v.stop()
    with socket.socket() as c:
        assert c.connect_ex(("127.0.0.1", port)) != 0
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
