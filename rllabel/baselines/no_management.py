"""No view management: every label stays at its anchor above its object (the paper's first baseline)."""

from __future__ import annotations

import numpy as np

from rllabel.envs.config import DECISION_PERIOD


class NoManagement:
    """Never moves a label: zero action, so no impulse, and the label rides along with its object."""

    name = "no"
    output = "action"
    control_period = DECISION_PERIOD
    square_half = None

    def reset(self, num_envs: int, num_slots: int) -> None:
        pass

    def __call__(self, obs, view) -> np.ndarray:
        return np.zeros(view.offsets.shape)
