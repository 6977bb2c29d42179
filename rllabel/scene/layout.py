"""Physical layout of a labelled scene: sizes, heights and label dynamics.

Defaults are the authors' Unity implementation, since that code produced the paper's
tables. One :class:`Layout` feeds the MJCF builder, the numpy geometry and the torch-free runtime, so
the physics, the metrics and the deployed placer never disagree about where a panel is.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Layout:
    """Sizes and dynamics shared by the MuJoCo scene and the numpy geometry."""

    panel_width: float = 0.9
    """Label panel width in metres (the experiment's 'small' setting)."""
    panel_height: float = 0.5
    """Label panel height in metres."""
    label_height: float = 2.4
    """Height of the panel centre above the ground (object centre 0.5 m + 1.9 m)."""
    object_box: tuple[float, float, float] = (0.5, 0.5, 1.0)
    """Drawn object box (x, y, z) in metres, standing on the ground."""
    collider_box: tuple[float, float, float] = (0.4, 0.4, 0.6)
    """Ray collider (x, y, z) in metres, centred ``collider_center_z`` above the ground."""
    collider_center_z: float = 0.5
    """Height of the object's centre, also the leader line's object end."""
    square_half: float = 1.2
    """Half side of the horizontal square a label may slide in around its object (1.2 NBA, 1.5 STU)."""
    label_mass: float = 1.0
    """Label body mass (kg)."""
    drag: float = 3.0
    """Linear drag of the label's velocity relative to its object (1/s)."""
    speed_cap: float = 4.0
    """Cap on each component of the label's relative velocity (m/s)."""
    physics_dt: float = 0.02
    """MuJoCo time step (s)."""
    panel_facing: str = "camera"
    """How panels face the viewer: 'camera' turns each towards the camera position (Unity's LookAt, as the
    authors' metric code does); 'screen' keeps them all parallel to the image plane."""
