"""The label dynamics the runtime steps, re-exported from :mod:`rllabel.scene.dynamics`.

They live in the scene layer, beside the MuJoCo simulation they re-implement, because the simulation uses
the same impulse force; that module needs numpy only, so the runtime stays free of MuJoCo and torch.
"""

from __future__ import annotations

from rllabel.scene.dynamics import impulse_force, substep

__all__ = ["impulse_force", "substep"]
