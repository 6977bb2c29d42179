"""Every MJCF name rllabel uses, in one place.

Nothing else in the package spells a body, joint, geom, site, tendon, actuator or camera name: code asks
this module, so renaming a component is a one-line change and tests can check every component is named.
"""

CAMERA = "viewer"
FLOOR = "floor"


def player_body(i: int) -> str:
    """Mocap body that follows object ``i``'s recorded trajectory."""
    return f"player{i}"


def player_box(i: int) -> str:
    """The drawn 0.5 x 0.5 x 1.0 m box of object ``i``."""
    return f"player{i}/box"


def player_collider(i: int) -> str:
    """The smaller 0.4 x 0.4 x 0.6 m box that occlusion rays hit (the authors' trigger collider)."""
    return f"player{i}/collider"


def player_top(i: int) -> str:
    """Site where object ``i``'s leader line starts (top of its box)."""
    return f"player{i}/top"


def label_body(i: int) -> str:
    """Body of label ``i``: a child of its player, sliding on two horizontal joints."""
    return f"label{i}"


def label_joint(i: int, axis: str) -> str:
    """Slide joint of label ``i`` along world ``axis`` ('x' or 'y')."""
    return f"label{i}/slide_{axis}"


def label_motor(i: int, axis: str) -> str:
    """Motor actuator that pushes label ``i`` along ``axis``."""
    return f"label{i}/motor_{axis}"


def label_panel(i: int) -> str:
    """Camera-facing panel geom of label ``i``."""
    return f"label{i}/panel"


def label_anchor(i: int) -> str:
    """Site at the bottom edge of label ``i``'s panel, where its leader line ends."""
    return f"label{i}/anchor"


def leader_line(i: int) -> str:
    """Spatial tendon drawn from the player's top to the label's anchor."""
    return f"label{i}/leader"


AXES = ("x", "y")

# Geom groups: what renders by default (0-2) and what the ray tests select.
GROUP_FLOOR = 0
GROUP_PLAYER = 1
GROUP_PANEL = 2
GROUP_COLLIDER = 3
