"""Shared fixtures: small hand-made scenes that every test can afford, independent of the real data."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
# torch's OpenMP threads spin while they wait; on a busy machine (CI beside other jobs) two spinning threads of
# a tiny network make a 20 s training command take a minute. Passive waiting, set before torch starts its
# threads and inherited by every command a test runs, keeps the tests' time close to a quiet machine's.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np
import pytest

from rllabel.data.trajectories import Trajectories

CHROMIUM = "/usr/bin/chromium"
"""Debian's chromium (``apt-get install -y chromium``; .ci/run installs it), driven by Playwright."""
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]


IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
"""CI has the public data and Chromium: there a missing one is a failure, on a user's clone a named skip."""


def missing(reason: str) -> None:
    """Skip a test whose input is absent on this machine, or fail it under ``CI=true`` (where it must run)."""
    if IN_CI:
        pytest.fail(f"{reason} (CI=true: this test must run here)")
    pytest.skip(reason)


def require_real_data(subfolder: str = "") -> "Path":
    """The public data folder (with ``subfolder`` in it): skipped without it, failed without it under CI."""
    from pathlib import Path

    from rllabel.data import data_root

    root = data_root()
    if root is None or (subfolder and not (Path(root) / subfolder).exists()):
        missing(f"the public data{' (' + subfolder + ')' if subfolder else ''} is not here: run `rllabel data "
                "download` (or set RLLABEL_DATA to a data folder)")
    return Path(root)


def require_chromium() -> None:
    from pathlib import Path

    if not Path(CHROMIUM).is_file():
        missing(f"{CHROMIUM} is missing: install it with 'apt-get install -y chromium' (.ci/run does this)")


def free_port() -> int:
    """A loopback port nothing listens on now (for viewer servers under test)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def line_scene(num_objects: int = 4, frames: int = 76, spacing: float = 1.0, speed: float = 1.0, seed: int = 0):
    """Objects side by side along x, walking along +y: labels overlap on screen when spacing < panel width."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) * 0.04
    pos = np.zeros((frames, num_objects, 2))
    pos[:, :, 0] = (np.arange(num_objects) - (num_objects - 1) / 2) * spacing
    pos[:, :, 1] = speed * t[:, None] + rng.normal(0, 0.01, num_objects)[None]
    return Trajectories(pos, np.ones((frames, num_objects), bool), 0.04, tuple(f"o{i}" for i in range(num_objects)))


def enter_leave_scene(frames: int = 101):
    """Three objects: one always present, one entering at frame 30, one leaving at frame 60."""
    pos = np.zeros((frames, 3, 2))
    pos[:, 0] = [0.0, 0.0]
    pos[:, 1] = [0.5, 0.0]
    pos[:, 2] = [-0.5, 0.3]
    present = np.ones((frames, 3), bool)
    present[:30, 1] = False
    present[60:, 2] = False
    pos[~present] = 0.0
    return Trajectories(pos, present, 0.04, ("a", "b", "c"))


@pytest.fixture
def small_scenes():
    return [line_scene(4, seed=s) for s in range(3)]
