"""Configuration of the label-placement environment.

Defaults are the authors' public implementation, which produced the paper's tables; the
paper's text differs in a few places and is available as the named preset ``paper-text``. Every timing,
reward and observation setting is a field here so that ablations change a value, not code.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from rllabel._util import from_plain, plain
from rllabel.errors import RLLabelError
from rllabel.geometry.camera import AIM_POINT
from rllabel.geometry.occlusion import DEFAULT_GRID
from rllabel.profiles import NBA, profile
from rllabel.scene.layout import Layout


DECISION_PERIOD = 5
"""Physics steps of 0.02 s per decision (0.1 s; the authors' DecisionPeriod): the one home of the period every
policy that acts through the label dynamics decides at."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward terms; the occlusion and crossing terms are given every physics step, movement every decision."""

    occlusion_penalty: float = 0.1
    """Penalty per occlusion (the label covers something, and/or is covered by a label in front)."""
    occlusion_bonus: float = 0.01
    """Bonus when the label has no occlusion (the paper's text says 0.1)."""
    crossing_penalty: float = 0.1
    """Penalty per other leader line crossed by the label's leader line."""
    crossing_bonus: float = 0.01
    """Bonus when the leader line crosses nothing (the paper's text says 0.1)."""
    count_own_object: bool = True
    """The occlusion term also counts the label covering its own object, as the authors' reward does (its box
    cast skips only the label's own panel; ``Label.rewOcclusions``). The metrics never count it (the paper's
    text); ``OCC_own`` reports it beside OCC."""
    movement_penalty: float = 0.001
    """Per axis and decision: penalty for moving, the same amount as a bonus for not moving (NBA 0.001, STU 0.0005)."""
    offset_path_penalty: float = 0.0
    """rllabel's variant (not the paper's; 0 = faithful): penalty per metre the label moves relative to its
    object, added to the movement term. The offset's path bounds the DIST metric's extra path from above
    (triangle inequality), so this prices DIST in the reward, which the faithful +-0.001 flag barely does."""
    label_path_penalty: float = 0.0
    """rllabel's variant (not the paper's; 0 = faithful): penalty per metre the label's world path exceeds its
    object's path, physics step by physics step: the DIST metric itself, so a sideways move while the object
    walks costs almost nothing and a move against its walk earns back what it saves, where
    ``offset_path_penalty`` charges every metre of relative motion alike."""


OBSERVATION_FRAMES = ("view", "aim")


@dataclass(frozen=True)
class ObservationConfig:
    """Ray-space observation (screen u, v and camera depth)."""

    num_neighbours: int = 15
    """Nearest other objects and labels (by screen distance) each label sees."""
    frame_stack: int = 3
    """Frames of the self vector stacked."""
    depth_scale: float = 20.0
    """Camera depth is divided by this (m) so features are O(1)."""
    velocity_scale: float = 4.0
    """Velocities are divided by this (m/s, the label speed cap)."""
    overlap: bool = False
    """rllabel's option (not the authors'; off = faithful): each neighbour also carries the signed share of the
    label's panel its screen rectangle overlaps (``observations._overlap``), so that a label sees directly
    which labels cover it and which objects it covers."""
    crossing: bool = False
    """rllabel's option (not the authors'; off = faithful): each neighbour also carries 1 when it is a label
    whose leader line crosses the label's own on screen (``observations._crossing``), so that a label sees
    directly which crossings it is in, the INT metric the learned policies lose to the force baseline on."""
    frame: str = "view"
    """Whose rotation the ray space is measured in. 'view' (the authors'): the viewer's head, so turning the
    head moves every feature. 'aim' (rllabel's option): a level camera at the viewer's eye that looks at
    ``aim_point`` whichever way the head is turned. What hides what and which leader lines cross depend only on
    where the eye is (the metrics are the same under any head turn), so in the aim frame a policy places the
    labels the same way however the viewer turns the head, and as it learned to at the authors' viewpoint. At
    the authors' camera, and anywhere along its line of sight, both frames are the same camera."""
    aim_point: tuple[float, float, float] = AIM_POINT
    """World point (m) the 'aim' frame looks at; the default is the ground point the authors' camera looks at.
    An AR app sets it to the middle of the scene it labels."""

    def __post_init__(self):
        if self.frame not in OBSERVATION_FRAMES:
            raise RLLabelError(f"observation.frame must be one of {', '.join(OBSERVATION_FRAMES)}, got {self.frame!r}")
        point = tuple(self.aim_point) if isinstance(self.aim_point, (tuple, list)) else ()
        if len(point) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in point):
            raise RLLabelError(f"observation.aim_point must be three finite numbers (metres), got {self.aim_point!r}")


@dataclass(frozen=True)
class LabelEnvConfig:
    """Everything that defines the label-placement task, separate from the learning algorithm."""

    layout: Layout = Layout()
    """Sizes and label dynamics."""
    reward: RewardConfig = RewardConfig()
    observation: ObservationConfig = ObservationConfig()
    move_unit: float = 3.0
    """Velocity change (m/s) of a full action (the paper's maxAcc): 3 NBA, 2 STU."""
    no_move_threshold: float = 0.005
    """Action components with abs below this count as 'no move' and give no impulse (0.005 NBA, 0.001 STU)."""
    physics_steps_per_decision: int = DECISION_PERIOD
    """0.1 s decisions of 0.02 s physics steps."""
    physics_steps_per_row: int = 2
    """Objects advance one 25 Hz data row every two physics steps, as in the authors' code."""
    interpolate_objects: bool = False
    """Linearly interpolate object positions between data rows instead of holding each row."""
    ray_grid: tuple[float, ...] = DEFAULT_GRID
    """Occlusion ray grid, fractions of the panel's width and height."""
    num_controlled: int | None = None
    """Labels the policy controls per scene (the curriculum); the rest stay above their objects. None = all."""
    yaw_range: tuple[float, float] = (0.0, 0.0)
    """Head yaw (degrees) drawn uniformly per episode; (0, 0) = the authors' fixed viewpoint."""
    pitch_range: tuple[float, float] = (45.0, 45.0)
    """Head pitch downwards (degrees) drawn uniformly per episode."""
    view_distance: float = 0.0
    """Metres the viewer stands farther from the scene (negative: nearer) along the authors' line of sight
    (yaw 0, pitch 45 degrees); 0 = the authors' camera position. The head still turns by ``yaw_range`` and
    ``pitch_range`` about the moved position, so a viewpoint suite can ask how a placement survives a viewer
    who walks up to or away from the scene."""
    initial_offset: float = 0.0
    """rllabel's exploring starts (training only; 0 = the paper's start, every label above its object): each
    episode's labels start at a uniformly random offset within this fraction of the label square, so PPO
    sees far placements from the first update on."""
    residual_force: str | None = None
    """rllabel's residual variant (not the paper's): 'nba' or 'stu' makes every action a correction added
    to that data set's tuned force baseline, whose proposal is appended to each label's own observation.
    None (default) = the paper's setting, actions are the velocity changes themselves."""
    residual_dead_band: float = 0.0
    """Residual variant only: corrections shorter than this (norm, in action units) count as zero, so a
    policy that should leave the force baseline alone is not pushed off it by small regression noise
    (the force baseline has a dead band of its own; 0 = off)."""

    @property
    def decision_dt(self) -> float:
        return self.physics_steps_per_decision * self.layout.physics_dt

    def to_dict(self) -> dict:
        """JSON-ready settings (nested dicts and lists), stored in every checkpoint and run folder."""
        return plain(asdict(self))

    @classmethod
    def from_dict(cls, d: dict) -> "LabelEnvConfig":
        """The configuration :meth:`to_dict` wrote; settings added since keep their defaults."""
        return from_plain(cls, d, "environment configuration")


def with_observation_frame(cfg: LabelEnvConfig, frame: str) -> LabelEnvConfig:
    """``cfg`` with its policies observing through ``frame`` ('view' or 'aim': ``ObservationConfig.frame``)."""
    return replace(cfg, observation=replace(cfg.observation, frame=frame))


DATASET_DEFAULTS = {
    "nba": dict(square_half=1.2, move_unit=3.0, no_move_threshold=0.005, movement_penalty=0.001),
    "stu": dict(square_half=1.5, move_unit=2.0, no_move_threshold=0.001, movement_penalty=0.0005),
}
PRESETS = ("faithful", "paper-text")


def env_config(dataset: str = "nba", preset: str = "faithful", **overrides) -> LabelEnvConfig:
    """The environment configuration for a data set ('nba' or 'stu'; court-like data uses 'nba').

    ``paper-text`` applies the paper's text where it differs from the code: +0.1 no-occlusion and
    no-crossing bonuses (the curriculum and acceleration differences live in the training config).
    """
    if preset not in PRESETS:
        raise RLLabelError(f"unknown preset {preset!r}; expected one of {', '.join(PRESETS)}")
    d = DATASET_DEFAULTS[profile(dataset, default=NBA).key]
    reward = RewardConfig(movement_penalty=d["movement_penalty"])
    if preset == "paper-text":
        reward = replace(reward, occlusion_bonus=0.1, crossing_bonus=0.1)
    cfg = LabelEnvConfig(
        layout=Layout(square_half=d["square_half"]), reward=reward, move_unit=d["move_unit"],
        no_move_threshold=d["no_move_threshold"],
    )
    return replace(cfg, **overrides) if overrides else cfg
